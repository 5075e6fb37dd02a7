//! The saccade-reset filter: a change-point estimator for a gaze that rests
//! in fixations and jumps between them.
//!
//! Within a fixation the best estimate of where the operator looks is the
//! mean of every sample since the saccade into it: a window that grows as
//! the fixation lasts, so at rest its jitter falls below any fixed-window
//! mean's. Each new sample is tested against the fixation's *local level*,
//! the mean of its last [`SaccadeResetParams::local_samples`] samples (so
//! that the tracker's slow drift is not taken for a jump while the output
//! still averages the whole fixation): its distance, per axis in units of
//! the noise's robust standard deviation (1.4826 × the median absolute
//! residual of the last [`SCALE_WINDOW`] tested samples, estimated online
//! and kept across saccades and restarts), must stay within
//! [`SaccadeResetParams::threshold_sigma`]. A sample beyond it is a *jump
//! candidate*:
//!
//! - the output moves towards it at once, by
//!   [`SaccadeResetParams::follow_fraction`] of the way (a saccade moves
//!   the estimate on its first sample; 0 keeps the old estimate until the
//!   jump is confirmed);
//! - the next sample decides: consistent with the candidate, the jump is
//!   confirmed and the average restarts from the candidate; consistent with
//!   the old estimate, the candidate was an outlier (a gross error, a blink
//!   the gate let through) and is forgotten, the fixation's average goes
//!   on as if it had not come; consistent with neither (the gaze is still
//!   in flight), the newest sample becomes the candidate.
//! - A candidate caught in mid-saccade would bias the new average towards
//!   the old fixation for many samples: at the new fixation's third sample
//!   its first one is dropped from the average when it lies more than
//!   [`TRIM_SIGMA`] robust standard deviations from the mean of the two
//!   after it.
//!
//! Fixed-size state, no allocation per sample.

use nalgebra::Vector2;
use serde::Serialize;

use crate::GazeError;

/// Residuals the noise scale is estimated from, per axis.
pub const SCALE_WINDOW: usize = 32;
/// Residuals needed before jumps are tested (the first samples after
/// construction all join the estimate).
pub const MIN_RESIDUALS: usize = 8;
/// A new fixation's first sample is dropped from its average when it lies
/// farther than this from the mean of the next two, robust standard
/// deviations.
pub const TRIM_SIGMA: f64 = 2.0;
/// Smallest noise scale, m (the gaze angle's 3-decimal rounding alone is
/// about 4 mm on the bench; a constant input must not make every change a
/// jump).
pub const MIN_SCALE_M: f64 = 1e-3;
/// Largest local level window.
pub const MAX_LOCAL: usize = 16;
/// The robust standard deviation of a normal variable over its median
/// absolute deviation.
const MAD_TO_SIGMA: f64 = 1.4826;

/// Parameters of the saccade-reset filter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SaccadeResetParams {
    /// A sample farther than this from the estimate (root sum of squares of
    /// its per-axis distances in robust standard deviations) is a jump
    /// candidate.
    pub threshold_sigma: f64,
    /// Samples of the local level a new sample is tested against: the mean
    /// of the current fixation's last this many samples (1..=[`MAX_LOCAL`]),
    /// so that the tracker's slow drift within a fixation is not taken for
    /// a jump while the output still averages the whole fixation.
    pub local_samples: usize,
    /// How far the output moves towards a jump candidate before the next
    /// sample confirms it, 0..=1 (1: to the candidate; 0: the old estimate
    /// is kept until the jump is confirmed). A candidate is as likely a
    /// gross error as a saccade's first sample; less than 1 trades a little
    /// lag for the jitter of the errors it follows.
    pub follow_fraction: f64,
    /// A longer gap between samples (or time going back) restarts the
    /// filter, s.
    pub reset_gap_s: f64,
}

/// What the filter decided on the latest sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SaccadeEvent {
    /// The sample joined the current fixation's average.
    Joined,
    /// The sample is a jump candidate.
    Candidate,
    /// The sample confirmed the candidate: a new fixation started.
    Reset,
    /// The candidate was an outlier; the sample joined the old average.
    Rejected,
    /// The filter (re)started on this sample.
    Started,
}

