//! The gaze-following experiment on the simulated UR5, and its metrics.
//!
//! [`FollowLoop`] is one control tick's pipeline (sample → target → filter
//! → controller → simulated arm), used by both the replay of a recorded
//! file ([`run_replay`]) and the live tail. [`evaluate`] computes the
//! metrics of a run: lag of the filtered gaze and of the TCP behind the true
//! gaze (normalised cross-correlation), jitter at rest, tracking error,
//! fixations reached, returns home and the largest TCP speed.

use nalgebra::{Point3, Vector2};
use recell_kin::{Chain, ChainData, forward_kinematics};
use serde::Serialize;

use crate::GazeError;
use crate::blink::{BlinkConfig, BlinkCounts, BlinkGate, MAX_RELEASE};
use crate::calibrate::EyeOffsets;
use crate::controller::{FollowerConfig, GazeFollower, GazeInput, Mode};
use crate::filter::{FilterSpec, GazeFilter};
use crate::fixation::{FixationConfig, FixationHold};
use crate::openface::GazeSample;
use crate::sim::SimUr5;
use crate::synth::Script;
use crate::target::{GazeRayMapping, GazeTarget, LinearAngleMapping};

/// Which mapping turns a sample into a target point: the gaze ray on the
/// work plane (the experiments of 4.3.4) or the angle mapping of the
/// sphere test (4.3.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TargetMapping {
    /// Gaze ray intersected with the work plane.
    Ray(GazeRayMapping),
    /// Position linear in `gaze_angle_x/y`.
    Angle(LinearAngleMapping),
}

impl TargetMapping {
    /// The target of one sample.
    pub fn target(&self, sample: &GazeSample) -> GazeTarget {
        match self {
            Self::Ray(m) => m.target(sample),
            Self::Angle(m) => m.target(sample),
        }
    }
}

/// Parameters of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunConfig {
    /// The controller.
    pub follower: FollowerConfig,
    /// Gaze ray to the work plane.
    pub mapping: GazeRayMapping,
    /// Filter of the gaze point.
    pub filter: FilterSpec,
    /// Control rate, Hz (125, the UR CB3's).
    pub rate_hz: f64,
    /// Without a valid sample for this long the arm stops, s.
    pub stale_after_s: f64,
    /// Filters restart after a longer gap between samples, s.
    pub reset_gap_s: f64,
    /// Ticks run after the last sample, s.
    pub tail_s: f64,
    /// Blink removal before the mapping.
    pub blinks: BlinkConfig,
    /// Fixation classification between the filter and the controller
    /// (`None`: the controller follows every filtered point).
    pub fixations: Option<FixationConfig>,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            follower: FollowerConfig::default(),
            mapping: crate::target::SetupGeometry::default().ray_mapping(),
            filter: FilterSpec::None,
            rate_hz: 125.0,
            stale_after_s: 1.0,
            reset_gap_s: 1.0,
            tail_s: 2.0,
            blinks: BlinkConfig::default(),
            fixations: None,
        }
    }
}

/// One control tick as recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tick {
    /// Time, s (the OpenFace clock in a replay).
    pub t: f64,
    /// Latest raw gaze point (unfiltered), if any.
    pub raw_xy: Option<[f64; 2]>,
    /// Gaze point given to the controller (filtered), if any.
    pub target_xy: Option<[f64; 2]>,
    /// TCP position after the tick's motion, base frame.
    pub tcp: [f64; 3],
    /// Mode.
    pub mode: Mode,
    /// Distance from the TCP to the controller's gaze point, m.
    pub distance_m: Option<f64>,
}

/// One filtered sample as recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FilteredSample {
    /// Sample time, s.
    pub t: f64,
    /// Raw gaze point, base frame xy.
    pub raw_xy: [f64; 2],
    /// Filtered gaze point (after the fixation classifier when it is on):
    /// the point the controller follows.
    pub filtered_xy: [f64; 2],
}

