//! Filters of the gaze point on its timestamped stream.
//!
//! OpenFace's frame rate is irregular, so both filters take the sample's
//! timestamp: the moving mean resets after a gap or a clock jump, the One
//! Euro filter computes its smoothing factors from the actual interval.
//! Both are fixed-size and allocate nothing.

use std::fmt;
use std::str::FromStr;

use nalgebra::Vector2;
use serde::Serialize;

use crate::GazeError;
use crate::saccade::{SaccadeReset, SaccadeResetParams};

/// Largest moving-mean window.
pub const MAX_WINDOW: usize = 64;

/// Mean of the last N samples (the dissertation's "moving mean filter",
/// N = 5 and 10). For samples `T` apart its lag is `(N − 1) T / 2`.
#[derive(Debug, Clone)]
pub struct MovingMean {
    window: usize,
    reset_gap_s: f64,
    buffer: [Vector2<f64>; MAX_WINDOW],
    len: usize,
    head: usize,
    last_t: f64,
}

impl MovingMean {
    /// A window of `window` samples (1..=[`MAX_WINDOW`]); a gap between
    /// samples longer than `reset_gap_s` (or time going back) starts afresh.
    pub fn new(window: usize, reset_gap_s: f64) -> Result<Self, GazeError> {
        if window == 0 || window > MAX_WINDOW {
            return Err(GazeError::BadConfig {
                field: "window",
                reason: format!("{window} is not in 1..={MAX_WINDOW}"),
            });
        }
        Ok(Self { window, reset_gap_s, buffer: [Vector2::zeros(); MAX_WINDOW], len: 0, head: 0, last_t: f64::NAN })
    }

    /// Adds the sample taken at `t` and returns the mean of the window.
    pub fn filter(&mut self, t: f64, x: Vector2<f64>) -> Vector2<f64> {
        if !(t - self.last_t >= 0.0 && t - self.last_t <= self.reset_gap_s) {
            self.len = 0;
        }
        self.last_t = t;
        self.buffer[self.head] = x;
        self.head = (self.head + 1) % self.window;
        self.len = (self.len + 1).min(self.window);
        let sum: Vector2<f64> = if self.len == self.window {
            self.buffer[..self.window].iter().sum()
        } else {
            // Before the window fills, the newest `len` samples end at head.
            (0..self.len).map(|k| self.buffer[(self.head + self.window - 1 - k) % self.window]).sum()
        };
        sum / self.len as f64
    }
}

/// The One Euro filter (Casiez, Roussel, Vogel, CHI 2012): a first-order
/// low-pass whose cutoff rises with the signal's speed,
/// `f_c = min_cutoff + β |ẋ|`, with `ẋ` itself low-passed at `d_cutoff`.
/// At rest it smooths like a low cutoff; in a saccade it follows with
/// little lag. The smoothing factor for an interval `Δt` is
/// `α = 1 / (1 + τ/Δt)`, `τ = 1 / (2π f_c)`.
#[derive(Debug, Clone)]
pub struct OneEuro {
    params: OneEuroParams,
    estimate: Vector2<f64>,
    speed: Vector2<f64>,
    last_t: f64,
    started: bool,
}

/// Parameters of the One Euro filter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OneEuroParams {
    /// Cutoff at rest, Hz.
    pub min_cutoff_hz: f64,
    /// Cutoff increase per m/s of speed, Hz·s/m.
    pub beta: f64,
    /// Cutoff of the speed estimate, Hz (1 Hz in the paper).
    pub d_cutoff_hz: f64,
    /// A longer gap (or time going back) restarts the filter, s.
    pub reset_gap_s: f64,
}

fn smoothing(cutoff_hz: f64, dt: f64) -> f64 {
    let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
    1.0 / (1.0 + tau / dt)
}