/// Counts of the filter's decisions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SaccadeCounts {
    /// Confirmed jumps (new fixations).
    pub resets: u64,
    /// Candidates forgotten as outliers.
    pub rejected: u64,
    /// First samples of a fixation dropped as caught in mid-saccade.
    pub trimmed: u64,
}

/// Per-axis robust scale from a ring of absolute residuals.
#[derive(Debug, Clone)]
struct RobustScale {
    residuals: [[f64; SCALE_WINDOW]; 2],
    len: usize,
    head: usize,
}

impl RobustScale {
    fn new() -> Self {
        Self { residuals: [[0.0; SCALE_WINDOW]; 2], len: 0, head: 0 }
    }

    fn push(&mut self, r: Vector2<f64>) {
        self.residuals[0][self.head] = r.x.abs();
        self.residuals[1][self.head] = r.y.abs();
        self.head = (self.head + 1) % SCALE_WINDOW;
        self.len = (self.len + 1).min(SCALE_WINDOW);
    }

    fn ready(&self) -> bool {
        self.len >= MIN_RESIDUALS
    }

    /// The robust standard deviation of each axis, at least [`MIN_SCALE_M`].
    fn sigma(&self) -> Vector2<f64> {
        let axis = |a: usize| {
            let mut v = [0.0; SCALE_WINDOW];
            v[..self.len].copy_from_slice(&self.residuals[a][..self.len]);
            let v = &mut v[..self.len];
            let mid = self.len / 2;
            let (_, &mut upper, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
            let median = if self.len % 2 == 1 {
                upper
            } else {
                let lower = v[..mid].iter().copied().fold(f64::NEG_INFINITY, f64::max);
                0.5 * (lower + upper)
            };
            (MAD_TO_SIGMA * median).max(MIN_SCALE_M)
        };
        Vector2::new(axis(0), axis(1))
    }
}

/// A running mean of 2-D points.
#[derive(Debug, Clone, Copy)]
struct Average {
    sum: Vector2<f64>,
    n: usize,
}

impl Average {
    fn of(x: Vector2<f64>) -> Self {
        Self { sum: x, n: 1 }
    }

    fn add(&mut self, x: Vector2<f64>) {
        self.sum += x;
        self.n += 1;
    }

    fn mean(&self) -> Vector2<f64> {
        self.sum / self.n as f64
    }
}

/// The last samples of the current fixation.
#[derive(Debug, Clone, Copy)]
struct Recent {
    ring: [Vector2<f64>; MAX_LOCAL],
    len: usize,
    head: usize,
}

impl Recent {
    fn of(x: Vector2<f64>, window: usize) -> Self {
        let mut r = Self { ring: [Vector2::zeros(); MAX_LOCAL], len: 0, head: 0 };
        r.push(x, window);
        r
    }

    fn push(&mut self, x: Vector2<f64>, window: usize) {
        self.ring[self.head] = x;
        self.head = (self.head + 1) % window;
        self.len = (self.len + 1).min(window);
    }

    /// Removes the oldest sample (the trimmed first sample of a fixation,
    /// while the ring still holds every sample since it).
    fn drop_oldest(&mut self, window: usize) {
        if self.len > 0 {
            let oldest = (self.head + window - self.len) % window;
            // Shift the newer ones down over it.
            for k in 0..self.len - 1 {
                self.ring[(oldest + k) % window] = self.ring[(oldest + k + 1) % window];
            }
            self.head = (self.head + window - 1) % window;
            self.len -= 1;
        }
    }