/// The per-tick pipeline: calibration correction, blink gate, mapping,
/// filter, controller and simulated arm.
#[derive(Debug, Clone)]
pub struct FollowLoop {
    config: RunConfig,
    correction: Option<EyeOffsets>,
    blinks: BlinkGate,
    mapping: TargetMapping,
    filter: GazeFilter,
    fixations: Option<FixationHold>,
    follower: GazeFollower,
    arm: SimUr5,
    chain: Chain,
    data: ChainData,
    latest: Option<GazeInput>,
    latest_raw: Option<[f64; 2]>,
    last_fresh_t: f64,
}

impl FollowLoop {
    /// A loop with the arm at the controller's home pose, mapping samples
    /// with `config.mapping` (the gaze ray).
    pub fn new(chain: Chain, config: RunConfig) -> Result<Self, GazeError> {
        Self::with_mapping(chain, config, TargetMapping::Ray(config.mapping))
    }

    /// A loop that maps samples with `mapping` instead of `config.mapping`.
    pub fn with_mapping(chain: Chain, config: RunConfig, mapping: TargetMapping) -> Result<Self, GazeError> {
        let follower = GazeFollower::new(chain.clone(), config.follower)?;
        let arm = SimUr5::new(&chain, config.follower.home_q);
        let data = ChainData::new(&chain);
        Ok(Self {
            filter: GazeFilter::new(config.filter, config.reset_gap_s)?,
            fixations: fixation_hold(&config)?,
            follower,
            arm,
            chain,
            data,
            config,
            correction: None,
            blinks: BlinkGate::new(config.blinks),
            mapping,
            latest: None,
            latest_raw: None,
            last_fresh_t: f64::NEG_INFINITY,
        })
    }

    /// The controller.
    pub fn follower(&self) -> &GazeFollower {
        &self.follower
    }

    /// Applies a per-person calibration of the eyes' gaze to every sample.
    pub fn with_correction(mut self, correction: Option<EyeOffsets>) -> Self {
        self.correction = correction;
        self
    }

    /// What the blink gate removed so far.
    pub fn blink_counts(&self) -> BlinkCounts {
        self.blinks.counts()
    }

    /// Takes a valid sample that arrived at `arrival_t` (the sample's own
    /// timestamp drives the filter). Blink samples are dropped; `record`
    /// gets the filtered point of every sample the blink gate passes on
    /// that meets the work plane. Any sample, blink or not, shows that the
    /// tracker is alive.
    pub fn push_sample(&mut self, sample: &GazeSample, arrival_t: f64, mut record: impl FnMut(FilteredSample)) {
        self.last_fresh_t = arrival_t;
        let sample = match &self.correction {
            Some(c) => c.apply(sample),
            None => *sample,
        };
        let mut released = [None; MAX_RELEASE];
        let mut count = 0;
        self.blinks.push(&sample, |s| {
            released[count] = Some(*s);
            count += 1;
        });
        for s in released[..count].iter().flatten() {
            if let Some(f) = self.feed(s) {
                record(f);
            }
        }
    }

    fn feed(&mut self, sample: &GazeSample) -> Option<FilteredSample> {
        match self.mapping.target(sample) {
            GazeTarget::Point(p) => {
                let mut f = self.filter.filter(sample.timestamp_s, Vector2::new(p.x, p.y));
                if let Some(hold) = &mut self.fixations {
                    f = hold.push(sample.timestamp_s, f);
                }
                self.latest = Some(GazeInput::Point(Point3::new(f.x, f.y, p.z)));
                self.latest_raw = Some([p.x, p.y]);
                Some(FilteredSample { t: sample.timestamp_s, raw_xy: [p.x, p.y], filtered_xy: [f.x, f.y] })
            }
            GazeTarget::Away => {
                if let Some(hold) = &mut self.fixations {
                    hold.reset();
                }
                self.latest = Some(GazeInput::Away);
                self.latest_raw = None;
                None
            }
        }
    }

