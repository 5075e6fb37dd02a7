//! Monte Carlo over the whole cell: operator timing and walking speed,
//! skeleton noise and latency, the gaze cue on or off, and the fault and
//! behaviour campaigns of [`CAMPAIGN_KEYS`]. Each sample is a complete
//! simulated run of the plan; the report gives contacts with exact
//! (Clopper–Pearson) bounds, protective stops with their causes and per
//! hour of cell time, separations and cycle times as distributions.
//!
//! Sample `i` is drawn from a stream seeded by the sweep's seed and `i`
//! alone ([`recell_campaign::sample_seed`]), so a sweep split into shards
//! draws the same samples however it is split.

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use recell_campaign::sample_seed;
use recell_campaign::stats::{Histogram, RateBounds, clopper_pearson};
use recell_plan::Schedule;
use serde::{Deserialize, Serialize};

use crate::cell::{Cell, GazeSection};
use crate::error::RunError;
use crate::run::{Intrusion, PoseJump, SimOptions, SuddenReach, simulate};
use crate::types::{EventKind, RobotPart};

/// The fault and behaviour keys a cell sweep may vary (times in simulated
/// seconds from the start of the cycle; a window or behaviour with zero
/// length does not happen):
/// - `skeleton_dropout_at_s`, `skeleton_dropout_s`: no skeleton frame
///   reaches the robot in that window;
/// - `marker_loss_at_s`, `marker_loss_s`: the marker camera sees no marker;
/// - `pose_jump_at_s`, `pose_jump_m`, `pose_jump_s`: the base pose estimate
///   jumps sideways (x and y by `pose_jump_m`/√2 each) for that long;
/// - `cmd_unread_at_s`, `cmd_unread_s`: nobody reads the base's commands;
/// - `intrude_at_s`, `intrude_s`: the operator leaves what they do, walks
///   into the robot's zone (next to the base) and stays that long;
/// - `reach_at_s`, `reach_extend_s`: the operator suddenly reaches towards
///   the arm's tool, extending in `reach_extend_s` (held 1 s).
pub const CAMPAIGN_KEYS: [&str; 13] = [
    "skeleton_dropout_at_s",
    "skeleton_dropout_s",
    "marker_loss_at_s",
    "marker_loss_s",
    "pose_jump_at_s",
    "pose_jump_m",
    "pose_jump_s",
    "cmd_unread_at_s",
    "cmd_unread_s",
    "intrude_at_s",
    "intrude_s",
    "reach_at_s",
    "reach_extend_s",
];

/// The ranges sampled uniformly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SweepRanges {
    /// Factor on the operator's planned work durations.
    pub operator_work_scale: [f64; 2],
    /// Factor on the operator's walking speed.
    pub operator_speed_scale: [f64; 2],
    /// Skeleton noise, m.
    pub skeleton_noise_m: [f64; 2],
    /// Extra skeleton latency, s.
    pub skeleton_extra_latency_s: [f64; 2],
    /// Fault and behaviour ranges by [`CAMPAIGN_KEYS`] key.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub campaign: BTreeMap<String, [f64; 2]>,
}

impl Default for SweepRanges {
    fn default() -> Self {
        Self {
            operator_work_scale: [0.8, 1.2],
            operator_speed_scale: [0.7, 1.3],
            skeleton_noise_m: [0.005, 0.03],
            skeleton_extra_latency_s: [0.0, 0.03],
            campaign: BTreeMap::new(),
        }
    }
}

/// One sample's inputs and outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSample {
    /// Seed of the run.
    pub seed: u64,
    /// Drawn operator work factor.
    pub operator_work_scale: f64,
    /// Drawn walking speed factor.
    pub operator_speed_scale: f64,
    /// Drawn skeleton noise, m.
    pub skeleton_noise_m: f64,
    /// Drawn extra latency, s.
    pub skeleton_extra_latency_s: f64,
    /// Whether the gaze cue was on.
    pub gaze: bool,
    /// Contacts.
    pub contacts: usize,
    /// Of those, contacts the robot moved into (faster than the approach
    /// tolerance; the others the operator walked into a robot standing or
    /// retreating).
    #[serde(default)]
    pub contacts_robot_approaching: usize,
    /// Protective stops.
    pub protective_stops: usize,
    /// Time stopped, s.
    pub stop_time_s: f64,
    /// Smallest separation, m.
    pub min_separation_m: f64,
    /// Smallest separation while the robot approached, m (infinite: it
    /// never did); only when the run measured it
    /// ([`crate::run::SimOptions::approach_metric`]).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "crate::types::unbounded")]
    pub min_separation_robot_approaching_m: Option<f64>,
    /// Cycle time, s.
    pub executed_makespan_s: f64,
    /// All tasks done.
    pub completed: bool,
    /// Gaze reorders.
    pub gaze_reorders: usize,
    /// Drawn fault and behaviour values by key.
    #[serde(default)]
    pub campaign: BTreeMap<String, f64>,
    /// Every protective stop with its cause.
    #[serde(default)]
    pub stops: Vec<StopRecord>,
}

