//! Uncertainty and identifiability of an identification.
//!
//! **Intervals.** The residuals of a run are correlated in time: a model
//! error, a slip the model misses or an error of the start pose leaves the
//! same sign on many consecutive samples. The covariance s² (JᵀJ)⁻¹ treats
//! every residual as independent and then counts hundreds of samples where
//! the data hold only a few independent pieces of evidence, so its
//! intervals are too narrow. Here the residuals are grouped into blocks (each
//! run cut into windows of a fixed length) and the covariance is the
//! block-robust ("sandwich", cluster-robust) one,
//!
//! `C = c · (JᵀJ)⁻¹ (Σ_b J_bᵀ r_b r_bᵀ J_b) (JᵀJ)⁻¹`,
//!
//! which allows any correlation and any variance inside a block, with the
//! small-sample factor `c = G/(G−1) · (m−1)/(m−p)` (G blocks, m residuals,
//! p fitted parameters) and the t quantile with G − 1 degrees of freedom.
//! It is the large-sample limit of a block bootstrap over the same blocks,
//! without its hundreds of refits (each a few hundred simulations).
//!
//! **Identifiability.** The Fisher information of the relative parameters
//! (d ln θ), `F = D JᵀJ D / s²`, its condition number and its weakest
//! eigenvector tell which parameter, or combination, the runs leave free;
//! the correlation matrix comes from the robust covariance.

use std::ops::Range;

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::Serialize;

use crate::DynError;
use crate::identify::{Determination, NOT_DETERMINED, PreparedRun, WELL_DETERMINED};

/// Residual index ranges, one per block: each run (3 residuals per sample,
/// runs in order) cut into windows of `block_s` seconds.
pub fn residual_blocks(runs: &[PreparedRun], block_s: f64) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut offset = 0;
    for r in runs {
        let t = &r.run.t;
        let mut start = 0;
        for k in 1..=t.len() {
            let next_block = k == t.len() || ((t[k] - t[0]) / block_s).floor() > ((t[start] - t[0]) / block_s).floor();
            if next_block {
                out.push(offset + 3 * start..offset + 3 * k);
                start = k;
            }
        }
        offset += 3 * t.len();
    }
    out
}

/// The covariances of the parameters at a least-squares solution.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustCovariance {
    /// Block-robust covariance of the parameters.
    pub robust: DMatrix<f64>,
    /// s² (JᵀJ)⁻¹, which assumes independent residuals of equal variance.
    pub white: DMatrix<f64>,
    /// Residual variance s² = ‖r‖²/(m − p).
    pub s2: f64,
    /// Number of blocks that hold residuals.
    pub blocks: usize,
    /// Mean ratio of the robust to the white variances (at least 1).
    pub inflation: f64,
    /// The information JᵀJ.
    pub information: DMatrix<f64>,
    /// The middle of the sandwich, Σ_b J_bᵀ r_b r_bᵀ J_b.
    pub meat: DMatrix<f64>,
    /// The small-sample factor c.
    pub factor: f64,
}

impl RobustCovariance {
    /// From the Jacobian `j` (m × n) of the residuals `r` with respect to
    /// the parameters, the residual blocks and the number of nuisance
    /// parameters fitted besides the n.
    pub fn new(j: &DMatrix<f64>, r: &[f64], blocks: &[Range<usize>], nuisance: usize) -> Result<Self, DynError> {
        let (m, n) = j.shape();
        if r.len() != m || blocks.iter().any(|b| b.end > m) {
            return Err(DynError::Identify("residual blocks do not match the Jacobian".into()));
        }
        let p = n + nuisance;
        if m <= p + 1 {
            return Err(DynError::Identify(format!("{m} residuals for {p} fitted parameters")));
        }
        let g = blocks.iter().filter(|b| !b.is_empty()).count();
        if g < 2 {
            return Err(DynError::Identify("need at least two residual blocks".into()));
        }
        let s2 = r.iter().map(|v| v * v).sum::<f64>() / (m - p) as f64;
        let information = j.transpose() * j;
        let mut meat = DMatrix::zeros(n, n);
        for b in blocks.iter().filter(|b| !b.is_empty()) {
            let jb = j.rows(b.start, b.len());
            let score = jb.transpose() * DVector::from_column_slice(&r[b.clone()]);
            meat += &score * score.transpose();
        }
        let factor = g as f64 / (g - 1) as f64 * (m - 1) as f64 / (m - p) as f64;
        let (robust, white) = sandwich(&information, &meat, factor, s2);
        let inflation =
            ((0..n).map(|i| robust[(i, i)] / white[(i, i)]).filter(|v| v.is_finite()).sum::<f64>() / n as f64).max(1.0);
        Ok(Self { robust, white, s2, blocks: g, inflation, information, meat, factor })
    }
}

