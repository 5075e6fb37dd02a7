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
    let jjt = j_jt(jacobian, dof);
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
    solve_damped(jacobian, dof, jjt, lambda, twist, out);
    DlsInfo { lambda, manipulability }
}

/// [`dls_solve`] with a constant damping factor `lambda`, without the
/// manipulability (a 6 × 6 determinant) that only the schedule needs: the
/// same `q̇` bit for bit, for solves whose damping never varies (the
/// partial Jacobians of the arm's repulsion, several per tick).
pub fn dls_solve_constant(jacobian: &Jacobian, dof: usize, twist: &Vector6<f64>, lambda: f64, out: &mut [f64]) {
    solve_damped(jacobian, dof, j_jt(jacobian, dof), lambda, twist, out);
}

/// `J Jᵀ` over the first `dof` columns. A column of zeros adds only ±0 to
/// sums that start at +0 (which never become −0), so it is skipped: the
/// columns of the joints after a partial Jacobian's link cost nothing.
fn j_jt(jacobian: &Jacobian, dof: usize) -> Matrix6<f64> {
    let mut jjt = Matrix6::<f64>::zeros();
    for c in 0..dof {
        let col = jacobian.fixed_view::<6, 1>(0, c);
        if col.iter().all(|v| *v == 0.0) {
            continue;
        }
        jjt += col * col.transpose();
    }
    jjt
}

/// `q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ twist` into `out[..dof]`.
fn solve_damped(
    jacobian: &Jacobian,
    dof: usize,
    jjt: Matrix6<f64>,
    lambda: f64,
    twist: &Vector6<f64>,
    out: &mut [f64],
) {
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
}

#[cfg(test)]
mod tests {
    use nalgebra::Point3;

    use super::*;
    use crate::{ChainData, Robot, forward_kinematics, fr3, point_jacobian};

    /// `J Jᵀ` without the zero columns is bit for bit the sum over all of
    /// them, on partial Jacobians of every link and on columns of signed
    /// zeros beside negative entries.
    #[test]
    fn skipping_zero_columns_keeps_j_jt() {
        let chain = fr3();
        let mut data = ChainData::new(&chain);
        let mut jac = Jacobian::zeros();
        let plain = |j: &Jacobian, dof: usize| {
            let mut m = Matrix6::<f64>::zeros();
            for c in 0..dof {
                let col = j.fixed_view::<6, 1>(0, c);
                m += col * col.transpose();
            }
            m
        };
        for k in 0..10 {
            let q: Vec<f64> =
                Robot::Fr3.home().iter().enumerate().map(|(i, v)| v - 0.2 * (k + i) as f64 % 1.1).collect();
            forward_kinematics(&chain, &mut data, &q).unwrap();
            for link in 0..=chain.joint_count() {
                point_jacobian(&chain, &data, link, &Point3::new(-0.2, 0.3, 0.1 * k as f64), &mut jac).unwrap();
                if link == 3 {
                    jac.column_mut(5).fill(-0.0);
                    jac[(2, 4)] = -0.0;
                }
                let (a, b) = (j_jt(&jac, chain.dof()), plain(&jac, chain.dof()));
                assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "link {link}");
            }
        }
    }

    /// The constant-damping solve gives bit for bit the general one's
    /// `q̇`, on full and rank-deficient partial Jacobians.
    #[test]
    fn the_constant_solve_is_the_general_one() {
        let chain = fr3();
        let mut data = ChainData::new(&chain);
        let mut jac = Jacobian::zeros();
        let mut checked = 0;
        for k in 0..20 {
            let q: Vec<f64> =
                Robot::Fr3.home().iter().enumerate().map(|(i, v)| v + 0.1 * (k * 7 + i) as f64 % 0.9).collect();
            forward_kinematics(&chain, &mut data, &q).unwrap();
            for link in 1..=chain.joint_count() {
                let point = Point3::new(0.3, -0.1 * k as f64, 0.5);
                point_jacobian(&chain, &data, link, &point, &mut jac).unwrap();
                let twist = Vector6::new(0.1, -0.2, 0.05 * k as f64, 0.0, 0.01, 0.0);
                for lambda in [0.0, 0.05, 0.3] {
                    let (mut a, mut b) = ([0.0; crate::MAX_DOF], [0.0; crate::MAX_DOF]);
                    let info = dls_solve(&jac, chain.dof(), &twist, DampingSchedule::Constant { lambda }, &mut a);
                    dls_solve_constant(&jac, chain.dof(), &twist, lambda, &mut b);
                    assert_eq!(info.lambda, lambda);
                    assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "link {link}, lambda {lambda}");
                    checked += usize::from(a.iter().any(|v| *v != 0.0));
                }
            }
        }
        assert!(checked > 300);
    }
}