    /// One control tick at time `now`.
    pub fn tick(&mut self, now: f64) -> Tick {
        let dt = 1.0 / self.config.rate_hz;
        let input = match self.latest {
            Some(input) if now - self.last_fresh_t <= self.config.stale_after_s => input,
            _ => GazeInput::Stale,
        };
        let out = self.follower.step(self.arm.q(), input, dt);
        self.arm.step(&out.qdot, dt);
        let tcp = match forward_kinematics(&self.chain, &mut self.data, self.arm.q()) {
            Ok(()) => self.data.base_from_tcp_matrix().translation.vector,
            Err(_) => out.tcp.coords,
        };
        let target_xy = match input {
            GazeInput::Point(p) => Some([p.x, p.y]),
            _ => None,
        };
        let raw_xy = if matches!(input, GazeInput::Stale) { None } else { self.latest_raw };
        Tick { t: now, raw_xy, target_xy, tcp: [tcp.x, tcp.y, tcp.z], mode: out.mode, distance_m: out.distance_m }
    }

    /// The simulated arm.
    pub fn arm(&self) -> &SimUr5 {
        &self.arm
    }
}

fn fixation_hold(config: &RunConfig) -> Result<Option<FixationHold>, GazeError> {
    config.fixations.map(|f| FixationHold::new(f, config.reset_gap_s)).transpose()
}

/// Everything a run recorded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trace {
    /// Every control tick.
    pub ticks: Vec<Tick>,
    /// Every sample that met the work plane.
    pub samples: Vec<FilteredSample>,
    /// What the blink gate removed.
    pub blinks: BlinkCounts,
}

/// Replays recorded samples on the control clock: the tick at `t` sees
/// every sample with a timestamp up to `t`.
pub fn run_replay(chain: Chain, samples: &[GazeSample], config: RunConfig) -> Result<Trace, GazeError> {
    run_replay_with_mapping(chain, samples, config, TargetMapping::Ray(config.mapping), None)
}

/// [`run_replay`] with samples mapped by `mapping`, after a per-person
/// `correction` of the eyes' gaze when one is given.
pub fn run_replay_with_mapping(
    chain: Chain,
    samples: &[GazeSample],
    config: RunConfig,
    mapping: TargetMapping,
    correction: Option<EyeOffsets>,
) -> Result<Trace, GazeError> {
    let mut pipeline = FollowLoop::with_mapping(chain, config, mapping)?.with_correction(correction);
    let dt = 1.0 / config.rate_hz;
    let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
        return Ok(Trace { ticks: Vec::new(), samples: Vec::new(), blinks: BlinkCounts::default() });
    };
    let start = first.timestamp_s;
    let end = last.timestamp_s.max(start) + config.tail_s;
    let count = ((end - start) / dt).ceil() as usize;
    let mut trace = Trace {
        ticks: Vec::with_capacity(count + 1),
        samples: Vec::with_capacity(samples.len()),
        blinks: BlinkCounts::default(),
    };
    let mut next = 0;
    for k in 0..=count {
        let t = start + k as f64 * dt;
        while next < samples.len() && samples[next].timestamp_s <= t {
            pipeline.push_sample(&samples[next], samples[next].timestamp_s, |f| trace.samples.push(f));
            next += 1;
        }
        trace.ticks.push(pipeline.tick(t));
    }
    trace.blinks = pipeline.blink_counts();
    Ok(trace)
}

/// The metrics of a run (JSON keys of `recell gaze follow`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Lag of the gaze point given to the controller behind the true gaze
    /// (behind the raw gaze point without a script), s.
    pub lag_s: Option<f64>,
    /// Lag of the TCP behind the true gaze, s.
    pub tcp_lag_s: Option<f64>,
    /// RMS deviation of the filtered gaze point from its mean over the
    /// second half of each fixation, m.
    pub jitter_rest_m: Option<f64>,
    /// RMS xy distance of the TCP from the true gaze point while it is in
    /// the workspace, m.
    pub tracking_error_rms_m: Option<f64>,
    /// Fixations in the script.
    pub fixations: Option<usize>,
    /// Fixations during which the TCP came within the stop distance (40 mm)
    /// of the gaze point the controller was following.
    pub fixations_reached: Option<usize>,
    /// Time the TCP spent within the stop distance, per fixation, s.
    pub time_within_stop_s: Option<Vec<f64>>,
    /// Times the controller started going home.
    pub returns_home: usize,
    /// Largest TCP speed (finite differences of the simulated arm), m/s.
    pub max_tcp_speed_m_s: f64,
}

