//! Damped least-squares inverse of a Jacobian, `q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ ẋ`,
//! with a singularity-robust damping schedule.

use nalgebra::{Cholesky, Matrix6, Vector6};
use serde::{Deserialize, Serialize};

use crate::Jacobian;

/// How the damping factor λ is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum DampingSchedule {
    /// Always the same λ (metres-radians mixed units, like the Jacobian).
    Constant {
        /// Damping factor λ.
        lambda: f64,
    },
    /// Nakamura–Hanafusa: no damping while the manipulability
    /// `w = √det(J Jᵀ)` is at least `threshold`; below it
    /// `λ² = λ_max² (1 − w/threshold)²`, so the solution stays exact far
    /// from singularities and bounded near them.
    Manipulability {
        /// Manipulability below which damping starts.
        threshold: f64,
        /// Damping at a singularity.
        lambda_max: f64,
    },
}

impl Default for DampingSchedule {
    /// Thresholds suited to 0.5–1 m reach arms: damping starts at
    /// w = 0.01 and reaches λ = 0.05 at the singularity.
    fn default() -> Self {
        Self::Manipulability { threshold: 1e-2, lambda_max: 5e-2 }
    }
}

/// What a damped solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DlsInfo {
    /// Damping factor used.
    pub lambda: f64,
    /// Manipulability √det(J Jᵀ) of the Jacobian.
    pub manipulability: f64,
}

/// Solves `J q̇ ≈ twist` in the damped least-squares sense for the first
/// `dof` columns of `jacobian`, writing `q̇` into `out[..dof]`. Allocation-free.
pub fn dls_solve(
    jacobian: &Jacobian,
    dof: usize,
    twist: &Vector6<f64>,
    damping: DampingSchedule,
    out: &mut [f64],
) -> DlsInfo {
    let mut jjt = Matrix6::<f64>::zeros();
    for c in 0..dof {
        let col = jacobian.fixed_view::<6, 1>(0, c);
        jjt += col * col.transpose();
    }
    let manipulability = jjt.determinant().max(0.0).sqrt();
    let lambda = match damping {
        DampingSchedule::Constant { lambda } => lambda,
        DampingSchedule::Manipulability { threshold, lambda_max } => {
            if manipulability >= threshold {
                0.0
            } else {
                lambda_max * (1.0 - manipulability / threshold)
            }
        }
    };
    let mut a = jjt;
    // A floor keeps the factorisation defined for rank-deficient Jacobians
    // (partial Jacobians of the first links always are).
    let lambda2 = (lambda * lambda).max(1e-12);
    for i in 0..6 {
        a[(i, i)] += lambda2;
    }
    let x = match Cholesky::new(a) {
        Some(ch) => ch.solve(twist),
        None => Vector6::zeros(),
    };
    for (c, o) in out.iter_mut().enumerate().take(dof) {
        *o = jacobian.fixed_view::<6, 1>(0, c).dot(&x);
    }
    DlsInfo { lambda, manipulability }
}
