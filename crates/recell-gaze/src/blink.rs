//! Blinks never move the arm.
//!
//! While the lids close, OpenFace's gaze estimate follows them down (OpenFace
//! issues #73, #834) on rows still marked tracked: a blink is a brief
//! downward excursion of the gaze point, 300–425 mm along the bench in the
//! dissertation's set-up. [`BlinkGate`] sits between the reader and the
//! mapping and removes those samples, from one of two kinds of evidence:
//!
//! - **Action unit 45** (`AU45_r`, `AU45_c`, written with `-aus`): a sample
//!   whose `AU45_c` is 1 or whose `AU45_r` reaches
//!   [`BlinkConfig::au45_intensity_min`] is a blink sample and is dropped.
//!   No delay.
//! - **The gaze itself**, on every sample AU45 does not mark (all of them
//!   when the file has no AU45: weak blinks stay under AU45's threshold
//!   while the gaze still drops): a sample that looks
//!   down by more than [`BlinkConfig::drop_min_rad`] from the last passed
//!   sample (and moved less than that sideways) is held back. If a later
//!   sample returns to within that distance of where the gaze was while the
//!   downward run lasts at most [`BlinkConfig::max_duration_s`], the run was
//!   a blink and is dropped; otherwise the held samples are passed on, late
//!   by the run's length plus one sample. Only downward moves are delayed;
//!   at 2–3 Hz a blink shows as one displaced sample, at 20–30 Hz as a
//!   short run.
//!
//! The gate is fixed-size and allocates nothing.

use serde::{Deserialize, Serialize};

use crate::openface::GazeSample;

/// Most samples held back at once (a 0.3 s run at 30 Hz is 9).
const HOLD: usize = 16;
/// Most samples one [`BlinkGate::push`] passes on.
pub const MAX_RELEASE: usize = HOLD + 1;

/// Which evidence marks a blink.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BlinkSource {
    /// AU45 when the sample has it, and the gaze's excursion on the samples
    /// AU45 calls open (a weak blink's AU45 stays under the threshold while
    /// the gaze still drops).
    Auto,
    /// AU45 only (samples without it pass).
    ActionUnit,
    /// The gaze's downward excursion only.
    Gaze,
    /// No blink removal.
    Off,
}

/// Parameters of the blink gate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlinkConfig {
    /// The evidence used.
    pub source: BlinkSource,
    /// `AU45_r` at or above this is a blink sample (FACS intensity 0–5; 1 is
    /// a trace of lid closure).
    pub au45_intensity_min: f64,
    /// A downward move of the gaze angle larger than this starts a
    /// suspected blink, rad (2°: four times the binocular frame noise, under
    /// the 5° a blink pulls the gaze down).
    pub drop_min_rad: f64,
    /// The longest downward run that is a blink, s (a blink lasts 0.1–0.4 s).
    pub max_duration_s: f64,
}

impl Default for BlinkConfig {
    fn default() -> Self {
        Self {
            source: BlinkSource::Auto,
            au45_intensity_min: 1.0,
            drop_min_rad: 2f64.to_radians(),
            max_duration_s: 0.3,
        }
    }
}

/// Counts of what the gate did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct BlinkCounts {
    /// Blinks removed (a run of AU45 samples or a downward excursion).
    pub blinks: u64,
    /// Samples dropped as blink samples.
    pub samples_dropped: u64,
    /// Samples held back and then passed on (downward moves that were not
    /// blinks).
    pub samples_delayed: u64,
}

/// The blink gate (see the module documentation).
#[derive(Debug, Clone)]
pub struct BlinkGate {
    config: BlinkConfig,
    held: [Option<GazeSample>; HOLD],
    len: usize,
    /// Gaze angles of the last sample passed on, rad.
    baseline: Option<[f64; 2]>,
    in_au_blink: bool,
    counts: BlinkCounts,
}

impl BlinkGate {
    /// A gate with these parameters.
    pub fn new(config: BlinkConfig) -> Self {
        Self { config, held: [None; HOLD], len: 0, baseline: None, in_au_blink: false, counts: BlinkCounts::default() }
    }

    /// What the gate did so far.
    pub fn counts(&self) -> BlinkCounts {
        self.counts
    }

    /// Samples currently held back.
    pub fn held(&self) -> usize {
        self.len
    }

    /// Takes one sample and passes on, in time order, every sample that is
    /// not a blink sample and need no longer be held (none, this one, or
    /// held ones then this one).
    pub fn push(&mut self, sample: &GazeSample, mut emit: impl FnMut(&GazeSample)) {
        let has_au = sample.au45_intensity.is_some() || sample.au45_present.is_some();
        match self.config.source {
            BlinkSource::Off => emit(sample),
            BlinkSource::ActionUnit => self.push_au(sample, &mut emit),
            BlinkSource::Gaze => self.push_gaze(sample, &mut emit),
            BlinkSource::Auto if !has_au => self.push_gaze(sample, &mut emit),
            BlinkSource::Auto => {
                let mut open = None;
                self.push_au(sample, &mut |s: &GazeSample| open = Some(*s));
                if let Some(s) = open {
                    self.push_gaze(&s, &mut emit);
                }
            }
        }
    }

    fn push_au(&mut self, sample: &GazeSample, emit: &mut impl FnMut(&GazeSample)) {
        let closed = sample.au45_present.is_some_and(|c| c >= 0.5)
            || sample.au45_intensity.is_some_and(|r| r >= self.config.au45_intensity_min);
        if closed {
            if !self.in_au_blink {
                self.counts.blinks += 1;
            }
            self.in_au_blink = true;
            self.counts.samples_dropped += 1;
        } else {
            self.in_au_blink = false;
            emit(sample);
        }
    }

