//! Fixations before the arm follows: a dispersion-based (I-DT) classifier
//! on the filtered gaze point.
//!
//! The arm follows a fixation, not every sample. [`FixationHold`] sits
//! between the filter and the controller. Each point within
//! [`FixationConfig::radius_m`] of the current fixation's centroid joins it,
//! and the controller is given that centroid: the mean of every point of the
//! fixation so far, so the target steadies as the operator dwells and the
//! TCP can settle within its stop distance. Points outside the radius form a
//! candidate run. The run becomes the new fixation once it spans
//! [`FixationConfig::min_duration_s`] and [`FixationConfig::min_samples`]
//! while all its points stay within the radius of the run's own centroid
//! (the I-DT dispersion test, Salvucci and Goldberg, ETRA 2000); a point
//! that breaks the dispersion restarts the run from itself. A point back
//! inside the current fixation ends the run, which is then discarded. So a
//! lone outlier, a blink that got past the blink gate (a half sine of
//! 0.2 s whose points are spread along its path) and the flight of a
//! saccade never move the target; a new fixation moves it after
//! `min_duration_s`.
//!
//! Slow pursuit is followed as a staircase of fixations one radius apart.
//! A gap longer than the reset gap, or a gaze off the work plane, ends the
//! fixation. Fixed-size, no allocation.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::GazeError;

/// Most points in a candidate run (0.5 s at 30 Hz).
const MAX_RUN: usize = 16;

/// Parameters of the fixation classifier.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FixationConfig {
    /// A point within this distance of a fixation's centroid belongs to it,
    /// m (0.15: under the 175 mm between the bundled sessions' nearest
    /// targets, over twice the raw gaze point's 40–60 mm scatter at rest;
    /// chosen on seeds 101–132, see docs/gaze.md).
    pub radius_m: f64,
    /// A candidate run becomes a fixation once it spans this long, s (over
    /// the 0.11 s a 0.2 s blink's points stay within the radius at its
    /// lowest).
    pub min_duration_s: f64,
    /// … and holds at least this many points (2: one displaced sample never
    /// moves the target, at 2–3 Hz either).
    pub min_samples: usize,
}

impl Default for FixationConfig {
    fn default() -> Self {
        Self { radius_m: 0.15, min_duration_s: 0.15, min_samples: 2 }
    }
}

impl FixationConfig {
    /// Checks the ranges: positive radius and duration, 1..=16 samples.
    pub fn validate(&self) -> Result<(), GazeError> {
        let bad = |field, reason: String| Err(GazeError::BadConfig { field, reason });
        if !(self.radius_m > 0.0 && self.radius_m.is_finite()) {
            return bad("radius_m", format!("{} is not a positive distance", self.radius_m));
        }
        if !(self.min_duration_s >= 0.0 && self.min_duration_s.is_finite()) {
            return bad("min_duration_s", format!("{} is not a duration", self.min_duration_s));
        }
        if self.min_samples == 0 || self.min_samples > MAX_RUN {
            return bad("min_samples", format!("{} is not in 1..={MAX_RUN}", self.min_samples));
        }
        Ok(())
    }
}

/// The online I-DT fixation classifier (see the module documentation).
#[derive(Debug, Clone)]
pub struct FixationHold {
    config: FixationConfig,
    reset_gap_s: f64,
    /// Sum and count of the current fixation's points.
    sum: Vector2<f64>,
    count: usize,
    run: [(f64, Vector2<f64>); MAX_RUN],
    run_len: usize,
    last_t: f64,
    fixations: u64,
}

impl FixationHold {
    /// A classifier; a gap longer than `reset_gap_s` between points (or time
    /// going back) ends the current fixation.
    pub fn new(config: FixationConfig, reset_gap_s: f64) -> Result<Self, GazeError> {
        config.validate()?;
        Ok(Self {
            config,
            reset_gap_s,
            sum: Vector2::zeros(),
            count: 0,
            run: [(0.0, Vector2::zeros()); MAX_RUN],
            run_len: 0,
            last_t: f64::NAN,
            fixations: 0,
        })
    }

    /// Fixations started so far.
    pub fn fixations(&self) -> u64 {
        self.fixations
    }

    /// Ends the current fixation (the gaze left the work plane).
    pub fn reset(&mut self) {
        self.count = 0;
        self.run_len = 0;
    }

