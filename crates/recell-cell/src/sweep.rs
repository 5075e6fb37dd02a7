//! Monte Carlo over the whole cell: operator timing and walking speed,
//! skeleton noise and latency, and the gaze cue on or off. Each sample is a
//! complete simulated run of the plan; the report gives collisions with a
//! confidence interval, protective stops and cycle times as distributions.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use recell_plan::Schedule;
use serde::{Deserialize, Serialize};

use crate::cell::{Cell, GazeSection};
use crate::error::RunError;
use crate::run::{SimOptions, simulate};

/// The ranges sampled uniformly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
}

impl Default for SweepRanges {
    fn default() -> Self {
        Self {
            operator_work_scale: [0.8, 1.2],
            operator_speed_scale: [0.7, 1.3],
            skeleton_noise_m: [0.005, 0.03],
            skeleton_extra_latency_s: [0.0, 0.03],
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
    /// Protective stops.
    pub protective_stops: usize,
    /// Time stopped, s.
    pub stop_time_s: f64,
    /// Smallest separation, m.
    pub min_separation_m: f64,
    /// Cycle time, s.
    pub executed_makespan_s: f64,
    /// All tasks done.
    pub completed: bool,
    /// Gaze reorders.
    pub gaze_reorders: usize,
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
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let draw = |rng: &mut ChaCha8Rng, r: [f64; 2]| if r[1] > r[0] { rng.random_range(r[0]..r[1]) } else { r[0] };
    let mut jobs = Vec::new();
    for _ in 0..samples {
        let s = rng.random::<u64>();
        let d = (
            draw(&mut rng, ranges.operator_work_scale),
            draw(&mut rng, ranges.operator_speed_scale),
            draw(&mut rng, ranges.skeleton_noise_m),
            draw(&mut rng, ranges.skeleton_extra_latency_s),
        );
        jobs.push((s, d, None));
        if let Some(g) = gaze {
            jobs.push((s, d, Some(GazeSection { enabled: true, ..g })));
        }
    }
    let outcomes: Vec<Result<SweepSample, RunError>> = jobs
        .par_iter()
        .map(|(s, d, g)| {
            let mut options = SimOptions {
                seed: Some(*s),
                operator_work_scale: d.0,
                operator_speed_scale: d.1,
                skeleton_noise_m: Some(d.2),
                keep_samples: false,
                gaze: Some(g.unwrap_or(GazeSection {
                    enabled: false,
                    lead_s: 0.0,
                    accuracy: 1.0,
                    lookahead: 1,
                    avoid_radius_m: 0.0,
                })),
                ..SimOptions::default()
            };
            options.faults.skeleton_extra_latency_s = d.3;
            let run = simulate(cell, schedule, &options, None);
            progress();
            let m = run?.metrics;
            Ok(SweepSample {
                seed: *s,
                operator_work_scale: d.0,
                operator_speed_scale: d.1,
                skeleton_noise_m: d.2,
                skeleton_extra_latency_s: d.3,
                gaze: g.is_some(),
                contacts: m.contacts,
                protective_stops: m.protective_stops,
                stop_time_s: m.stop_time_s,
                min_separation_m: m.min_separation_m,
                executed_makespan_s: m.executed_makespan_s,
                completed: m.completed,
                gaze_reorders: m.gaze_reorders,
            })
        })
        .collect();
    let samples: Vec<SweepSample> = outcomes.into_iter().collect::<Result<_, _>>()?;
    let off: Vec<&SweepSample> = samples.iter().filter(|s| !s.gaze).collect();
    let on: Vec<&SweepSample> = samples.iter().filter(|s| s.gaze).collect();
    Ok(CellSweepReport {
        planned_makespan_s: schedule.makespan_s,
        ranges: *ranges,
        without_gaze: arm(&off, false),
        with_gaze: gaze.map(|_| arm(&on, true)),
        samples,
    })
}
