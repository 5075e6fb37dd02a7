//! Damped least-squares inverse of a Jacobian, `q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ ẋ`,
//! with a singularity-robust damping schedule.

use nalgebra::{Matrix6, Vector6};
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
/// Each entry is the sum over the columns in column order, as in the sum of
/// the columns' outer products; `c_i c_j = c_j c_i` exactly, so the lower
/// triangle is worked out and mirrored.
fn j_jt(jacobian: &Jacobian, dof: usize) -> Matrix6<f64> {
    let mut jjt = Matrix6::<f64>::zeros();
    for c in 0..dof {
        let col: [f64; 6] = jacobian.fixed_view::<6, 1>(0, c).into_owned().into();
        if col.iter().all(|v| *v == 0.0) {
            continue;
        }
        for j in 0..6 {
            for i in j..6 {
                jjt[(i, j)] += col[i] * col[j];
            }
        }
    }
    for j in 0..6 {
        for i in j + 1..6 {
            jjt[(j, i)] = jjt[(i, j)];
        }
    }
    jjt
}

/// Solves `a x = b` for a symmetric positive definite `a` (only its lower
/// triangle is read) by Cholesky, with nalgebra's operations in nalgebra's
/// order, so that `x` is bit for bit `Cholesky::new(a)?.solve(b)`, without
/// its generic views and copies (several solves a tick in the arm's loop).
/// None where nalgebra's factorisation fails: a pivot that is zero,
/// negative or NaN.
fn cholesky_solve(a: &Matrix6<f64>, b: &Vector6<f64>) -> Option<Vector6<f64>> {
    // l[c][r]: column c, row r (column-major, as nalgebra stores it).
    let mut l = [[0.0f64; 6]; 6];
    for (c, col) in l.iter_mut().enumerate() {
        for (r, v) in col.iter_mut().enumerate().skip(c) {
            *v = a[(r, c)];
        }
    }
    for j in 0..6 {
        for k in 0..j {
            // nalgebra's axpy: y ← (−l_jk) x + y, which is y − l_jk x exactly.
            let factor = l[k][j];
            let (done, rest) = l.split_at_mut(j);
            for (y, x) in rest[0][j..].iter_mut().zip(&done[k][j..]) {
                *y -= factor * x;
            }
        }
        let diag = l[j][j];
        // `is_zero`, then `try_sqrt` (which refuses negatives and NaN).
        if diag == 0.0 || diag.is_nan() || diag < 0.0 {
            return None;
        }
        let denom = diag.sqrt();
        l[j][j] = denom;
        for v in &mut l[j][j + 1..] {
            *v /= denom;
        }
    }
    let mut x: [f64; 6] = (*b).into();
    // L y = b, forward.
    for i in 0..6 {
        let coeff = x[i] / l[i][i];
        x[i] = coeff;
        for r in i + 1..6 {
            x[r] -= coeff * l[i][r];
        }
    }
    // Lᵀ x = y, backward; the dot product starts at +0 as nalgebra's does.
    for i in (0..6).rev() {
        let mut dot = 0.0;
        for k in i + 1..6 {
            dot += l[i][k] * x[k];
        }
        x[i] = (x[i] - dot) / l[i][i];
    }
    Some(Vector6::from(x))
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
    let x = cholesky_solve(&a, twist).unwrap_or_else(Vector6::zeros);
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

    /// The hand-written solve is nalgebra's Cholesky solve bit for bit: on
    /// damped `J Jᵀ` of partial and full Jacobians, on random positive
    /// definite and nearly singular matrices, with signed zeros in the
    /// right-hand side, and it fails exactly where nalgebra's does
    /// (singular, indefinite and NaN matrices).
    #[test]
    fn the_cholesky_solve_is_nalgebras() {
        use nalgebra::Cholesky;
        use rand::{Rng, SeedableRng};
        let same = |a: &Matrix6<f64>, b: &Vector6<f64>| {
            let ours = cholesky_solve(a, b).map(|x| x.map(f64::to_bits));
            let theirs = Cholesky::new(*a).map(|c| c.solve(b).map(f64::to_bits));
            assert_eq!(ours, theirs, "a = {a}, b = {b}");
            ours.is_some()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut solved, mut refused) = (0, 0);
        for k in 0..4000 {
            let m = Matrix6::<f64>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let shift = [0.0, 1e-12, 1e-3, 0.5][k % 4];
            let mut a = m * m.transpose() + Matrix6::identity() * shift;
            // Rank-deficient and indefinite cases.
            if k % 7 == 0 {
                a.row_mut(5).fill(0.0);
                a.column_mut(5).fill(0.0);
            }
            if k % 11 == 0 {
                a[(3, 3)] = -a[(3, 3)];
            }
            if k % 13 == 0 {
                a[(2, 1)] = f64::NAN;
            }
            let mut b = Vector6::from_fn(|_, _| rng.random_range(-2.0..2.0));
            if k % 3 == 0 {
                b[4] = -0.0;
                b[1] = 0.0;
            }
            if same(&a, &b) {
                solved += 1;
            } else {
                refused += 1;
            }
        }
        // The damped products of the arm's Jacobians.
        let chain = fr3();
        let mut data = ChainData::new(&chain);
        let mut jac = Jacobian::zeros();
        for k in 0..20 {
            let q: Vec<f64> =
                Robot::Fr3.home().iter().enumerate().map(|(i, v)| v + 0.13 * (k * 5 + i) as f64 % 1.3).collect();
            forward_kinematics(&chain, &mut data, &q).unwrap();
            for link in 1..=chain.joint_count() {
                point_jacobian(&chain, &data, link, &Point3::new(0.2, 0.1 * k as f64, -0.3), &mut jac).unwrap();
                let mut a = j_jt(&jac, chain.dof());
                for i in 0..6 {
                    a[(i, i)] += 0.05f64.powi(2).max(1e-12);
                }
                assert!(same(&a, &Vector6::new(0.3, -0.1, 0.2, 0.0, -0.0, 0.0)));
                solved += 1;
            }
        }
        assert!(solved > 2000 && refused > 500, "{solved} solved, {refused} refused");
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