/// One protective stop of a cell run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopRecord {
    /// When, s.
    pub t_s: f64,
    /// `base` or `arm`.
    pub part: String,
    /// The supervisor's reason.
    pub cause: String,
}

/// Quantiles of a distribution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// Smallest.
    pub min: f64,
    /// 5 %.
    pub p05: f64,
    /// Median.
    pub p50: f64,
    /// 95 %.
    pub p95: f64,
    /// Largest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl Quantiles {
    /// Of a non-empty set (NaN for an empty one).
    pub fn of(values: &[f64]) -> Self {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
        if v.is_empty() {
            return Quantiles {
                min: f64::NAN,
                p05: f64::NAN,
                p50: f64::NAN,
                p95: f64::NAN,
                max: f64::NAN,
                mean: f64::NAN,
            };
        }
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Quantiles {
            min: v[0],
            p05: q(0.05),
            p50: q(0.5),
            p95: q(0.95),
            max: v[v.len() - 1],
            mean: v.iter().sum::<f64>() / v.len() as f64,
        }
    }
}

/// Distributions of one arm of the sweep (gaze off or on).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepArm {
    /// Gaze cue on.
    pub gaze: bool,
    /// Runs.
    pub runs: usize,
    /// Runs with at least one contact.
    pub runs_with_contact: usize,
    /// Their rate.
    pub collision_rate: f64,
    /// Wilson 95 % interval of the rate.
    pub collision_rate_ci95: [f64; 2],
    /// Protective stops per run.
    pub protective_stops: Quantiles,
    /// Time stopped per run, s.
    pub stop_time_s: Quantiles,
    /// Smallest separation per run, m.
    pub min_separation_m: Quantiles,
    /// Cycle time, s.
    pub executed_makespan_s: Quantiles,
    /// Runs that did not complete the plan.
    pub incomplete: usize,
    /// Runs with a contact, with Clopper–Pearson bounds at 95 %.
    pub contact: RateBounds,
    /// Runs with a contact the robot moved into (the failure speed and
    /// separation monitoring must prevent), with Clopper–Pearson bounds at 95 %.
    pub robot_approaching_contact: RateBounds,
    /// Cell time in all (the runs' cycle times), h.
    pub cell_time_h: f64,
    /// Protective stops per hour of cell time.
    pub stops_per_hour: f64,
    /// Stops by part and cause (`arm: separation`, …).
    pub stops_by_cause: BTreeMap<String, usize>,
    /// Histogram of the smallest separation per run (20 bins), m.
    pub min_separation_histogram: Histogram,
}

/// The sweep's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellSweepReport {
    /// The planner's makespan, s.
    pub planned_makespan_s: f64,
    /// The ranges.
    pub ranges: SweepRanges,
    /// Without the gaze cue.
    pub without_gaze: SweepArm,
    /// With it (when compared).
    pub with_gaze: Option<SweepArm>,
    /// Every sample.
    pub samples: Vec<SweepSample>,
}

fn arm(samples: &[&SweepSample], gaze: bool) -> SweepArm {
    let runs = samples.len();
    let with_contact = samples.iter().filter(|s| s.contacts > 0).count();
    let f = |g: &dyn Fn(&SweepSample) -> f64| Quantiles::of(&samples.iter().map(|s| g(s)).collect::<Vec<_>>());
    let mut by_cause = BTreeMap::new();
    for st in samples.iter().flat_map(|s| &s.stops) {
        *by_cause.entry(format!("{}: {}", st.part, st.cause)).or_insert(0) += 1;
    }
    let stops: usize = samples.iter().map(|s| s.protective_stops).sum();
    let hours = samples.iter().map(|s| s.executed_makespan_s).filter(|t| t.is_finite()).sum::<f64>() / 3600.0;
    SweepArm {
        gaze,
        runs,
        runs_with_contact: with_contact,
        collision_rate: if runs > 0 { with_contact as f64 / runs as f64 } else { 0.0 },
        collision_rate_ci95: recell_sim::sweep::wilson95(with_contact, runs),
        protective_stops: f(&|s| s.protective_stops as f64),
        stop_time_s: f(&|s| s.stop_time_s),
        min_separation_m: f(&|s| s.min_separation_m),
        executed_makespan_s: f(&|s| s.executed_makespan_s),
        incomplete: samples.iter().filter(|s| !s.completed).count(),
        contact: clopper_pearson(with_contact, runs, 0.95),
        robot_approaching_contact: clopper_pearson(
            samples.iter().filter(|s| s.contacts_robot_approaching > 0).count(),
            runs,
            0.95,
        ),
        cell_time_h: hours,
        stops_per_hour: if hours > 0.0 { stops as f64 / hours } else { 0.0 },
        stops_by_cause: by_cause,
        min_separation_histogram: Histogram::of(&samples.iter().map(|s| s.min_separation_m).collect::<Vec<_>>(), 20),
    }
}