    fn push_gaze(&mut self, sample: &GazeSample, emit: &mut impl FnMut(&GazeSample)) {
        let a = [sample.gaze_angle_rad.x, sample.gaze_angle_rad.y];
        let Some(base) = self.baseline else {
            self.pass(sample, emit);
            return;
        };
        let threshold = self.config.drop_min_rad;
        let down = a[1] - base[1] > threshold && (a[0] - base[0]).abs() < threshold;
        let returned = (a[1] - base[1]).abs() < threshold && (a[0] - base[0]).abs() < threshold;
        if self.len == 0 {
            if down {
                self.hold(sample);
            } else {
                self.pass(sample, emit);
            }
            return;
        }
        let onset_t = self.held[0].map_or(sample.timestamp_s, |s| s.timestamp_s);
        if returned {
            // Down and back within the run: a blink.
            self.counts.blinks += 1;
            self.counts.samples_dropped += self.len as u64;
            self.len = 0;
            self.pass(sample, emit);
        } else if down && sample.timestamp_s - onset_t <= self.config.max_duration_s && self.len < HOLD {
            self.hold(sample);
        } else {
            // Looked down for longer than a blink lasts (or elsewhere): a
            // real move; pass the run on.
            self.release(emit);
            self.pass(sample, emit);
        }
    }

    fn hold(&mut self, sample: &GazeSample) {
        self.held[self.len] = Some(*sample);
        self.len += 1;
    }

    fn release(&mut self, emit: &mut impl FnMut(&GazeSample)) {
        for k in 0..self.len {
            if let Some(s) = self.held[k].take() {
                self.counts.samples_delayed += 1;
                emit(&s);
            }
        }
        self.len = 0;
    }

    fn pass(&mut self, sample: &GazeSample, emit: &mut impl FnMut(&GazeSample)) {
        self.baseline = Some([sample.gaze_angle_rad.x, sample.gaze_angle_rad.y]);
        emit(sample);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector2, Vector3};

    fn sample(t: f64, ax: f64, ay_deg: f64, au45: Option<f64>) -> GazeSample {
        GazeSample {
            frame: (t * 100.0) as u64,
            face_id: 0,
            timestamp_s: t,
            confidence: 0.95,
            gaze_0_in_camera: -Vector3::z(),
            gaze_1_in_camera: -Vector3::z(),
            gaze_angle_rad: Vector2::new(ax, ay_deg.to_radians()),
            head: None,
            eye_centres_in_camera_m: None,
            au45_intensity: au45,
            au45_present: None,
        }
    }

    fn run(gate: &mut BlinkGate, samples: &[GazeSample]) -> Vec<f64> {
        let mut out = Vec::new();
        for s in samples {
            gate.push(s, |p| out.push(p.timestamp_s));
        }
        out
    }

    #[test]
    fn a_drop_and_return_within_the_window_is_dropped() {
        // 25 Hz, a 5° drop from 0.4 to 0.56 s.
        let samples: Vec<GazeSample> = (0..30)
            .map(|k| {
                let t = k as f64 * 0.04;
                let drop = if (0.39..0.57).contains(&t) { 5.0 } else { 0.0 };
                sample(t, 0.0, 10.0 + drop, None)
            })
            .collect();
        let mut gate = BlinkGate::new(BlinkConfig::default());
        let out = run(&mut gate, &samples);
        assert_eq!(gate.counts().blinks, 1);
        assert_eq!(gate.counts().samples_dropped, 5);
        assert_eq!(out.len(), 25);
        assert!(out.iter().all(|t| !(0.39..0.57).contains(t)), "{out:?}");
    }

    #[test]
    fn a_real_downward_saccade_is_delayed_not_dropped() {
        let samples: Vec<GazeSample> =
            (0..40).map(|k| sample(k as f64 * 0.04, 0.0, if k >= 10 { 14.0 } else { 10.0 }, None)).collect();
        let mut gate = BlinkGate::new(BlinkConfig::default());
        let mut arrivals = Vec::new();
        for s in &samples {
            let now = s.timestamp_s;
            gate.push(s, |p| arrivals.push((p.timestamp_s, now)));
        }
        assert_eq!(arrivals.len(), 40);
        assert_eq!(gate.counts().blinks, 0);
        // The first samples after the move arrive once the run outlasts a blink.
        let (t, arrived) = arrivals[10];
        assert!((t - 0.4).abs() < 1e-9 && arrived > 0.4 + 0.3 - 1e-9 && arrived < 0.4 + 0.35, "{arrived}");
        // Upward and sideways moves pass at once.
        let up: Vec<GazeSample> =
            (0..20).map(|k| sample(k as f64 * 0.04, if k >= 5 { 0.2 } else { 0.0 }, 10.0, None)).collect();
        let mut gate = BlinkGate::new(BlinkConfig::default());
        assert_eq!(run(&mut gate, &up).len(), 20);
        assert_eq!(gate.counts().samples_delayed, 0);
    }

    #[test]
    fn action_unit_45_drops_closed_samples_without_delay() {
        let samples: Vec<GazeSample> = (0..20)
            .map(|k| {
                let closed = (8..11).contains(&k);
                sample(k as f64 * 0.04, 0.0, if closed { 14.0 } else { 10.0 }, Some(if closed { 2.5 } else { 0.2 }))
            })
            .collect();
        let mut gate = BlinkGate::new(BlinkConfig::default());
        let out = run(&mut gate, &samples);
        assert_eq!(out.len(), 17);
        assert_eq!(gate.counts(), BlinkCounts { blinks: 1, samples_dropped: 3, samples_delayed: 0 });
        // Off passes everything.
        let mut off = BlinkGate::new(BlinkConfig { source: BlinkSource::Off, ..BlinkConfig::default() });
        assert_eq!(run(&mut off, &samples).len(), 20);
    }
}