impl OneEuro {
    /// A filter with these parameters (cutoffs must be positive, β ≥ 0).
    pub fn new(params: OneEuroParams) -> Result<Self, GazeError> {
        let bad = |field, v: f64| GazeError::BadConfig { field, reason: format!("{v} must be positive and finite") };
        if !(params.min_cutoff_hz > 0.0 && params.min_cutoff_hz.is_finite()) {
            return Err(bad("min_cutoff_hz", params.min_cutoff_hz));
        }
        if !(params.d_cutoff_hz > 0.0 && params.d_cutoff_hz.is_finite()) {
            return Err(bad("d_cutoff_hz", params.d_cutoff_hz));
        }
        if !(params.beta >= 0.0 && params.beta.is_finite()) {
            return Err(GazeError::BadConfig { field: "beta", reason: format!("{} must be ≥ 0", params.beta) });
        }
        Ok(Self { params, estimate: Vector2::zeros(), speed: Vector2::zeros(), last_t: f64::NAN, started: false })
    }

    /// Adds the sample taken at `t` and returns the filtered value.
    pub fn filter(&mut self, t: f64, x: Vector2<f64>) -> Vector2<f64> {
        let dt = t - self.last_t;
        if !self.started || dt.is_nan() || dt < 0.0 || dt > self.params.reset_gap_s {
            self.started = true;
            self.last_t = t;
            self.estimate = x;
            self.speed = Vector2::zeros();
            return x;
        }
        if dt == 0.0 {
            // A repeated timestamp carries no time to filter over.
            return self.estimate;
        }
        self.last_t = t;
        let raw_speed = (x - self.estimate) / dt;
        // Written as x̂ + α (x − x̂) so that a constant passes exactly.
        self.speed += (raw_speed - self.speed) * smoothing(self.params.d_cutoff_hz, dt);
        let cutoff = self.params.min_cutoff_hz + self.params.beta * self.speed.norm();
        self.estimate += (x - self.estimate) * smoothing(cutoff, dt);
        self.estimate
    }
}

/// Which filter to apply, as the CLI spells it:
/// `none`, `mean:N`, `one-euro:MIN_CUTOFF,BETA` (derivative cutoff 1 Hz, as
/// in the paper), `one-euro:MIN_CUTOFF,BETA,D_CUTOFF`, or
/// `saccade-reset:K,L` / `saccade-reset:K,L,W` (threshold K robust
/// standard deviations from the mean of the fixation's last L samples; the
/// output moves the fraction W, default 1, towards a jump candidate).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FilterSpec {
    /// The raw gaze point.
    None,
    /// Moving mean of `window` samples.
    Mean {
        /// Samples in the window.
        window: usize,
    },
    /// One Euro filter.
    OneEuro {
        /// Cutoff at rest, Hz.
        min_cutoff_hz: f64,
        /// Speed coefficient, Hz·s/m.
        beta: f64,
    },
    /// One Euro filter with its third parameter, the cutoff of the speed
    /// estimate, given (a lower one gives a steadier speed estimate: noise
    /// at rest raises the cutoff less, a sustained motion still does).
    OneEuroWithDCutoff {
        /// Cutoff at rest, Hz.
        min_cutoff_hz: f64,
        /// Speed coefficient, Hz·s/m.
        beta: f64,
        /// Cutoff of the speed estimate, Hz.
        d_cutoff_hz: f64,
    },
    /// Saccade-reset filter ([`crate::saccade`]).
    SaccadeReset {
        /// Jump threshold, robust standard deviations.
        threshold_sigma: f64,
        /// Samples of the local level jumps are tested against.
        local_samples: usize,
        /// Fraction of the way the output moves towards a jump candidate.
        follow_fraction: f64,
    },
}

impl FilterSpec {
    /// The One Euro parameters `(min_cutoff_hz, beta, d_cutoff_hz)` of a One
    /// Euro spec (`d_cutoff_hz` = 1 Hz for [`FilterSpec::OneEuro`]).
    pub fn one_euro_parameters(&self) -> Option<(f64, f64, f64)> {
        match *self {
            Self::OneEuro { min_cutoff_hz, beta } => Some((min_cutoff_hz, beta, 1.0)),
            Self::OneEuroWithDCutoff { min_cutoff_hz, beta, d_cutoff_hz } => Some((min_cutoff_hz, beta, d_cutoff_hz)),
            Self::None | Self::Mean { .. } | Self::SaccadeReset { .. } => None,
        }
    }
}