/// Largest lag searched, s.
const MAX_LAG_S: f64 = 8.0;

/// Lag of `response` behind `reference` (both on the same uniform grid,
/// `None` where undefined) by the peak of the normalised cross-correlation
/// of both coordinates, refined by a parabola through the peak.
pub fn cross_correlation_lag(reference: &[Option<[f64; 2]>], response: &[Option<[f64; 2]>], dt: f64) -> Option<f64> {
    let n = reference.len().min(response.len());
    let max_k = ((MAX_LAG_S / dt) as usize).min(n.saturating_sub(2));
    let mean = |s: &[Option<[f64; 2]>]| {
        let (mut sum, mut count) = ([0.0; 2], 0usize);
        for v in s.iter().flatten() {
            sum[0] += v[0];
            sum[1] += v[1];
            count += 1;
        }
        (count > 0).then(|| [sum[0] / count as f64, sum[1] / count as f64])
    };
    let (ma, mb) = (mean(&reference[..n])?, mean(&response[..n])?);
    let mut scores = Vec::with_capacity(max_k + 1);
    for k in 0..=max_k {
        let (mut cross, mut ea, mut eb) = (0.0, 0.0, 0.0);
        for i in k..n {
            if let (Some(b), Some(a)) = (response[i], reference[i - k]) {
                for c in 0..2 {
                    let (x, y) = (a[c] - ma[c], b[c] - mb[c]);
                    cross += x * y;
                    ea += x * x;
                    eb += y * y;
                }
            }
        }
        scores.push(if ea > 0.0 && eb > 0.0 { cross / (ea * eb).sqrt() } else { f64::NEG_INFINITY });
    }
    let (best, &peak) = scores.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    if !peak.is_finite() {
        return None;
    }
    let mut lag = best as f64;
    if best > 0 && best < max_k {
        let (l, r) = (scores[best - 1], scores[best + 1]);
        let curvature = l - 2.0 * peak + r;
        if curvature < 0.0 {
            lag += 0.5 * (l - r) / curvature;
        }
    }
    Some(lag * dt)
}

/// Computes the metrics of a trace; `script` is the true gaze when known.
pub fn evaluate(trace: &Trace, script: Option<&Script>, follower: &GazeFollower) -> Metrics {
    let ticks = &trace.ticks;
    let dt = if ticks.len() > 1 { ticks[1].t - ticks[0].t } else { 1.0 };
    let stop = follower.config().stop_distance_m;
    let returns_home = ticks.windows(2).filter(|w| w[1].mode == Mode::Homing && w[0].mode != Mode::Homing).count();
    let max_tcp_speed_m_s = ticks
        .windows(2)
        .map(|w| {
            let d: f64 = (0..3).map(|c| (w[1].tcp[c] - w[0].tcp[c]).powi(2)).sum();
            d.sqrt() / dt
        })
        .fold(0.0, f64::max);
    // Cross-correlations on every other tick (16 ms at 125 Hz).
    let every = 2;
    let pick = |f: &dyn Fn(&Tick) -> Option<[f64; 2]>| -> Vec<Option<[f64; 2]>> {
        ticks.iter().step_by(every).map(f).collect()
    };
    let Some(script) = script else {
        let reference = pick(&|t| t.raw_xy);
        let response = pick(&|t| t.target_xy);
        return Metrics {
            lag_s: cross_correlation_lag(&reference, &response, dt * every as f64),
            tcp_lag_s: None,
            jitter_rest_m: None,
            tracking_error_rms_m: None,
            fixations: None,
            fixations_reached: None,
            time_within_stop_s: None,
            returns_home,
            max_tcp_speed_m_s,
        };
    };
    // The true gaze where it is in the workspace (lifted to the work height).
    let z = follower.work_z();
    let truth_xy = |t: f64| {
        let p = script.point_at(t);
        follower.in_workspace(&Point3::new(p.x, p.y, z)).then_some([p.x, p.y])
    };
    let reference = pick(&|t| truth_xy(t.t));
    let gated = |f: &dyn Fn(&Tick) -> Option<[f64; 2]>| -> Vec<Option<[f64; 2]>> {
        ticks.iter().step_by(every).map(|t| truth_xy(t.t).and(f(t))).collect()
    };
    let lag_s = cross_correlation_lag(&reference, &gated(&|t| t.target_xy), dt * every as f64);
    let tcp_lag_s = cross_correlation_lag(&reference, &gated(&|t| Some([t.tcp[0], t.tcp[1]])), dt * every as f64);
    let (mut sq, mut count) = (0.0, 0usize);
    for t in ticks {
        if let Some(p) = truth_xy(t.t) {
            sq += (t.tcp[0] - p[0]).powi(2) + (t.tcp[1] - p[1]).powi(2);
            count += 1;
        }
    }
    let tracking_error_rms_m = (count > 0).then(|| (sq / count as f64).sqrt());
    let times: Vec<f64> = script
        .segments
        .iter()
        .filter(|s| s.fixation.is_some())
        .map(|seg| {
            let within = ticks
                .iter()
                .filter(|t| t.t >= seg.start_s && t.t < seg.end_s)
                .filter(|t| t.distance_m.is_some_and(|d| d <= stop))
                .count();
            within as f64 * dt
        })
        .collect();
    Metrics {
        lag_s,
        tcp_lag_s,
        jitter_rest_m: jitter_at_rest(&trace.samples, script),
        tracking_error_rms_m,
        fixations: Some(times.len()),
        fixations_reached: Some(times.iter().filter(|&&t| t > 0.0).count()),
        time_within_stop_s: Some(times),
        returns_home,
        max_tcp_speed_m_s,
    }
}

