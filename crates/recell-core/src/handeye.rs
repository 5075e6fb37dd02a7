//! Hand-eye calibration of a camera fixed to the arm's base (eye-to-hand):
//! the robot presents a marker held at its TCP to the camera in N poses.
//!
//! With `A_i = base_from_tcp_i` (robot kinematics), `B_i = camera_from_marker_i`
//! (marker pose measured by the camera), `X = base_from_camera` and
//! `Y = tcp_from_marker` unknown, every presentation gives `A_i Y = X B_i`.
//! Eliminating X between two presentations i, j gives the classical
//! `Â Y = Y B̂` with `Â = A_j⁻¹ A_i` and `B̂ = B_j⁻¹ B_i`.
//!
//! Two solutions:
//! - [`hand_eye_three_point`]: the dissertation's (§5.1.4): the marker centre
//!   is taken to be the TCP, and the three marker positions measured in both
//!   frames give `base_from_camera` through the auxiliary frame of eq.
//!   3.51–3.59 (least squares over all presentations when N > 3).
//! - [`hand_eye_least_squares`]: Park & Martin (IEEE T-RA 1994): the rotation
//!   of Y from the rotation vectors of all motion pairs (`α = R_Y β`, solved as
//!   an orthogonal Procrustes problem by SVD), its translation by linear least
//!   squares of `(R_Â − I) t_Y = R_Y t_B̂ − t_Â`, then X averaged over the
//!   presentations. It needs no assumption on where the marker sits and N ≥ 3
//!   presentations with at least two non-parallel rotation axes.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::GeometryError;
use crate::registration::{rigid_fit, three_point_transform};

/// A hand-eye solution with its residuals.
#[derive(Debug, Clone)]
pub struct HandEyeFit {
    /// `base_from_camera` (the dissertation's `ᶠᴿA_RS`).
    pub base_from_camera: Isometry3<f64>,
    /// `tcp_from_marker`: where the marker sits on the hand (identity for the
    /// three-point method, which assumes it).
    pub tcp_from_marker: Isometry3<f64>,
    /// Per presentation, |translation of `A_i Y − X B_i`|, metres.
    pub translation_residuals: Vec<f64>,
    /// Per presentation, the rotation angle of `(A_i Y)⁻¹ X B_i`, radians.
    pub rotation_residuals: Vec<f64>,
    /// Smallest over largest singular value of the spread of the data the
    /// rotation is determined from (motion axes for least squares, marker
    /// positions for three-point): near 0 means poor geometry.
    pub conditioning: f64,
}

fn residuals(
    a: &[Isometry3<f64>],
    b: &[Isometry3<f64>],
    x: &Isometry3<f64>,
    y: &Isometry3<f64>,
) -> (Vec<f64>, Vec<f64>) {
    a.iter()
        .zip(b)
        .map(|(ai, bi)| {
            let lhs = ai * y;
            let rhs = x * bi;
            ((lhs.translation.vector - rhs.translation.vector).norm(), lhs.rotation.angle_to(&rhs.rotation))
        })
        .unzip()
}

fn check_inputs(a: &[Isometry3<f64>], b: &[Isometry3<f64>], needed: usize) -> Result<(), GeometryError> {
    if a.len() != b.len() {
        return Err(GeometryError::LengthMismatch(a.len(), b.len()));
    }
    if a.len() < needed {
        return Err(GeometryError::TooFewPoints { needed, got: a.len() });
    }
    let finite =
        |t: &Isometry3<f64>| t.translation.vector.iter().chain(t.rotation.coords.iter()).all(|v| v.is_finite());
    if !a.iter().chain(b).all(finite) {
        return Err(GeometryError::NonFinite("hand-eye pose"));
    }
    Ok(())
}

/// The dissertation's method: marker centre = TCP, `base_from_camera` from the
/// marker positions (three-point frame for N = 3, rigid least squares for N > 3).
pub fn hand_eye_three_point(
    base_from_tcp: &[Isometry3<f64>],
    camera_from_marker: &[Isometry3<f64>],
) -> Result<HandEyeFit, GeometryError> {
    check_inputs(base_from_tcp, camera_from_marker, 3)?;
    let in_base: Vec<Point3<f64>> = base_from_tcp.iter().map(|t| Point3::from(t.translation.vector)).collect();
    let in_camera: Vec<Point3<f64>> = camera_from_marker.iter().map(|t| Point3::from(t.translation.vector)).collect();
    let fit = rigid_fit(&in_camera, &in_base)?;
    let base_from_camera = if in_base.len() == 3 {
        three_point_transform(&[in_base[0], in_base[1], in_base[2]], &[in_camera[0], in_camera[1], in_camera[2]])?
    } else {
        fit.target_from_source
    };
    let y = Isometry3::identity();
    let (translation_residuals, rotation_residuals) =
        residuals(base_from_tcp, camera_from_marker, &base_from_camera, &y);
    Ok(HandEyeFit {
        base_from_camera,
        tcp_from_marker: y,
        translation_residuals,
        rotation_residuals,
        conditioning: fit.conditioning,
    })
}

