//! The statistics of a campaign: exact (Clopper–Pearson) intervals of a
//! rate, events per hour, histograms and empirical CDFs.

use serde::{Deserialize, Serialize};
use statrs::distribution::{Beta, ContinuousCDF};

/// An exact binomial interval and one-sided bound of a rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RateBounds {
    /// Runs with the event.
    pub events: usize,
    /// Runs.
    pub runs: usize,
    /// `events / runs` (0 without runs).
    pub rate: f64,
    /// Two-sided Clopper–Pearson interval at `confidence`.
    pub interval: [f64; 2],
    /// One-sided Clopper–Pearson upper bound at `confidence`: the rate is
    /// below it with that confidence (≈ 3/N for no event in N runs at 95 %).
    pub upper_bound: f64,
    /// The confidence level, e.g. 0.95.
    pub confidence: f64,
}

/// The `p` quantile of Beta(a, b), with the degenerate ends of the
/// Clopper–Pearson construction (a = 0 → 0, b = 0 → 1).
fn beta_quantile(p: f64, a: f64, b: f64) -> f64 {
    if a <= 0.0 {
        return 0.0;
    }
    if b <= 0.0 {
        return 1.0;
    }
    match Beta::new(a, b) {
        Ok(d) => d.inverse_cdf(p),
        Err(_) => f64::NAN,
    }
}

/// Clopper–Pearson bounds of `events` in `runs` at `confidence` (0 < c < 1).
pub fn clopper_pearson(events: usize, runs: usize, confidence: f64) -> RateBounds {
    let (k, n) = (events as f64, runs as f64);
    let alpha = 1.0 - confidence;
    if runs == 0 {
        return RateBounds { events, runs, rate: 0.0, interval: [0.0, 1.0], upper_bound: 1.0, confidence };
    }
    let lower = beta_quantile(alpha / 2.0, k, n - k + 1.0);
    let upper = if events >= runs { 1.0 } else { beta_quantile(1.0 - alpha / 2.0, k + 1.0, n - k) };
    let one_sided = if events >= runs { 1.0 } else { beta_quantile(confidence, k + 1.0, n - k) };
    RateBounds { events, runs, rate: k / n, interval: [lower, upper], upper_bound: one_sided, confidence }
}

/// Equal-width bins of a set of values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Histogram {
    /// Left edge of the first bin.
    pub lo: f64,
    /// Width of a bin.
    pub width: f64,
    /// Count per bin.
    pub counts: Vec<usize>,
}

impl Histogram {
    /// `bins` equal bins from the smallest to the largest finite value
    /// (one bin of width 1 around a single value; empty without values).
    pub fn of(values: &[f64], bins: usize) -> Self {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let (Some(lo), Some(hi)) = (finite.iter().copied().reduce(f64::min), finite.iter().copied().reduce(f64::max))
        else {
            return Self { lo: 0.0, width: 0.0, counts: Vec::new() };
        };
        let bins = bins.max(1);
        let width = if hi > lo { (hi - lo) / bins as f64 } else { 1.0 };
        let lo = if hi > lo { lo } else { lo - 0.5 };
        let mut counts = vec![0; bins];
        for v in finite {
            let b = (((v - lo) / width) as usize).min(bins - 1);
            counts[b] += 1;
        }
        Self { lo, width, counts }
    }
}

/// The empirical CDF of the finite values: (value, fraction of values ≤ it),
/// one point per distinct value, in increasing order.
pub fn ecdf(values: &[f64]) -> Vec<(f64, f64)> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (i, x) in v.iter().enumerate() {
        let f = (i + 1) as f64 / n;
        match out.last_mut() {
            Some(last) if last.0 == *x => last.1 = f,
            _ => out.push((*x, f)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clopper_pearson_matches_closed_forms_and_tables() {
        // No event in n runs: the two-sided upper end is 1 − (α/2)^(1/n),
        // the one-sided bound 1 − α^(1/n) (≈ 3/n, the rule of three).
        for n in [1usize, 10, 80, 10_000] {
            let b = clopper_pearson(0, n, 0.95);
            assert_eq!(b.interval[0], 0.0);
            let two = 1.0 - 0.025f64.powf(1.0 / n as f64);
            let one = 1.0 - 0.05f64.powf(1.0 / n as f64);
            assert!((b.interval[1] - two).abs() < 1e-7 * two, "{n}: {} vs {two}", b.interval[1]);
            assert!((b.upper_bound - one).abs() < 1e-7 * one, "{n}: {} vs {one}", b.upper_bound);
        }
        assert!((clopper_pearson(0, 10_000, 0.95).upper_bound - 2.9954e-4).abs() < 1e-7);
        // 5 in 100: 0.0164–0.1128 (the exact binomial interval).
        let b = clopper_pearson(5, 100, 0.95);
        assert!((b.interval[0] - 0.016431).abs() < 1e-5 && (b.interval[1] - 0.112837).abs() < 1e-5, "{b:?}");
        // Every event: the mirror image.
        let b = clopper_pearson(10, 10, 0.95);
        assert_eq!(b.interval[1], 1.0);
        assert!((b.interval[0] - 0.025f64.powf(0.1)).abs() < 1e-9);
        assert_eq!(clopper_pearson(0, 0, 0.95).interval, [0.0, 1.0]);
    }

    #[test]
    fn histogram_and_ecdf_count_every_value() {
        let v = [0.1, 0.2, 0.2, 0.5, 1.0, f64::NAN];
        let h = Histogram::of(&v, 3);
        assert_eq!(h.counts, vec![3, 1, 1]);
        assert!((h.lo - 0.1).abs() < 1e-12 && (h.width - 0.3).abs() < 1e-12);
        assert_eq!(ecdf(&v), vec![(0.1, 0.2), (0.2, 0.6), (0.5, 0.8), (1.0, 1.0)]);
        assert!(Histogram::of(&[], 4).counts.is_empty());
        assert_eq!(Histogram::of(&[2.0, 2.0], 4).counts.iter().sum::<usize>(), 2);
    }
}