/// Jitter at rest: RMS deviation of the filtered gaze point from its mean
/// over the second half of each fixation (after the saccade into it), over
/// all fixations of `script`; `None` without samples at rest.
pub fn jitter_at_rest(samples: &[FilteredSample], script: &Script) -> Option<f64> {
    let (mut jitter_sq, mut jitter_n) = (0.0, 0usize);
    for seg in script.segments.iter().filter(|s| s.fixation.is_some()) {
        let rest_start = seg.start_s + seg.saccade_s;
        let settled = rest_start + 0.5 * (seg.end_s - rest_start);
        let in_rest: Vec<&FilteredSample> = samples.iter().filter(|s| s.t >= settled && s.t < seg.end_s).collect();
        if !in_rest.is_empty() {
            let m = in_rest.len() as f64;
            let mean_f = [0, 1].map(|c| in_rest.iter().map(|s| s.filtered_xy[c]).sum::<f64>() / m);
            for s in &in_rest {
                jitter_sq += (s.filtered_xy[0] - mean_f[0]).powi(2) + (s.filtered_xy[1] - mean_f[1]).powi(2);
                jitter_n += 1;
            }
        }
    }
    (jitter_n > 0).then(|| (jitter_sq / jitter_n as f64).sqrt())
}

/// Lag and jitter of a filter on its own (no arm in the loop).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FilterQuality {
    /// Lag of the filtered gaze point behind the true gaze, s (the
    /// `lag_s` of [`evaluate`] for the same run).
    pub lag_s: Option<f64>,
    /// Jitter at rest ([`jitter_at_rest`]), m.
    pub jitter_rest_m: Option<f64>,
}