fn project_to_rotation(m: &Matrix3<f64>) -> Result<Matrix3<f64>, GeometryError> {
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(GeometryError::Degenerate("SVD did not converge".into()));
    };
    let mut s = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    Ok(u * s * v_t)
}

/// Least-squares hand-eye (Park & Martin over all presentation pairs).
pub fn hand_eye_least_squares(
    base_from_tcp: &[Isometry3<f64>],
    camera_from_marker: &[Isometry3<f64>],
) -> Result<HandEyeFit, GeometryError> {
    check_inputs(base_from_tcp, camera_from_marker, 3)?;
    let n = base_from_tcp.len();
    // The motion pairs (Â, B̂) for i < j, made on the fly: storing them would
    // take memory that grows with the square of the presentations.
    let motions = || {
        (0..n).flat_map(move |i| {
            (i + 1..n).map(move |j| {
                (base_from_tcp[j].inverse() * base_from_tcp[i], camera_from_marker[j].inverse() * camera_from_marker[i])
            })
        })
    };
    // Rotation: α_k = R_Y β_k for the rotation vectors of each motion pair.
    let mut cross = Matrix3::zeros();
    let mut spread = Matrix3::zeros();
    for (a, b) in motions() {
        let alpha = a.rotation.scaled_axis();
        let beta = b.rotation.scaled_axis();
        cross += alpha * beta.transpose();
        spread += alpha * alpha.transpose();
    }
    let ev = spread.symmetric_eigenvalues();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in ev.iter() {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    if hi <= 1e-12 {
        return Err(GeometryError::Degenerate("the presentations do not rotate the hand".into()));
    }
    // Two independent axes suffice (the third follows from orthogonality):
    // the conditioning is the middle over the largest singular value.
    let mut sorted = [ev[0], ev[1], ev[2]];
    sorted.sort_by(f64::total_cmp);
    let conditioning = (sorted[1].max(0.0) / hi).sqrt();
    if conditioning < 1e-3 {
        return Err(GeometryError::Degenerate("all hand rotations share one axis".into()));
    }
    let r_y = project_to_rotation(&cross)?;
    // Translation: (R_Â − I) t_Y = R_Y t_B̂ − t_Â, normal equations.
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for (a, b) in motions() {
        let m = a.rotation.to_rotation_matrix().into_inner() - Matrix3::identity();
        let rhs = r_y * b.translation.vector - a.translation.vector;
        ata += m.transpose() * m;
        atb += m.transpose() * rhs;
    }
    let t_y = ata
        .try_inverse()
        .ok_or_else(|| GeometryError::Degenerate("translation of the marker on the hand is undetermined".into()))?
        * atb;
    let y = Isometry3::from_parts(
        Translation3::from(t_y),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r_y)),
    );
    // X from every presentation, averaged (chordal mean of the rotations).
    let mut rot_sum = Matrix3::zeros();
    let mut t_sum = Vector3::zeros();
    for (a, b) in base_from_tcp.iter().zip(camera_from_marker) {
        let xi = a * y * b.inverse();
        rot_sum += xi.rotation.to_rotation_matrix().into_inner();
        t_sum += xi.translation.vector;
    }
    let r_x = project_to_rotation(&rot_sum)?;
    let x = Isometry3::from_parts(
        Translation3::from(t_sum / n as f64),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r_x)),
    );
    if !(crate::registration::is_finite(&x) && crate::registration::is_finite(&y)) {
        return Err(GeometryError::NonFinite("hand-eye result (poses too large)"));
    }
    let (translation_residuals, rotation_residuals) = residuals(base_from_tcp, camera_from_marker, &x, &y);
    Ok(HandEyeFit { base_from_camera: x, tcp_from_marker: y, translation_residuals, rotation_residuals, conditioning })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn pose(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
        crate::frames::from_xyz_rpy(xyz, rpy)
    }

    fn presentations(
        x: &Isometry3<f64>,
        y: &Isometry3<f64>,
        n: usize,
        noise_m: f64,
        noise_rad: f64,
        seed: u64,
    ) -> (Vec<Isometry3<f64>>, Vec<Isometry3<f64>>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut a = Vec::new();
        let mut b = Vec::new();
        for _ in 0..n {
            let ai = pose(
                [rng.random_range(0.3..0.6), rng.random_range(-0.3..0.3), rng.random_range(0.3..0.7)],
                [rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6), rng.random_range(-1.0..1.0)],
            );
            let bi = x.inverse() * ai * y;
            let jitter = pose(
                [
                    rng.random_range(-noise_m..=noise_m),
                    rng.random_range(-noise_m..=noise_m),
                    rng.random_range(-noise_m..=noise_m),
                ],
                [
                    rng.random_range(-noise_rad..=noise_rad),
                    rng.random_range(-noise_rad..=noise_rad),
                    rng.random_range(-noise_rad..=noise_rad),
                ],
            );
            a.push(ai);
            b.push(bi * jitter);
        }
        (a, b)
    }

    #[test]
    fn least_squares_recovers_camera_and_marker_offset_from_noisy_presentations() {
        let x = pose([0.1, 0.35, 0.45], [-1.9, 0.05, -1.4]);
        let y = pose([0.01, -0.02, 0.05], [0.0, 0.0, 0.3]);
        let (a, b) = presentations(&x, &y, 8, 0.0005, 0.002, 7);
        let fit = hand_eye_least_squares(&a, &b).unwrap();
        assert!((fit.base_from_camera.translation.vector - x.translation.vector).norm() < 3e-3);
        assert!(fit.base_from_camera.rotation.angle_to(&x.rotation) < 5e-3);
        assert!((fit.tcp_from_marker.translation.vector - y.translation.vector).norm() < 3e-3);
        assert!(fit.translation_residuals.iter().all(|&r| r < 5e-3));
        // Noise-free, three presentations are exact.
        let (a, b) = presentations(&x, &y, 3, 0.0, 0.0, 9);
        let fit = hand_eye_least_squares(&a, &b).unwrap();
        assert!((fit.base_from_camera.translation.vector - x.translation.vector).norm() < 1e-9);
        assert!(fit.tcp_from_marker.rotation.angle_to(&y.rotation) < 1e-9);
    }

    #[test]
    fn three_point_method_is_exact_when_the_marker_is_at_the_tcp_and_biased_otherwise() {
        let x = pose([0.1, 0.35, 0.45], [-1.9, 0.05, -1.4]);
        let (a, b) = presentations(&x, &Isometry3::identity(), 3, 0.0, 0.0, 3);
        let fit = hand_eye_three_point(&a, &b).unwrap();
        assert!((fit.base_from_camera.translation.vector - x.translation.vector).norm() < 1e-9);
        assert!(fit.translation_residuals.iter().all(|&r| r < 1e-9));
        // A marker 3 cm off the TCP biases the dissertation's method but not least squares.
        let y = pose([0.0, 0.0, 0.03], [0.0, 0.0, 0.0]);
        let (a, b) = presentations(&x, &y, 5, 0.0, 0.0, 4);
        let biased = hand_eye_three_point(&a, &b).unwrap();
        assert!(biased.translation_residuals.iter().any(|&r| r > 1e-3));
        let ls = hand_eye_least_squares(&a, &b).unwrap();
        assert!((ls.base_from_camera.translation.vector - x.translation.vector).norm() < 1e-9);
    }

    #[test]
    fn poor_geometry_is_rejected() {
        let x = pose([0.1, 0.35, 0.45], [-1.9, 0.05, -1.4]);
        // All rotations about one axis: the marker's offset along it is unobservable.
        let a: Vec<_> = (0..4).map(|k| pose([0.4, 0.1 * k as f64, 0.5], [0.0, 0.0, 0.3 * k as f64])).collect();
        let b: Vec<_> = a.iter().map(|ai| x.inverse() * ai).collect();
        assert!(hand_eye_least_squares(&a, &b).is_err());
        assert!(hand_eye_least_squares(&a[..2], &b[..2]).is_err());
        assert!(hand_eye_three_point(&a[..2], &b[..3]).is_err());
    }
}