/// `factor · H⁺ M H⁺` and `s2 · H⁺` with H⁺ the inverse of the
/// information H on the directions it determines. A parameter with a
/// component in a direction H does not determine (an eigenvalue below
/// 1e-12 of the largest) gets an infinite variance and no covariances.
pub fn sandwich(information: &DMatrix<f64>, meat: &DMatrix<f64>, factor: f64, s2: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = information.nrows();
    let eig = SymmetricEigen::new(information.clone());
    let largest = eig.eigenvalues.iter().fold(0.0_f64, |a, v| a.max(*v));
    let mut pinv = DMatrix::zeros(n, n);
    let mut free = vec![false; n];
    for k in 0..n {
        let v = eig.eigenvectors.column(k);
        let lambda = eig.eigenvalues[k];
        if lambda > 1e-12 * largest && lambda > 0.0 {
            pinv += v * v.transpose() / lambda;
        } else {
            for i in 0..n {
                free[i] |= v[i].abs() > 1e-6;
            }
        }
    }
    let mut robust = (&pinv * meat * &pinv) * factor;
    let mut white = &pinv * s2;
    for i in (0..n).filter(|&i| free[i]) {
        for k in 0..n {
            for m in [&mut robust, &mut white] {
                m[(i, k)] = if i == k { f64::INFINITY } else { f64::NAN };
                m[(k, i)] = if i == k { f64::INFINITY } else { f64::NAN };
            }
        }
    }
    (robust, white)
}

/// The 0.975 quantile of Student's t with `nu` degrees of freedom
/// at whole degrees of freedom below 10 (fractions rounded down), a
/// Cornish–Fisher expansion from 10 on (within 1e-3).
pub fn student_t_975(nu: f64) -> f64 {
    const Z: f64 = 1.959_963_984_540_054;
    if nu < 1.0 {
        return f64::INFINITY;
    }
    // Tabulated below 10 degrees of freedom, where the expansion is off by more than 1e-3.
    const TABLE: [f64; 9] = [
        12.706_204_736,
        4.302_652_730,
        3.182_446_305,
        2.776_445_105,
        2.570_581_836,
        2.446_911_851,
        2.364_624_252,
        2.306_004_135,
        2.262_157_163,
    ];
    if nu < 10.0 {
        return TABLE[nu.floor() as usize - 1];
    }
    let (z3, z5, z7) = (Z.powi(3), Z.powi(5), Z.powi(7));
    Z + (z3 + Z) / (4.0 * nu)
        + (5.0 * z5 + 16.0 * z3 + 3.0 * Z) / (96.0 * nu * nu)
        + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * Z) / (384.0 * nu.powi(3))
}

/// The 0.95 quantile of χ² with `k` degrees of freedom (Wilson–Hilferty:
/// within 1 % from k = 2, 2.5 % low at k = 1).
pub fn chi2_95(k: usize) -> f64 {
    const Z: f64 = 1.644_853_626_951_472;
    let k = k.max(1) as f64;
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + Z * a.sqrt()).powi(3)
}