impl fmt::Display for FilterSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::None => write!(f, "none"),
            Self::Mean { window } => write!(f, "mean:{window}"),
            Self::OneEuro { min_cutoff_hz, beta } => write!(f, "one-euro:{min_cutoff_hz},{beta}"),
            Self::OneEuroWithDCutoff { min_cutoff_hz, beta, d_cutoff_hz } => {
                write!(f, "one-euro:{min_cutoff_hz},{beta},{d_cutoff_hz}")
            }
            Self::SaccadeReset { threshold_sigma, local_samples, follow_fraction } if *follow_fraction == 1.0 => {
                write!(f, "saccade-reset:{threshold_sigma},{local_samples}")
            }
            Self::SaccadeReset { threshold_sigma, local_samples, follow_fraction } => {
                write!(f, "saccade-reset:{threshold_sigma},{local_samples},{follow_fraction}")
            }
        }
    }
}

impl FromStr for FilterSpec {
    type Err = GazeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |reason: &str| GazeError::BadFilter { spec: s.to_string(), reason: reason.to_string() };
        let (kind, args) = s.split_once(':').unwrap_or((s, ""));
        match kind.trim() {
            "none" | "raw" if args.is_empty() => Ok(Self::None),
            "mean" => {
                let window: usize = args.trim().parse().map_err(|_| bad("expected mean:N with N a whole number"))?;
                if window == 0 || window > MAX_WINDOW {
                    return Err(bad(&format!("N must be in 1..={MAX_WINDOW}")));
                }
                Ok(Self::Mean { window })
            }
            "one-euro" | "one_euro" | "1euro" => {
                let expected = "expected one-euro:MIN_CUTOFF,BETA or one-euro:MIN_CUTOFF,BETA,D_CUTOFF";
                let parts: Vec<&str> = args.split(',').map(str::trim).collect();
                if parts.len() != 2 && parts.len() != 3 {
                    return Err(bad(expected));
                }
                let min_cutoff_hz: f64 = parts[0].parse().map_err(|_| bad("MIN_CUTOFF is not a number"))?;
                let beta: f64 = parts[1].parse().map_err(|_| bad("BETA is not a number"))?;
                if !(min_cutoff_hz > 0.0 && min_cutoff_hz.is_finite()) {
                    return Err(bad("MIN_CUTOFF must be positive (Hz)"));
                }
                if !(beta >= 0.0 && beta.is_finite()) {
                    return Err(bad("BETA must be ≥ 0"));
                }
                let Some(d) = parts.get(2) else {
                    return Ok(Self::OneEuro { min_cutoff_hz, beta });
                };
                let d_cutoff_hz: f64 = d.parse().map_err(|_| bad("D_CUTOFF is not a number"))?;
                if !(d_cutoff_hz > 0.0 && d_cutoff_hz.is_finite()) {
                    return Err(bad("D_CUTOFF must be positive (Hz)"));
                }
                Ok(Self::OneEuroWithDCutoff { min_cutoff_hz, beta, d_cutoff_hz })
            }
            "saccade-reset" => {
                let parts: Vec<&str> = args.split(',').map(str::trim).collect();
                let follow_fraction = match parts[..] {
                    [_, _] => 1.0,
                    [_, _, w] => w.parse().map_err(|_| bad("W is not a number"))?,
                    _ => return Err(bad("expected saccade-reset:K,L or saccade-reset:K,L,W")),
                };
                if !(0.0..=1.0).contains(&follow_fraction) {
                    return Err(bad("W must be in [0, 1]"));
                }
                let threshold_sigma: f64 = parts[0].parse().map_err(|_| bad("K is not a number"))?;
                if !(threshold_sigma > 0.0 && threshold_sigma.is_finite()) {
                    return Err(bad("K must be positive (robust standard deviations)"));
                }
                let local_samples: usize = parts[1].parse().map_err(|_| bad("L is not a whole number"))?;
                if local_samples == 0 || local_samples > crate::saccade::MAX_LOCAL {
                    return Err(bad(&format!("L must be in 1..={}", crate::saccade::MAX_LOCAL)));
                }
                Ok(Self::SaccadeReset { threshold_sigma, local_samples, follow_fraction })
            }
            _ => Err(bad("expected none, mean:N, one-euro:MIN_CUTOFF,BETA or saccade-reset:K,L")),
        }
    }
}