/// The gaze lag and jitter of `filter` on `samples` without simulating the
/// arm: the same pipeline as [`run_replay`] (blink gate, mapping, filter with resets,
/// the held point going stale) on the grid [`evaluate`] correlates on
/// (every other control tick), so the numbers equal those of a full run;
/// fast enough to sweep filter parameters.
pub fn filter_quality(
    samples: &[GazeSample],
    script: &Script,
    config: &RunConfig,
    follower: &GazeFollower,
) -> Result<FilterQuality, GazeError> {
    let mut filter = GazeFilter::new(config.filter, config.reset_gap_s)?;
    let mut fixations = fixation_hold(config)?;
    let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
        return Ok(FilterQuality { lag_s: None, jitter_rest_m: None });
    };
    let dt = 1.0 / config.rate_hz;
    let every = 2;
    let start = first.timestamp_s;
    let end = last.timestamp_s.max(start) + config.tail_s;
    let count = ((end - start) / dt).ceil() as usize;
    let z = follower.work_z();
    let truth_xy = |t: f64| {
        let p = script.point_at(t);
        follower.in_workspace(&Point3::new(p.x, p.y, z)).then_some([p.x, p.y])
    };
    let (mut reference, mut response) = (Vec::with_capacity(count / every + 1), Vec::with_capacity(count / every + 1));
    let mut filtered = Vec::with_capacity(samples.len());
    let (mut next, mut held, mut fresh_t): (usize, Option<[f64; 2]>, f64) = (0, None, f64::NEG_INFINITY);
    let mut gate = BlinkGate::new(config.blinks);
    let mut released = Vec::with_capacity(MAX_RELEASE);
    for k in 0..=count {
        let t = start + k as f64 * dt;
        while next < samples.len() && samples[next].timestamp_s <= t {
            fresh_t = samples[next].timestamp_s;
            released.clear();
            gate.push(&samples[next], |s| released.push(*s));
            for sample in &released {
                held = match config.mapping.target(sample) {
                    GazeTarget::Point(p) => {
                        let mut f = filter.filter(sample.timestamp_s, Vector2::new(p.x, p.y));
                        if let Some(hold) = &mut fixations {
                            f = hold.push(sample.timestamp_s, f);
                        }
                        filtered.push(FilteredSample {
                            t: sample.timestamp_s,
                            raw_xy: [p.x, p.y],
                            filtered_xy: [f.x, f.y],
                        });
                        Some([f.x, f.y])
                    }
                    GazeTarget::Away => {
                        if let Some(hold) = &mut fixations {
                            hold.reset();
                        }
                        None
                    }
                };
            }
            next += 1;
        }
        if k % every == 0 {
            let truth = truth_xy(t);
            reference.push(truth);
            response.push(if t - fresh_t <= config.stale_after_s { truth.and(held) } else { None });
        }
    }
    Ok(FilterQuality {
        lag_s: cross_correlation_lag(&reference, &response, dt * every as f64),
        jitter_rest_m: jitter_at_rest(&filtered, script),
    })
}

/// One row of a filter comparison: metrics averaged over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ComparisonRow {
    /// The filter.
    pub filter: String,
    /// Mean lag of the filtered gaze behind the true gaze, s.
    pub lag_s: f64,
    /// Mean lag of the TCP behind the true gaze, s.
    pub tcp_lag_s: f64,
    /// Mean jitter at rest, m.
    pub jitter_rest_m: f64,
    /// Mean TCP tracking error, m.
    pub tracking_error_rms_m: f64,
    /// Fixations reached over all seeds.
    pub fixations_reached: usize,
    /// Fixations over all seeds.
    pub fixations: usize,
    /// Largest TCP speed over all seeds, m/s.
    pub max_tcp_speed_m_s: f64,
}

/// Synthetic sessions of `scenario`, one per seed, written as OpenFace CSV
/// and read back with the default reader: the true gaze and the valid samples.
pub fn synthetic_sessions(
    scenario: &crate::synth::SynthConfig,
    seeds: std::ops::Range<u64>,
) -> Result<Vec<(Script, Vec<GazeSample>)>, GazeError> {
    let mut sessions = Vec::new();
    for seed in seeds {
        let config = crate::synth::SynthConfig { seed, ..*scenario };
        let mut csv = Vec::new();
        let (script, _) = crate::synth::write_session(&config, &mut csv)
            .map_err(|error| GazeError::Io { source_name: "memory".into(), error })?;
        let read = crate::openface::read_all(&csv[..], "memory", &crate::openface::ReaderConfig::default())?;
        sessions.push((script, read.samples));
    }
    Ok(sessions)
}