    /// Takes the filtered point of the sample at `t` and returns the point
    /// the arm follows: the current fixation's centroid.
    pub fn push(&mut self, t: f64, x: Vector2<f64>) -> Vector2<f64> {
        if !(t - self.last_t >= 0.0 && t - self.last_t <= self.reset_gap_s) {
            self.reset();
        }
        self.last_t = t;
        let radius = self.config.radius_m;
        if self.count == 0 {
            self.start(&[(t, x)]);
            return x;
        }
        let centroid = self.sum / self.count as f64;
        if (x - centroid).norm() <= radius {
            self.sum += x;
            self.count += 1;
            self.run_len = 0;
            return self.sum / self.count as f64;
        }
        // Outside: extend the candidate run, restarting it if the point
        // breaks its dispersion (or the run is full).
        let run_mean = |run: &[(f64, Vector2<f64>)]| run.iter().map(|p| p.1).sum::<Vector2<f64>>() / run.len() as f64;
        if self.run_len == MAX_RUN {
            self.run.copy_within(1.., 0);
            self.run_len -= 1;
        }
        self.run[self.run_len] = (t, x);
        self.run_len += 1;
        let mean = run_mean(&self.run[..self.run_len]);
        if self.run[..self.run_len].iter().any(|p| (p.1 - mean).norm() > radius) {
            self.run[0] = (t, x);
            self.run_len = 1;
        }
        let span = t - self.run[0].0;
        if self.run_len >= self.config.min_samples && span >= self.config.min_duration_s {
            let run = self.run;
            let len = self.run_len;
            self.start(&run[..len]);
        }
        self.sum / self.count as f64
    }

    fn start(&mut self, points: &[(f64, Vector2<f64>)]) {
        self.sum = points.iter().map(|p| p.1).sum();
        self.count = points.len();
        self.run_len = 0;
        self.fixations += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hold() -> FixationHold {
        FixationHold::new(FixationConfig::default(), 1.0).unwrap()
    }

    #[test]
    fn a_dwell_steadies_the_target_on_its_centroid() {
        let mut f = hold();
        let mut out = Vector2::zeros();
        // ±30 mm alternating about (0.5, 0.1).
        for k in 0..40 {
            let s = if k % 2 == 0 { 0.03 } else { -0.03 };
            out = f.push(k as f64 * 0.04, Vector2::new(0.5 + s, 0.1 - s));
        }
        assert!((out - Vector2::new(0.5, 0.1)).norm() < 1e-9, "{out}");
        assert_eq!(f.fixations(), 1);
    }

    #[test]
    fn outliers_and_a_scattered_run_never_move_the_target_and_a_new_dwell_does() {
        let mut f = hold();
        let mut t = 0.0;
        let mut step = |f: &mut FixationHold, x: f64, y: f64| {
            t += 0.04;
            f.push(t, Vector2::new(x, y))
        };
        for _ in 0..10 {
            step(&mut f, 0.0, 0.0);
        }
        // A lone outlier 0.4 m away, then a blink-like sweep of points
        // 0.2 m apart (never three within the radius of their own centroid).
        assert_eq!(step(&mut f, -0.4, 0.0), Vector2::zeros());
        for k in 1..6 {
            assert_eq!(step(&mut f, -0.3 - 0.2 * k as f64, 0.0), Vector2::zeros());
        }
        assert_eq!(step(&mut f, 0.0, 0.0), Vector2::zeros());
        assert_eq!(f.fixations(), 1);
        // A new dwell 0.2 m away: the target moves after 0.15 s (5 points at 25 Hz).
        let moved: Vec<bool> = (0..6).map(|_| step(&mut f, 0.0, 0.2).y > 0.1).collect();
        assert_eq!(moved, [false, false, false, false, true, true]);
        assert_eq!(f.fixations(), 2);
        // A gap longer than the reset gap starts afresh at the new point.
        assert_eq!(f.push(100.0, Vector2::new(0.5, 0.5)), Vector2::new(0.5, 0.5));
    }

    #[test]
    fn bad_parameters_are_refused_by_name() {
        let bad = FixationConfig { radius_m: 0.0, ..FixationConfig::default() };
        assert!(matches!(FixationHold::new(bad, 1.0), Err(GazeError::BadConfig { field: "radius_m", .. })));
        let bad = FixationConfig { min_samples: 0, ..FixationConfig::default() };
        assert!(matches!(FixationHold::new(bad, 1.0), Err(GazeError::BadConfig { field: "min_samples", .. })));
    }
}