    fn mean(&self, window: usize) -> (Vector2<f64>, usize) {
        let sum: Vector2<f64> = (0..self.len).map(|k| self.ring[(self.head + window - 1 - k) % window]).sum();
        (sum / self.len.max(1) as f64, self.len)
    }
}

/// The saccade-reset filter (see the module documentation).
#[derive(Debug, Clone)]
pub struct SaccadeReset {
    params: SaccadeResetParams,
    scale: RobustScale,
    fixation: Average,
    recent: Recent,
    /// The current fixation's first sample, until the trim test ran.
    first: Option<Vector2<f64>>,
    candidate: Option<Average>,
    last_t: f64,
    started: bool,
    event: SaccadeEvent,
    counts: SaccadeCounts,
}

impl SaccadeReset {
    /// A filter with these parameters (a positive, finite threshold).
    pub fn new(params: SaccadeResetParams) -> Result<Self, GazeError> {
        if params.local_samples == 0 || params.local_samples > MAX_LOCAL {
            return Err(GazeError::BadConfig {
                field: "local_samples",
                reason: format!("{} is not in 1..={MAX_LOCAL}", params.local_samples),
            });
        }
        if !(0.0..=1.0).contains(&params.follow_fraction) {
            return Err(GazeError::BadConfig {
                field: "follow_fraction",
                reason: format!("{} is not in 0..=1", params.follow_fraction),
            });
        }
        if !(params.threshold_sigma > 0.0 && params.threshold_sigma.is_finite()) {
            return Err(GazeError::BadConfig {
                field: "threshold_sigma",
                reason: format!("{} must be positive and finite", params.threshold_sigma),
            });
        }
        Ok(Self {
            params,
            scale: RobustScale::new(),
            fixation: Average::of(Vector2::zeros()),
            recent: Recent::of(Vector2::zeros(), 1),
            first: None,
            candidate: None,
            last_t: f64::NAN,
            started: false,
            event: SaccadeEvent::Started,
            counts: SaccadeCounts::default(),
        })
    }

    /// What the filter decided on the latest sample.
    pub fn last_event(&self) -> SaccadeEvent {
        self.event
    }

    /// The filter's decisions so far.
    pub fn counts(&self) -> SaccadeCounts {
        self.counts
    }

    /// Distance of `r` in robust standard deviations of a difference
    /// between a sample and a mean of `n` samples.
    fn distance(sigma: &Vector2<f64>, r: Vector2<f64>, n: usize) -> f64 {
        let spread = (1.0 + 1.0 / n as f64).sqrt();
        (r.x / sigma.x).hypot(r.y / sigma.y) / spread
    }

    /// Adds the sample taken at `t` and returns the estimate.
    pub fn filter(&mut self, t: f64, x: Vector2<f64>) -> Vector2<f64> {
        let dt = t - self.last_t;
        if !self.started || dt.is_nan() || dt < 0.0 || dt > self.params.reset_gap_s {
            // The noise scale is the tracker's and outlives a restart.
            self.started = true;
            self.last_t = t;
            self.fixation = Average::of(x);
            self.recent = Recent::of(x, self.params.local_samples);
            self.first = None;
            self.candidate = None;
            self.event = SaccadeEvent::Started;
            return x;
        }
        self.last_t = t;
        let window = self.params.local_samples;
        let (local, m) = self.recent.mean(window);
        let estimate = self.fixation.mean();
        if !self.scale.ready() {
            self.scale.push((x - local) / (1.0 + 1.0 / m as f64).sqrt());
            self.join(x);
            return self.fixation.mean();
        }
        let sigma = self.scale.sigma();
        let k = self.params.threshold_sigma;
        let from_old = Self::distance(&sigma, x - local, m);
        let Some(candidate) = self.candidate else {
            self.scale.push((x - local) / (1.0 + 1.0 / m as f64).sqrt());
            if from_old <= k {
                self.join(x);
                return self.fixation.mean();
            }
            self.candidate = Some(Average::of(x));
            self.event = SaccadeEvent::Candidate;
            return self.provisional(estimate, x);
        };
        let from_new = Self::distance(&sigma, x - candidate.mean(), candidate.n);
        if from_new <= k && !(from_old <= k && from_old < from_new) {
            // Confirmed: a new fixation from the candidate on.
            self.scale.push((x - candidate.mean()) / (1.0 + 1.0 / candidate.n as f64).sqrt());
            self.fixation = candidate;
            self.recent = Recent::of(candidate.mean(), window);
            self.first = (candidate.n == 1).then_some(candidate.sum);
            self.candidate = None;
            self.counts.resets += 1;
            self.join(x);
            self.event = SaccadeEvent::Reset;
            return self.fixation.mean();
        }
        self.scale.push((x - local) / (1.0 + 1.0 / m as f64).sqrt());
        if from_old <= k {
            self.candidate = None;
            self.counts.rejected += 1;
            self.join(x);
            self.event = SaccadeEvent::Rejected;
            return self.fixation.mean();
        }
        // Still in flight: the newest sample is the candidate.
        self.candidate = Some(Average::of(x));
        self.event = SaccadeEvent::Candidate;
        self.provisional(estimate, x)
    }