/// Identifiability of the identified parameters from the runs given.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identifiability {
    /// Parameter names, the order of every matrix and vector here.
    pub names: Vec<String>,
    /// Correlation matrix of the estimates (from the robust covariance).
    pub correlation: Vec<Vec<f64>>,
    /// Eigenvalues of the Fisher information of the relative parameters, ascending.
    pub fisher_eigenvalues: Vec<f64>,
    /// Condition number of that Fisher information (largest over smallest eigenvalue).
    pub fisher_condition: f64,
    /// Its weakest direction: unit vector over the relative parameter changes (d ln θ).
    pub weakest_direction: Vec<f64>,
    /// 95 % half-width of the relative change along the weakest direction (robust covariance).
    pub weakest_half_width: f64,
    /// Parameters the runs do not determine well (relative 95 % half-width above the threshold).
    pub undetermined: Vec<String>,
    /// What a reader must know: undetermined parameters and combinations, strong correlations, disagreeing starts.
    pub warnings: Vec<String>,
}

/// Correlation above which two parameters are reported as confounded.
pub const STRONG_CORRELATION: f64 = 0.95;

impl Identifiability {
    /// The analysis at `values`, with the Jacobian `j` of the residuals
    /// with respect to the values, the covariances and the t quantile of
    /// the intervals.
    pub fn new(names: &[&str], values: &[f64], j: &DMatrix<f64>, cov: &RobustCovariance, t: f64) -> Self {
        let n = values.len();
        let d = DMatrix::from_diagonal(&DVector::from_iterator(n, values.iter().map(|v| v.abs().max(1e-12))));
        let j_rel = j * &d;
        let fisher = j_rel.transpose() * &j_rel / cov.s2.max(f64::MIN_POSITIVE);
        let eig = SymmetricEigen::new(fisher);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|a, b| eig.eigenvalues[*a].total_cmp(&eig.eigenvalues[*b]));
        let eigenvalues: Vec<f64> = order.iter().map(|&i| eig.eigenvalues[i]).collect();
        let (lo, hi) = (eigenvalues[0], eigenvalues[n - 1]);
        let condition = if lo > 0.0 { hi / lo } else { f64::INFINITY };
        let mut weakest: Vec<f64> = eig.eigenvectors.column(order[0]).iter().copied().collect();
        let big = weakest.iter().copied().fold(0.0_f64, |a, v| if v.abs() > a.abs() { v } else { a });
        if big < 0.0 {
            weakest.iter_mut().for_each(|v| *v = -*v);
        }
        let d_inv = DMatrix::from_diagonal(&DVector::from_iterator(n, values.iter().map(|v| 1.0 / v.abs().max(1e-12))));
        let cov_rel = &d_inv * &cov.robust * &d_inv;
        let w = DVector::from_column_slice(&weakest);
        let weakest_half_width = t * finite_sqrt((w.transpose() * &cov_rel * &w)[(0, 0)]);
        let correlation: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|k| {
                        let den = (cov.robust[(i, i)] * cov.robust[(k, k)]).sqrt();
                        if den > 0.0 && den.is_finite() {
                            (cov.robust[(i, k)] / den).clamp(-1.0, 1.0)
                        } else {
                            f64::NAN
                        }
                    })
                    .collect()
            })
            .collect();

        let mut warnings = Vec::new();
        let mut undetermined = Vec::new();
        for i in 0..n {
            let rel = t * finite_sqrt(cov_rel[(i, i)]);
            match Determination::of(rel, false) {
                Determination::Well => {}
                level => {
                    undetermined.push(names[i].to_string());
                    let word = if level == Determination::Not { "not determined" } else { "poorly determined" };
                    warnings.push(format!(
                        "{} is {word} by these runs: 95 % interval ±{:.1} % of its value (well determined: ≤ {:.0} %, not: > {:.0} %)",
                        names[i],
                        100.0 * rel,
                        100.0 * WELL_DETERMINED,
                        100.0 * NOT_DETERMINED
                    ));
                }
            }
        }
        for i in 0..n {
            for k in i + 1..n {
                let rho = correlation[i][k];
                if rho.abs() > STRONG_CORRELATION {
                    warnings.push(format!(
                        "{} and {} are correlated (ρ = {rho:.3}): the runs determine a combination of them better than each",
                        names[i], names[k]
                    ));
                }
            }
        }
        let components = weakest.iter().filter(|v| v.abs() > 0.3).count();
        if weakest_half_width > WELL_DETERMINED && components > 1 {
            warnings.push(format!(
                "the combination {} of relative changes is {} determined (95 % ±{:.1} %; Fisher condition number {:.3e})",
                combination(names, &weakest),
                if weakest_half_width > NOT_DETERMINED { "not" } else { "poorly" },
                100.0 * weakest_half_width,
                condition
            ));
        }
        Self {
            names: names.iter().map(|s| s.to_string()).collect(),
            correlation,
            fisher_eigenvalues: eigenvalues,
            fisher_condition: condition,
            weakest_direction: weakest,
            weakest_half_width,
            undetermined,
            warnings,
        }
    }
}

