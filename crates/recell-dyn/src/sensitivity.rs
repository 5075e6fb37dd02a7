//! Sensitivity analysis (section 3.5.3): the chosen parameters are drawn
//! together from uniform distributions around their nominal values, the
//! model error (RMS of the x, y, ψ residuals) is computed for every sample
//! and run, and each parameter's influence on each run is the correlation
//! coefficient between its sampled values and the error: a number in
//! [−1, 1], large in magnitude when the parameter drives the error, positive
//! when increasing it increases the error.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::DynError;
use crate::identify::PreparedRun;
use crate::params::{BaseParams, ParamId};

/// Settings of the analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct SensitivityOptions {
    /// Number of random parameter sets (the dissertation used 20).
    pub samples: usize,
    /// Half-width of the uniform range relative to the nominal value (0.3 = ±30 %), clipped to the bounds.
    pub spread: f64,
    /// Seed.
    pub seed: u64,
    /// Integration step, s.
    pub dt: f64,
}

impl Default for SensitivityOptions {
    fn default() -> Self {
        Self { samples: 20, spread: 0.3, seed: 7, dt: 1e-3 }
    }
}

/// Influence of one parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Influence {
    /// Parameter name.
    pub name: String,
    /// Influence index per run, in [−1, 1].
    pub per_run: Vec<f64>,
    /// Mean absolute influence over the runs (the ranking key).
    pub mean_abs: f64,
}

/// Pearson correlation coefficient; 0 when either side does not vary.
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 { 0.0 } else { (sab / (saa * sbb).sqrt()).clamp(-1.0, 1.0) }
}

/// Runs the analysis; `progress(done, total)` after each sample. Results
/// are sorted by decreasing mean absolute influence.
pub fn sensitivity(
    nominal: &BaseParams,
    ids: &[ParamId],
    runs: &[PreparedRun],
    opts: &SensitivityOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Influence>, DynError> {
    if opts.samples < 3 || ids.is_empty() || runs.is_empty() {
        return Err(DynError::Input("sensitivity needs ≥ 3 samples, ≥ 1 parameter and ≥ 1 run".into()));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let draws: Vec<Vec<f64>> = (0..opts.samples)
        .map(|_| {
            ids.iter()
                .map(|id| {
                    let v = nominal.get(*id);
                    let (lo, hi) = id.bounds();
                    let half = opts.spread * if v != 0.0 { v.abs() } else { 0.5 * (hi - lo) };
                    rng.random_range((v - half).max(lo)..=(v + half).min(hi))
                })
                .collect()
        })
        .collect();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let errors: Vec<Result<Vec<f64>, DynError>> = draws
        .par_iter()
        .map(|values| {
            let mut p = nominal.clone();
            for (id, v) in ids.iter().zip(values) {
                p.set(*id, *v);
            }
            p.validate()?;
            let per_run = runs
                .iter()
                .map(|r| {
                    let res = r.residuals(&p, opts.dt, 1.0)?;
                    Ok((res.iter().map(|v| v * v).sum::<f64>() / res.len() as f64).sqrt())
                })
                .collect::<Result<Vec<f64>, DynError>>();
            progress(done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1, opts.samples);
            per_run
        })
        .collect();
    let errors: Vec<Vec<f64>> = errors.into_iter().collect::<Result<_, _>>()?;
    let mut out: Vec<Influence> = ids
        .iter()
        .enumerate()
        .map(|(i, id)| {
            let values: Vec<f64> = draws.iter().map(|d| d[i]).collect();
            let per_run: Vec<f64> = (0..runs.len())
                .map(|k| correlation(&values, &errors.iter().map(|e| e[k]).collect::<Vec<_>>()))
                .collect();
            let mean_abs = per_run.iter().map(|v| v.abs()).sum::<f64>() / per_run.len() as f64;
            Influence { name: id.name().to_string(), per_run, mean_abs }
        })
        .collect();
    out.sort_by(|a, b| b.mean_abs.total_cmp(&a.mean_abs));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlation_bounds_and_sign() {
        let a = [1.0, 2.0, 3.0, 4.0];
        assert!((correlation(&a, &[2.0, 4.0, 6.0, 8.0]) - 1.0).abs() < 1e-12);
        assert!((correlation(&a, &[8.0, 6.0, 4.0, 2.0]) + 1.0).abs() < 1e-12);
        assert_eq!(correlation(&a, &[1.0; 4]), 0.0);
    }
}