/// A cell sweep's definition: what draws sample `i` and runs it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellSweep {
    /// The ranges.
    pub ranges: SweepRanges,
    /// Draws in the sweep (each run twice when `gaze` is given).
    pub draws: usize,
    /// The sweep's seed.
    pub seed: u64,
    /// The gaze cue compared (None: off only).
    pub gaze: Option<GazeSection>,
}

/// One draw's values: the four classic ranges, then the campaign's keys.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    /// Seed of the run's noise.
    pub seed: u64,
    /// Operator work factor.
    pub operator_work_scale: f64,
    /// Walking speed factor.
    pub operator_speed_scale: f64,
    /// Skeleton noise, m.
    pub skeleton_noise_m: f64,
    /// Extra latency, s.
    pub skeleton_extra_latency_s: f64,
    /// Campaign values by key.
    pub campaign: BTreeMap<String, f64>,
}

impl CellSweep {
    /// Runs per draw (2 when the gaze cue is compared).
    pub fn per_draw(&self) -> usize {
        if self.gaze.is_some() { 2 } else { 1 }
    }

    /// Runs in the sweep: the samples of its result file.
    pub fn runs(&self) -> usize {
        self.draws * self.per_draw()
    }

    /// Draw `d`: a function of the seed and `d` alone.
    pub fn draw(&self, d: usize) -> Draw {
        let mut rng = ChaCha8Rng::seed_from_u64(sample_seed(self.seed, d as u64));
        let uniform = |rng: &mut ChaCha8Rng, r: [f64; 2]| if r[1] > r[0] { rng.random_range(r[0]..r[1]) } else { r[0] };
        let r = &self.ranges;
        Draw {
            seed: rng.random::<u64>(),
            operator_work_scale: uniform(&mut rng, r.operator_work_scale),
            operator_speed_scale: uniform(&mut rng, r.operator_speed_scale),
            skeleton_noise_m: uniform(&mut rng, r.skeleton_noise_m),
            skeleton_extra_latency_s: uniform(&mut rng, r.skeleton_extra_latency_s),
            campaign: r.campaign.iter().map(|(k, range)| (k.clone(), uniform(&mut rng, *range))).collect(),
        }
    }

    /// Runs run `j` of the sweep (draw `j / per_draw`, gaze on for odd `j`
    /// when compared).
    pub fn run(&self, cell: &Cell, schedule: &Schedule, j: usize) -> Result<SweepSample, RunError> {
        let per = self.per_draw();
        let draw = self.draw(j / per);
        let gaze = if j % per == 1 { self.gaze.map(|g| GazeSection { enabled: true, ..g }) } else { None };
        run_draw(cell, schedule, &draw, gaze)
    }

    /// Runs `range` of the sweep's runs in parallel, in order.
    pub fn run_range(
        &self,
        cell: &Cell,
        schedule: &Schedule,
        range: std::ops::Range<usize>,
        progress: &(dyn Fn() + Sync),
    ) -> Result<Vec<SweepSample>, RunError> {
        range
            .into_par_iter()
            .map(|j| {
                let s = self.run(cell, schedule, j);
                progress();
                s
            })
            .collect()
    }
}