/// A filter built from a [`FilterSpec`].
#[derive(Debug, Clone)]
pub enum GazeFilter {
    /// Passes samples through.
    None,
    /// Moving mean (boxed: its window buffer is large).
    Mean(Box<MovingMean>),
    /// One Euro.
    OneEuro(OneEuro),
    /// Saccade-reset (boxed: its residual rings are large).
    SaccadeReset(Box<SaccadeReset>),
}

impl GazeFilter {
    /// Builds the filter; a gap longer than `reset_gap_s` restarts it.
    pub fn new(spec: FilterSpec, reset_gap_s: f64) -> Result<Self, GazeError> {
        Ok(match spec {
            FilterSpec::None => Self::None,
            FilterSpec::Mean { window } => Self::Mean(Box::new(MovingMean::new(window, reset_gap_s)?)),
            FilterSpec::OneEuro { .. } | FilterSpec::OneEuroWithDCutoff { .. } => {
                let (min_cutoff_hz, beta, d_cutoff_hz) = spec.one_euro_parameters().unwrap_or((1.0, 0.0, 1.0));
                Self::OneEuro(OneEuro::new(OneEuroParams { min_cutoff_hz, beta, d_cutoff_hz, reset_gap_s })?)
            }
            FilterSpec::SaccadeReset { threshold_sigma, local_samples, follow_fraction } => {
                Self::SaccadeReset(Box::new(SaccadeReset::new(SaccadeResetParams {
                    threshold_sigma,
                    local_samples,
                    follow_fraction,
                    reset_gap_s,
                })?))
            }
        })
    }