    /// The output on a jump candidate `x`: the estimate moved towards it by
    /// the follow fraction.
    fn provisional(&self, estimate: Vector2<f64>, x: Vector2<f64>) -> Vector2<f64> {
        estimate + (x - estimate) * self.params.follow_fraction
    }

    /// `x` joins the current fixation.
    fn join(&mut self, x: Vector2<f64>) {
        let window = self.params.local_samples;
        self.fixation.add(x);
        self.recent.push(x, window);
        self.event = SaccadeEvent::Joined;
        if self.fixation.n == 3
            && let Some(first) = self.first.take()
        {
            let rest = (self.fixation.sum - first) / 2.0;
            if self.scale.ready() && Self::distance(&self.scale.sigma(), first - rest, 2) > TRIM_SIGMA {
                self.fixation.sum -= first;
                self.fixation.n -= 1;
                if self.recent.len == 3 {
                    self.recent.drop_oldest(window);
                }
                self.counts.trimmed += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn filter(threshold_sigma: f64, follow_fraction: f64) -> SaccadeReset {
        SaccadeReset::new(SaccadeResetParams { threshold_sigma, local_samples: 4, follow_fraction, reset_gap_s: 1.0 })
            .unwrap()
    }

    #[test]
    fn at_rest_it_is_the_mean_of_every_sample_it_kept() {
        let mut f = filter(3.5, 1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.02).unwrap();
        let (mut sum, mut n, mut last, mut candidates) = (Vector2::zeros(), 0.0, Vector2::zeros(), 0);
        for k in 0..200 {
            let x = Vector2::new(0.4 + noise.sample(&mut rng), -0.1 + noise.sample(&mut rng));
            last = f.filter(k as f64 * 0.04, x);
            match f.last_event() {
                // A rejection forgets the candidate before it and keeps this sample.
                SaccadeEvent::Joined | SaccadeEvent::Started | SaccadeEvent::Rejected => {
                    sum += x;
                    n += 1.0;
                }
                SaccadeEvent::Candidate => candidates += 1,
                SaccadeEvent::Reset => panic!("sample {k}: a reset on noise at rest"),
            }
        }
        assert!(candidates <= 3, "{candidates} candidates");
        if f.last_event() != SaccadeEvent::Candidate {
            assert!((last - sum / n).norm() < 1e-12, "{last} vs {}", sum / n);
        }
        // The mean of ~200 samples: its error is σ/√200 = 1.4 mm per axis.
        assert!((last - Vector2::new(0.4, -0.1)).norm() < 0.006, "{last}");
    }

    #[test]
    fn a_step_of_twice_the_threshold_resets_within_two_samples() {
        let (sigma, k) = (0.02, 3.5);
        let noise = Normal::new(0.0, sigma).unwrap();
        let (mut moved_first, mut reset_second, mut averaged, mut error_sum, trials) = (0u64, 0u64, 0u64, 0.0, 200u64);
        for trial in 0..trials {
            let mut rng = ChaCha8Rng::seed_from_u64(100 + trial);
            let mut f = filter(k, 1.0);
            let mut t = 0.0;
            let mut sample = |f: &mut SaccadeReset, x: f64, rng: &mut ChaCha8Rng| {
                t += 0.04;
                f.filter(t, Vector2::new(x + noise.sample(rng), noise.sample(rng)))
            };
            for _ in 0..60 {
                sample(&mut f, 0.0, &mut rng);
            }
            let step = 2.0 * k * sigma;
            // (Noise alone may have reset it before: count from here.)
            let before = f.counts().resets;
            let first = sample(&mut f, step, &mut rng);
            moved_first += u64::from(first.x > 0.5 * step);
            sample(&mut f, step, &mut rng);
            reset_second += u64::from(f.counts().resets == before + 1);
            // After the reset the estimate averages the new fixation only
            // (checked whenever a sample joined it).
            for i in 0..40 {
                let y = sample(&mut f, step, &mut rng);
                if i >= 10 && f.last_event() == SaccadeEvent::Joined {
                    error_sum += (y.x - step).abs();
                    averaged += 1;
                }
            }
        }
        // A 2K σ step along one axis is beyond K (2-D) unless the noise
        // pulls it back by K σ; confirmation needs the second sample within
        // K of the first (their difference has √2 σ per axis).
        assert!(moved_first >= trials - 2, "{moved_first} of {trials}");
        assert!(reset_second >= trials * 95 / 100, "{reset_second} of {trials}");
        assert!(averaged >= trials * 25, "{averaged} checks");
        // The mean of 10–40 samples: about σ/5 off on average.
        let mean_error = error_sum / averaged as f64;
        assert!(mean_error < 0.35 * sigma, "mean error {mean_error}");
    }

    #[test]
    fn noise_alone_resets_less_often_than_the_threshold_allows() {
        // White Gaussian noise: the 2-D distance in σ of a sample from the
        // local level is Rayleigh, P(> K) = exp(−K²/2) (1.1 % at K = 3). A
        // false reset needs a candidate and then a second sample nearer to
        // it than to the level: under a third of the candidates, and under
        // one in 1000 samples from K = 4 on.
        let mut results = Vec::new();
        for k in [2.5, 3.0, 3.5, 4.0, 4.5] {
            let mut f = filter(k, 1.0);
            let mut rng = ChaCha8Rng::seed_from_u64(17);
            let noise = Normal::new(0.0, 0.03).unwrap();
            let samples = 50_000;
            let mut candidates = 0u64;
            for i in 0..samples {
                f.filter(i as f64 * 0.04, Vector2::new(noise.sample(&mut rng), 0.5 * noise.sample(&mut rng)));
                candidates += u64::from(f.last_event() == SaccadeEvent::Candidate);
            }
            let rate = f.counts().resets as f64 / samples as f64;
            let candidate_rate = candidates as f64 / samples as f64;
            let bound = (-k * k / 2.0f64).exp();
            eprintln!("K {k}: candidates {candidate_rate:.4} (bound {bound:.4}), resets {rate:.5}");
            results.push((k, candidate_rate, rate, bound));
        }
        for (k, candidate_rate, rate, bound) in results {
            // The scale is a median of 32 residuals, ±20 %: the candidate
            // rate lies between the tail at the true σ and at 0.75 σ.
            let loose = (-(0.75 * k) * (0.75 * k) / 2.0f64).exp();
            assert!(candidate_rate > bound && candidate_rate < loose, "K {k}: {candidate_rate} vs {bound}..{loose}");
            assert!(rate < candidate_rate / 3.0, "K {k}: false resets {rate}, candidates {candidate_rate}");
            if k >= 4.0 {
                assert!(rate < 1e-3, "K {k}: false resets {rate} per sample");
            }
        }
    }

    #[test]
    fn a_lone_outlier_is_followed_once_then_forgotten() {
        let mut f = filter(3.0, 1.0);
        let mut held = filter(3.0, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let noise = Normal::new(0.0, 0.01).unwrap();
        let mut t = 0.0;
        let mut before = (Vector2::zeros(), Vector2::zeros());
        for _ in 0..50 {
            t += 0.04;
            let x = Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng));
            before = (f.filter(t, x), held.filter(t, x));
        }
        t += 0.04;
        let outlier = Vector2::new(0.3, 0.0);
        assert_eq!(f.filter(t, outlier), outlier, "followed at once");
        assert_eq!(held.filter(t, outlier), before.1, "held until confirmed");
        let mut partial = filter(3.0, 0.5);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut estimate = Vector2::zeros();
        for k in 0..50 {
            estimate =
                partial.filter(0.04 * (k + 1) as f64, Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)));
        }
        let halfway = partial.filter(t, outlier);
        assert!((halfway - (estimate + outlier) / 2.0).norm() < 1e-12, "half way: {halfway}");
        t += 0.04;
        let back = Vector2::new(0.001, -0.001);
        let after = f.filter(t, back);
        assert_eq!(f.last_event(), SaccadeEvent::Rejected);
        assert_eq!(f.counts(), SaccadeCounts { resets: 0, rejected: 1, trimmed: 0 });
        // The outlier never entered the average.
        assert!((after - (before.0 * 50.0 + back) / 51.0).norm() < 1e-12);
    }