/// The options of one run of a draw: the draw's factors, faults and
/// behaviours (see [`CAMPAIGN_KEYS`]).
pub fn draw_options(draw: &Draw, gaze: Option<GazeSection>) -> SimOptions {
    let mut options = SimOptions {
        seed: Some(draw.seed),
        operator_work_scale: draw.operator_work_scale,
        operator_speed_scale: draw.operator_speed_scale,
        skeleton_noise_m: Some(draw.skeleton_noise_m),
        keep_samples: false,
        gaze: Some(gaze.unwrap_or(GazeSection {
            enabled: false,
            lead_s: 0.0,
            accuracy: 1.0,
            lookahead: 1,
            avoid_radius_m: 0.0,
        })),
        ..SimOptions::default()
    };
    let c = |k: &str| draw.campaign.get(k).copied().unwrap_or(0.0);
    let f = &mut options.faults;
    f.skeleton_extra_latency_s = draw.skeleton_extra_latency_s;
    let window = |at: &str, len: &str| (c(len) > 0.0).then(|| [c(at), c(at) + c(len)]);
    f.skeleton_dropouts.extend(window("skeleton_dropout_at_s", "skeleton_dropout_s"));
    f.marker_loss.extend(window("marker_loss_at_s", "marker_loss_s"));
    f.base_commands_unread.extend(window("cmd_unread_at_s", "cmd_unread_s"));
    if c("pose_jump_m") != 0.0 && c("pose_jump_s") > 0.0 {
        let d = c("pose_jump_m") / std::f64::consts::SQRT_2;
        f.pose_jumps.push(PoseJump { t_s: c("pose_jump_at_s"), dx_m: d, dy_m: d, duration_s: c("pose_jump_s") });
    }
    let b = &mut options.behaviours;
    if c("intrude_s") > 0.0 {
        b.intrusions.push(Intrusion { at_s: c("intrude_at_s"), duration_s: c("intrude_s") });
    }
    if draw.campaign.contains_key("reach_at_s") {
        let extend_s = draw.campaign.get("reach_extend_s").copied().unwrap_or(0.4).max(0.05);
        b.sudden_reaches.push(SuddenReach { at_s: c("reach_at_s"), extend_s, hold_s: 1.0 });
    }
    options
}

/// Runs one draw (with the gaze cue when given).
pub fn run_draw(
    cell: &Cell,
    schedule: &Schedule,
    draw: &Draw,
    gaze: Option<GazeSection>,
) -> Result<SweepSample, RunError> {
    run_draw_with(cell, schedule, draw, gaze, false)
}

/// Runs one draw (with the gaze cue when given), also measuring the
/// smallest separation while the robot approached when `approach_metric`.
pub fn run_draw_with(
    cell: &Cell,
    schedule: &Schedule,
    draw: &Draw,
    gaze: Option<GazeSection>,
    approach_metric: bool,
) -> Result<SweepSample, RunError> {
    let options = SimOptions { approach_metric, ..draw_options(draw, gaze) };
    let run = simulate(cell, schedule, &options, None)?;
    let m = run.metrics;
    let stops = run
        .log
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::ProtectiveStop { part, reason, .. } => Some(StopRecord {
                t_s: e.t_s,
                part: match part {
                    RobotPart::Base => "base".into(),
                    RobotPart::Arm => "arm".into(),
                },
                cause: reason.clone(),
            }),
            _ => None,
        })
        .collect();
    Ok(SweepSample {
        seed: draw.seed,
        operator_work_scale: draw.operator_work_scale,
        operator_speed_scale: draw.operator_speed_scale,
        skeleton_noise_m: draw.skeleton_noise_m,
        skeleton_extra_latency_s: draw.skeleton_extra_latency_s,
        gaze: gaze.is_some(),
        contacts: m.contacts,
        contacts_robot_approaching: m.contacts_robot_approaching,
        protective_stops: m.protective_stops,
        stop_time_s: m.stop_time_s,
        min_separation_m: m.min_separation_m,
        min_separation_robot_approaching_m: m.min_separation_robot_approaching_m,
        executed_makespan_s: m.executed_makespan_s,
        completed: m.completed,
        gaze_reorders: m.gaze_reorders,
        campaign: draw.campaign.clone(),
        stops,
    })
}

/// The summary of a sweep's runs (in run order): a function of the rows
/// alone, so merged shards give what one run gives.
pub fn summarise(planned_makespan_s: f64, sweep: &CellSweep, samples: Vec<SweepSample>) -> CellSweepReport {
    let off: Vec<&SweepSample> = samples.iter().filter(|s| !s.gaze).collect();
    let on: Vec<&SweepSample> = samples.iter().filter(|s| s.gaze).collect();
    CellSweepReport {
        planned_makespan_s,
        ranges: sweep.ranges.clone(),
        without_gaze: arm(&off, false),
        with_gaze: sweep.gaze.map(|_| arm(&on, true)),
        samples,
    }
}

/// Runs `samples` draws (twice each when `gaze` is given: without and with
/// the cue, same seed and draws). `progress` is called after every run.
pub fn sweep(
    cell: &Cell,
    schedule: &Schedule,
    ranges: &SweepRanges,
    samples: usize,
    seed: u64,
    gaze: Option<GazeSection>,
    progress: &(dyn Fn() + Sync),
) -> Result<CellSweepReport, RunError> {
    let def = CellSweep { ranges: ranges.clone(), draws: samples, seed, gaze };
    let runs = def.run_range(cell, schedule, 0..def.runs(), progress)?;
    Ok(summarise(schedule.makespan_s, &def, runs))
}