/// √v of a variance, infinite when it is not a finite number ≥ 0.
pub fn finite_sqrt(v: f64) -> f64 {
    if v.is_finite() { v.max(0.0).sqrt() } else { f64::INFINITY }
}

/// A direction as text, e.g. `0.71 Δf/f − 0.70 Δf_a/f_a`, small components left out.
pub fn combination(names: &[&str], direction: &[f64]) -> String {
    let mut parts: Vec<String> = Vec::new();
    for (name, v) in names.iter().zip(direction).filter(|(_, v)| v.abs() > 0.05) {
        let term = format!("{:.2} Δ{name}/{name}", v.abs());
        let sign = if *v < 0.0 { "−" } else { "+" };
        parts.push(match (parts.is_empty(), *v < 0.0) {
            (true, false) => term,
            (true, true) => format!("−{term}"),
            (false, _) => format!("{sign} {term}"),
        });
    }
    parts.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_tables() {
        // Student t 0.975 and χ² 0.95 from standard tables.
        for (nu, want) in [
            (3.0, 3.182),
            (4.0, 2.776),
            (5.0, 2.571),
            (6.0, 2.447),
            (10.0, 2.228),
            (12.0, 2.179),
            (30.0, 2.042),
            (1000.0, 1.962),
        ] {
            assert!((student_t_975(nu) - want).abs() < 2e-3, "t({nu}) = {}", student_t_975(nu));
        }
        for (k, want) in [(2, 5.991), (4, 9.488), (10, 18.307)] {
            assert!((chi2_95(k) - want).abs() / want < 0.02, "χ²({k}) = {}", chi2_95(k));
        }
    }

    /// A straight-line fit y = a + b x whose noise is constant within
    /// blocks of 10 samples: the robust standard error must be near the
    /// true spread and far above the white one.
    #[test]
    fn robust_covariance_sees_correlated_noise() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let (m, per) = (400, 20);
        let x: Vec<f64> = (0..m).map(|k| k as f64 / m as f64).collect();
        let j = DMatrix::from_fn(m, 2, |k, c| if c == 0 { 1.0 } else { x[k] });
        let blocks: Vec<Range<usize>> = (0..m / per).map(|b| b * per..(b + 1) * per).collect();
        let normal = Normal::new(0.0, 1.0).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (mut slopes, mut robust, mut white) = (Vec::new(), 0.0, 0.0);
        let trials = 300;
        for _ in 0..trials {
            let shocks: Vec<f64> = (0..m / per).map(|_| normal.sample(&mut rng)).collect();
            let y: Vec<f64> = (0..m).map(|k| shocks[k / per] + 0.1 * normal.sample(&mut rng)).collect();
            let jt = j.transpose();
            let beta = (&jt * &j).try_inverse().unwrap() * &jt * DVector::from_column_slice(&y);
            let r: Vec<f64> = (0..m).map(|k| y[k] - beta[0] - beta[1] * x[k]).collect();
            let cov = RobustCovariance::new(&j, &r, &blocks, 0).unwrap();
            slopes.push(beta[1]);
            robust += cov.robust[(1, 1)] / trials as f64;
            white += cov.white[(1, 1)] / trials as f64;
        }
        let mean = slopes.iter().sum::<f64>() / trials as f64;
        let spread = slopes.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (trials - 1) as f64;
        assert!((robust / spread - 1.0).abs() < 0.35, "robust {robust} vs spread {spread}");
        assert!(white < 0.2 * spread, "white {white} vs spread {spread}");
    }

    #[test]
    fn combination_text() {
        assert_eq!(combination(&["f", "f_a", "k"], &[0.71, -0.70, 0.01]), "0.71 Δf/f − 0.70 Δf_a/f_a");
    }
}