/// Runs every filter on synthetic sessions of `scenario` with seeds
/// `seeds` (the same sessions for every filter) and averages the metrics.
pub fn compare(
    chain: &Chain,
    scenario: &crate::synth::SynthConfig,
    base: &RunConfig,
    filters: &[FilterSpec],
    seeds: std::ops::Range<u64>,
) -> Result<Vec<ComparisonRow>, GazeError> {
    let sessions = synthetic_sessions(scenario, seeds)?;
    let n = sessions.len().max(1) as f64;
    let mut rows = Vec::new();
    for &filter in filters {
        let config = RunConfig { filter, ..*base };
        let follower = GazeFollower::new(chain.clone(), config.follower)?;
        let mut row = ComparisonRow {
            filter: filter.to_string(),
            lag_s: 0.0,
            tcp_lag_s: 0.0,
            jitter_rest_m: 0.0,
            tracking_error_rms_m: 0.0,
            fixations_reached: 0,
            fixations: 0,
            max_tcp_speed_m_s: 0.0,
        };
        for (script, samples) in &sessions {
            let trace = run_replay(chain.clone(), samples, config)?;
            let m = evaluate(&trace, Some(script), &follower);
            row.lag_s += m.lag_s.unwrap_or(f64::NAN) / n;
            row.tcp_lag_s += m.tcp_lag_s.unwrap_or(f64::NAN) / n;
            row.jitter_rest_m += m.jitter_rest_m.unwrap_or(f64::NAN) / n;
            row.tracking_error_rms_m += m.tracking_error_rms_m.unwrap_or(f64::NAN) / n;
            row.fixations_reached += m.fixations_reached.unwrap_or(0);
            row.fixations += m.fixations.unwrap_or(0);
            row.max_tcp_speed_m_s = row.max_tcp_speed_m_s.max(m.max_tcp_speed_m_s);
        }
        rows.push(row);
    }
    Ok(rows)
}

/// Seeds of the synthetic sessions each filter of the comparison runs on.
pub const COMPARISON_SEEDS: std::ops::Range<u64> = 1..9;

/// The filters compared: raw, the dissertation's means, and the One Euro
/// settings (paper's 1 Hz derivative cutoff) that came closest to the
/// 5-sample mean's jitter with the least lag under OpenFace-like noise at
/// 2–3 Hz and at 20–30 Hz ([`tuned_one_euro`]).
pub fn comparison_filters() -> Vec<FilterSpec> {
    vec![
        FilterSpec::None,
        FilterSpec::Mean { window: 5 },
        FilterSpec::Mean { window: 10 },
        FilterSpec::OneEuro { min_cutoff_hz: 0.05, beta: 0.3 },
        FilterSpec::OneEuro { min_cutoff_hz: 1.0, beta: 0.5 },
    ]
}

/// The One Euro settings of a comparison case, chosen by the sweep
/// (`examples/one_euro_sweep.rs`) on sessions disjoint from
/// [`COMPARISON_SEEDS`] and from the sessions the tests judge on (seeds
/// 101–108 on the broad grid for the steady cases; 101–132 on a grid of
/// min cutoff 0.005–2 Hz, β 0–10, d_cutoff 0.1–30 Hz for the two
/// OpenFace-like cases): the least lag behind the true gaze among the
/// settings with at most the 5-sample mean's jitter, first with the
/// paper's derivative cutoff of 1 Hz (`min_cutoff`, β swept), then with
/// all three parameters. `None` for a case name not in [`comparison_cases`].
pub fn tuned_one_euro(case_name: &str) -> Option<[FilterSpec; 2]> {
    let paper = |min_cutoff_hz, beta| FilterSpec::OneEuro { min_cutoff_hz, beta };
    let full = |min_cutoff_hz, beta, d_cutoff_hz| FilterSpec::OneEuroWithDCutoff { min_cutoff_hz, beta, d_cutoff_hz };
    Some(match case_name {
        // No derivative cutoff beat the paper's 1 Hz here; the second is
        // the best with the speed left almost unfiltered (30 Hz against
        // 2–3 samples a second), as with a steady tracker.
        CASE_LOOP_OPENFACE => [paper(0.05, 0.3), full(0.02, 0.3, 30.0)],
        CASE_LOOP_STEADY => [paper(0.05, 3.0), full(0.05, 3.0, 10.0)],
        // The frame error correlated over 0.1 s leaves the speed estimate
        // best unfiltered at OpenFace's rate too.
        CASE_OPENFACE_OPENFACE => [paper(1.0, 0.5), full(0.05, 0.5, 30.0)],
        CASE_OPENFACE_STEADY => [paper(0.5, 10.0), full(0.5, 3.0, 10.0)],
        _ => return None,
    })
}