    #[test]
    fn a_sample_caught_in_mid_saccade_leaves_the_new_average() {
        // Deterministic noise of ±5 mm along x: residuals of ±5 mm from the
        // local level of 4 samples, a robust σ of 6.6 mm.
        let run = |flight: f64| {
            let mut f = filter(3.0, 1.0);
            let mut t = 0.0;
            let mut k = 0;
            let mut sample = |f: &mut SaccadeReset, x: f64, noisy: bool| {
                t += 0.04;
                k += 1;
                let e = if noisy { if k % 2 == 0 { 0.005 } else { -0.005 } } else { 0.0 };
                f.filter(t, Vector2::new(x + e, 0.0))
            };
            for _ in 0..40 {
                sample(&mut f, 0.0, true);
            }
            sample(&mut f, flight, false);
            let mut y = Vector2::zeros();
            for _ in 0..3 {
                y = sample(&mut f, 0.2, true);
            }
            (f.counts(), y)
        };
        // Far from the landing point: the landing sample takes over the
        // candidate, the flight sample never enters the average.
        let (counts, y) = run(0.12);
        assert_eq!(counts, SaccadeCounts { resets: 1, rejected: 0, trimmed: 0 });
        assert!((y.x - 0.2).abs() < 0.004, "{y}");
        // Near it: confirmed with the landing sample, then trimmed.
        let (counts, y) = run(0.178);
        assert_eq!(counts, SaccadeCounts { resets: 1, rejected: 0, trimmed: 1 });
        assert!((y.x - 0.2).abs() < 0.004, "{y}");
    }