    /// Filters one sample.
    pub fn filter(&mut self, t: f64, x: Vector2<f64>) -> Vector2<f64> {
        match self {
            Self::None => x,
            Self::Mean(f) => f.filter(t, x),
            Self::OneEuro(f) => f.filter(t, x),
            Self::SaccadeReset(f) => f.filter(t, x),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn moving_mean_lags_a_ramp_by_half_its_window() {
        // Irregular timestamps would blur the known lag; use T = 40 ms.
        for window in [5, 10] {
            let mut f = MovingMean::new(window, 1.0).unwrap();
            let speed = 0.2;
            let period = 0.04;
            for k in 0..100 {
                let t = k as f64 * period;
                let y = f.filter(t, Vector2::new(speed * t, -speed * t));
                if k >= window {
                    let lag = (window as f64 - 1.0) * period / 2.0;
                    assert!((y.x - speed * (t - lag)).abs() < 1e-12, "N={window} k={k}");
                    assert!((y.y + speed * (t - lag)).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn moving_mean_reaches_a_step_after_n_samples() {
        let mut f = MovingMean::new(5, 1.0).unwrap();
        for k in 0..5 {
            f.filter(k as f64 * 0.04, Vector2::zeros());
        }
        let outs: Vec<f64> = (5..11).map(|k| f.filter(k as f64 * 0.04, Vector2::new(1.0, 0.0)).x).collect();
        for (i, &o) in outs.iter().enumerate().take(5) {
            assert!((o - (i + 1) as f64 / 5.0).abs() < 1e-12, "{outs:?}");
        }
        assert_eq!(outs[5], 1.0);
    }

    #[test]
    fn moving_mean_restarts_after_a_gap() {
        let mut f = MovingMean::new(5, 0.5).unwrap();
        f.filter(0.0, Vector2::new(10.0, 10.0));
        f.filter(0.04, Vector2::new(10.0, 10.0));
        let y = f.filter(2.0, Vector2::new(1.0, 2.0));
        assert_eq!(y, Vector2::new(1.0, 2.0));
        let y = f.filter(1.0, Vector2::new(3.0, 4.0)); // time went back
        assert_eq!(y, Vector2::new(3.0, 4.0));
    }

    /// Algorithm 1 of Casiez, Roussel and Vogel (CHI 2012) on one axis, as
    /// printed: low-pass filters that keep their previous output `hatxprev`,
    /// `dx = (x − x_filter.hatxprev) · rate`, `edx` its low-pass at
    /// `dcutoff`, `cutoff = mincutoff + β |edx|`, `α = 1 / (1 + τ/Te)` with
    /// `τ = 1 / (2π fc)`; the first sample passes and sets `dx = 0`.
    struct PaperOneEuro {
        min_cutoff: f64,
        beta: f64,
        d_cutoff: f64,
        x_hat_prev: Option<f64>,
        dx_hat_prev: Option<f64>,
        t_prev: f64,
    }

    impl PaperOneEuro {
        fn alpha(te: f64, cutoff: f64) -> f64 {
            let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff);
            1.0 / (1.0 + tau / te)
        }

        fn low_pass(prev: &mut Option<f64>, x: f64, alpha: f64) -> f64 {
            let y = match *prev {
                None => x,
                Some(p) => alpha * x + (1.0 - alpha) * p,
            };
            *prev = Some(y);
            y
        }

        fn filter(&mut self, t: f64, x: f64) -> f64 {
            let te = t - self.t_prev;
            self.t_prev = t;
            let dx = self.x_hat_prev.map_or(0.0, |prev| (x - prev) / te);
            let edx = Self::low_pass(&mut self.dx_hat_prev, dx, Self::alpha(te, self.d_cutoff));
            let cutoff = self.min_cutoff + self.beta * edx.abs();
            Self::low_pass(&mut self.x_hat_prev, x, Self::alpha(te, cutoff))
        }
    }

    #[test]
    fn one_euro_is_the_papers_algorithm() {
        // On one axis the vector filter is the paper's scalar one (the
        // speed's norm is its absolute value); with several axes it takes
        // one cutoff from the speed's norm where the paper filters each
        // axis on its own.
        let params = OneEuroParams { min_cutoff_hz: 0.3, beta: 2.0, d_cutoff_hz: 1.5, reset_gap_s: 1.0 };
        let mut ours = OneEuro::new(params).unwrap();
        let mut paper = PaperOneEuro {
            min_cutoff: 0.3,
            beta: 2.0,
            d_cutoff: 1.5,
            x_hat_prev: None,
            dx_hat_prev: None,
            t_prev: 0.0,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let noise = Normal::new(0.0, 0.01).unwrap();
        let mut t = 0.0;
        for k in 0..400 {
            t += 0.033 + 0.02 * ((k * 7919) % 11) as f64 / 11.0;
            let x = if k < 150 { 0.1 } else { -0.15 } + noise.sample(&mut rng);
            let expected = paper.filter(t, x);
            let got = ours.filter(t, Vector2::new(x, 0.0));
            assert!((got.x - expected).abs() < 1e-12 && got.y == 0.0, "k={k}: {} vs {expected}", got.x);
        }
    }

    #[test]
    fn one_euro_passes_a_constant_exactly() {
        let mut f =
            OneEuro::new(OneEuroParams { min_cutoff_hz: 0.5, beta: 3.0, d_cutoff_hz: 1.0, reset_gap_s: 1.0 }).unwrap();
        let c = Vector2::new(-0.4123456789, 0.1987654321);
        let mut t = 0.0;
        for k in 0..500 {
            t += 0.03 + 0.01 * ((k * 7919) % 13) as f64 / 13.0;
            assert_eq!(f.filter(t, c), c);
        }
    }

    #[test]
    fn one_euro_follows_a_step_faster_with_beta() {
        let step_time = |beta: f64| {
            let mut f =
                OneEuro::new(OneEuroParams { min_cutoff_hz: 0.5, beta, d_cutoff_hz: 1.0, reset_gap_s: 1.0 }).unwrap();
            f.filter(0.0, Vector2::zeros());
            (1..1000).find(|&k| f.filter(k as f64 * 0.04, Vector2::new(0.3, 0.0)).x > 0.27).unwrap()
        };
        let slow = step_time(0.0);
        let fast = step_time(20.0);
        // β = 0 is a 0.5 Hz low-pass: 90 % after ln(10) τ = 0.73 s ≈ 19 samples.
        assert!((17..=21).contains(&slow), "{slow}");
        assert!(fast < slow / 3, "{fast} vs {slow}");
    }

    #[test]
    fn a_lower_derivative_cutoff_steadies_the_cutoff_at_rest() {
        // White noise at rest: the speed estimate low-passed at d_cutoff
        // averages the noise's random directions, so a lower d_cutoff keeps
        // the cutoff nearer min_cutoff and the output steadier.
        let jitter = |d_cutoff_hz: f64| {
            let mut f =
                OneEuro::new(OneEuroParams { min_cutoff_hz: 0.5, beta: 10.0, d_cutoff_hz, reset_gap_s: 1.0 }).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            let noise = Normal::new(0.0, 0.02).unwrap();
            let mut sq = 0.0;
            for k in 0..5000 {
                let y = f.filter(k as f64 * 0.04, Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng)));
                if k >= 500 {
                    sq += y.norm_squared();
                }
            }
            (sq / 4500.0).sqrt()
        };
        let (fast, slow) = (jitter(1.0), jitter(0.1));
        assert!(slow < 0.8 * fast, "d 0.1 Hz: {slow}, d 1 Hz: {fast}");
        // A sustained move still raises the cutoff: a ramp of 0.3 m/s is
        // followed with a lag well under the 0.5 Hz low-pass's τ = 0.32 s.
        let mut f =
            OneEuro::new(OneEuroParams { min_cutoff_hz: 0.5, beta: 10.0, d_cutoff_hz: 0.1, reset_gap_s: 1.0 }).unwrap();
        let mut y = Vector2::zeros();
        for k in 0..250 {
            let t = k as f64 * 0.04;
            y = f.filter(t, Vector2::new(0.3 * t, 0.0));
        }
        let lag_s = (0.3 * 249.0 * 0.04 - y.x) / 0.3;
        assert!(lag_s < 0.1, "ramp lag {lag_s} s");
    }

    #[test]
    fn specs_parse_and_print() {
        for s in [
            "none",
            "mean:5",
            "mean:10",
            "one-euro:0.8,2.5",
            "one-euro:0.8,2.5,0.1",
            "saccade-reset:3.5,4",
            "saccade-reset:2,1,0.9",
        ] {
            assert_eq!(s.parse::<FilterSpec>().unwrap().to_string(), s);
        }
        assert_eq!(
            "one-euro:0.5,4".parse::<FilterSpec>().unwrap().one_euro_parameters(),
            Some((0.5, 4.0, 1.0)),
            "two parameters keep the paper's 1 Hz derivative cutoff"
        );
        assert_eq!(
            "one-euro:0.5,4,0.2".parse::<FilterSpec>().unwrap(),
            FilterSpec::OneEuroWithDCutoff { min_cutoff_hz: 0.5, beta: 4.0, d_cutoff_hz: 0.2 }
        );
        for bad in [
            "mean",
            "mean:0",
            "mean:x",
            "one-euro:1",
            "one-euro:-1,0",
            "one-euro:1,-2",
            "one-euro:1,2,0",
            "one-euro:1,2,x",
            "one-euro:1,2,3,4",
            "kalman",
            "mean:65",
            "saccade-reset",
            "saccade-reset:0",
            "saccade-reset:x",
            "saccade-reset:3",
            "saccade-reset:3,0",
            "saccade-reset:3,17",
            "saccade-reset:3,4,wait",
            "saccade-reset:3,4,1.5",
            "saccade-reset:3,4,0.5,1",
        ] {
            assert!(bad.parse::<FilterSpec>().is_err(), "{bad}");
        }
    }
}