/// The saccade-reset setting ([`crate::saccade`]) of a comparison case's
/// rate, chosen by `examples/saccade_sweep.rs` on seeds 101–132 of the
/// OpenFace-like case of that rate (grid K 3.5–5, L 2 and 4, W 0.85–1):
/// the setting farthest inside the goal, i.e. with the largest of the
/// smaller of its two margins (⅓ minus its lag as a fraction of the
/// 5-sample mean's, 1 minus its jitter as a fraction of the mean's).
/// `None` for a case name not in [`comparison_cases`].
pub fn tuned_saccade_reset(case_name: &str) -> Option<FilterSpec> {
    let spec = |threshold_sigma, local_samples, follow_fraction| FilterSpec::SaccadeReset {
        threshold_sigma,
        local_samples,
        follow_fraction,
    };
    Some(match case_name {
        CASE_LOOP_OPENFACE | CASE_LOOP_STEADY => spec(4.5, 4, 0.95),
        CASE_OPENFACE_OPENFACE | CASE_OPENFACE_STEADY => spec(3.5, 2, 0.9),
        _ => return None,
    })
}

/// The filters compared in one case: raw, the dissertation's means, the
/// case's two [`tuned_one_euro`] settings and its [`tuned_saccade_reset`].
pub fn comparison_filters_for(case_name: &str) -> Vec<FilterSpec> {
    let mut filters = comparison_filters()[..3].to_vec();
    filters.extend(tuned_one_euro(case_name).into_iter().flatten());
    filters.extend(tuned_saccade_reset(case_name));
    filters
}

const CASE_LOOP_OPENFACE: &str = "dissertation loop 2-3 Hz, OpenFace-like noise";
const CASE_LOOP_STEADY: &str = "dissertation loop 2-3 Hz, steady tracker";
const CASE_OPENFACE_OPENFACE: &str = "OpenFace 20-30 Hz, OpenFace-like noise";
const CASE_OPENFACE_STEADY: &str = "OpenFace 20-30 Hz, steady tracker";

/// A scenario of the filter comparison.
#[derive(Debug, Clone, Copy)]
pub struct ComparisonCase {
    /// Name in tables and JSON.
    pub name: &'static str,
    /// The sessions.
    pub synth: crate::synth::SynthConfig,
    /// The run (stale-data and filter-reset time suited to the rate).
    pub run: RunConfig,
}

/// The four cases: the dissertation loop's 2–3 Hz and OpenFace's 20–30 Hz,
/// each with OpenFace-like noise and with a steadier tracker.
pub fn comparison_cases() -> Vec<ComparisonCase> {
    use crate::synth::{NoiseModel, SynthConfig};
    let slow = RunConfig { stale_after_s: 2.0, reset_gap_s: 2.0, ..RunConfig::default() };
    let fast = RunConfig::default();
    let loop_rate = SynthConfig::dissertation_loop();
    let openface = SynthConfig::default();
    let steady = NoiseModel::steady();
    vec![
        ComparisonCase { name: CASE_LOOP_OPENFACE, synth: loop_rate, run: slow },
        ComparisonCase {
            name: CASE_LOOP_STEADY,
            synth: crate::synth::SynthConfig { noise: steady, ..loop_rate },
            run: slow,
        },
        ComparisonCase { name: CASE_OPENFACE_OPENFACE, synth: openface, run: fast },
        ComparisonCase {
            name: CASE_OPENFACE_STEADY,
            synth: crate::synth::SynthConfig { noise: steady, ..openface },
            run: fast,
        },
    ]
}