    #[test]
    fn a_restart_keeps_the_noise_scale() {
        let mut f = filter(3.0, 1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let noise = Normal::new(0.0, 0.01).unwrap();
        for k in 0..40 {
            f.filter(k as f64 * 0.04, Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)));
        }
        let x = f.filter(10.0, Vector2::new(1.0, 1.0));
        assert_eq!((x, f.last_event()), (Vector2::new(1.0, 1.0), SaccadeEvent::Started));
        f.filter(10.04, Vector2::new(1.3, 1.0));
        assert_eq!(f.last_event(), SaccadeEvent::Candidate, "tested at once after the restart");
    }

    #[test]
    fn a_bad_threshold_is_refused() {
        let good =
            SaccadeResetParams { threshold_sigma: 3.0, local_samples: 4, follow_fraction: 1.0, reset_gap_s: 1.0 };
        for k in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let bad = SaccadeResetParams { threshold_sigma: k, ..good };
            assert!(matches!(SaccadeReset::new(bad), Err(GazeError::BadConfig { field: "threshold_sigma", .. })));
        }
        for w in [-0.1, 1.5, f64::NAN] {
            let bad = SaccadeResetParams { follow_fraction: w, ..good };
            assert!(matches!(SaccadeReset::new(bad), Err(GazeError::BadConfig { field: "follow_fraction", .. })));
        }
        for l in [0, MAX_LOCAL + 1] {
            let bad = SaccadeResetParams { local_samples: l, ..good };
            assert!(matches!(SaccadeReset::new(bad), Err(GazeError::BadConfig { field: "local_samples", .. })));
        }
    }
}
