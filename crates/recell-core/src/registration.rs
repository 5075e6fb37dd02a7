//! Point-set registration: the dissertation's three-point auxiliary frame
//! (eq. 3.51–3.59) and the least-squares rigid fit (Kabsch/Umeyama) for N ≥ 3
//! correspondences.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::GeometryError;

/// Smallest accepted |(B−A)×(C−A)| relative to |B−A|·|C−A|: below it the three
/// points are treated as collinear (angle at A under about 0.06°).
const MIN_SINE: f64 = 1e-3;

/// The auxiliary frame spanned by three points, expressed in the frame the
/// points are given in (eq. 3.52–3.55): origin at A, x towards B, z normal to
/// the plane ABC, y = z × x. Returns `points_frame_from_aux`.
pub fn three_point_frame(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Result<Isometry3<f64>, GeometryError> {
    for p in [a, b, c] {
        if !p.coords.iter().all(|v| v.is_finite()) {
            return Err(GeometryError::NonFinite("three-point frame point"));
        }
    }
    let ab = b - a;
    let ac = c - a;
    let (lab, lac) = (ab.norm(), ac.norm());
    if lab < f64::EPSILON || lac < f64::EPSILON {
        return Err(GeometryError::Degenerate("two of the three points coincide".into()));
    }
    let normal = ab.cross(&ac);
    if normal.norm() < MIN_SINE * lab * lac {
        return Err(GeometryError::Degenerate("the three points are collinear".into()));
    }
    let x = ab / lab;
    let z = normal.normalize();
    let y = z.cross(&x);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    let frame = Isometry3::from_parts(Translation3::from(a.coords), UnitQuaternion::from_rotation_matrix(&rot));
    if !is_finite(&frame) {
        return Err(GeometryError::NonFinite("three-point frame (coordinates too large)"));
    }
    Ok(frame)
}

/// Whether every number of a transform is finite.
pub fn is_finite(t: &Isometry3<f64>) -> bool {
    t.translation.vector.iter().chain(t.rotation.coords.iter()).all(|v| v.is_finite())
}

/// The transform between two frames from the same three physical points
/// measured in both (eq. 3.51): `p_from_m = p_from_aux · (m_from_aux)⁻¹`.
/// `in_p` holds A, B, C in frame p; `in_m` the same points in frame m.
pub fn three_point_transform(
    in_p: &[Point3<f64>; 3],
    in_m: &[Point3<f64>; 3],
) -> Result<Isometry3<f64>, GeometryError> {
    let p_from_aux = three_point_frame(&in_p[0], &in_p[1], &in_p[2])?;
    let m_from_aux = three_point_frame(&in_m[0], &in_m[1], &in_m[2])?;
    Ok(p_from_aux * m_from_aux.inverse())
}

/// Result of a least-squares rigid fit.
#[derive(Debug, Clone)]
pub struct RigidFit {
    /// The transform that maps the source points onto the target points.
    pub target_from_source: Isometry3<f64>,
    /// Per-point residual distance |target_i − T·source_i| in metres.
    pub residuals: Vec<f64>,
    /// Root mean square of the residuals in metres.
    pub rms: f64,
    /// Whether the unconstrained optimum was a reflection and the fit was
    /// forced onto a proper rotation (a sign of bad correspondences).
    pub reflection_corrected: bool,
    /// Ratio of the second to the first singular value of the centred
    /// source cloud's spread; near 0 means the points are almost collinear
    /// and the rotation about that line is poorly determined.
    pub conditioning: f64,
}

/// Least-squares rigid transform (rotation and translation, no scale) mapping
/// `source[i]` onto `target[i]` (Kabsch; Umeyama's sign correction guards
/// against reflections). Needs N ≥ 3 non-collinear points.
pub fn rigid_fit(source: &[Point3<f64>], target: &[Point3<f64>]) -> Result<RigidFit, GeometryError> {
    if source.len() != target.len() {
        return Err(GeometryError::LengthMismatch(source.len(), target.len()));
    }
    let n = source.len();
    if n < 3 {
        return Err(GeometryError::TooFewPoints { needed: 3, got: n });
    }
    if !source.iter().chain(target).all(|p| p.coords.iter().all(|v| v.is_finite())) {
        return Err(GeometryError::NonFinite("registration point"));
    }
    let inv_n = 1.0 / n as f64;
    let cs = source.iter().fold(Vector3::zeros(), |acc, p| acc + p.coords) * inv_n;
    let ct = target.iter().fold(Vector3::zeros(), |acc, p| acc + p.coords) * inv_n;
    let mut cov = Matrix3::zeros();
    let mut spread_s = Matrix3::zeros();
    for (s, t) in source.iter().zip(target) {
        let ds = s.coords - cs;
        let dt = t.coords - ct;
        cov += dt * ds.transpose();
        spread_s += ds * ds.transpose();
    }
    let spread_sv = spread_s.symmetric_eigenvalues();
    let mut ev = [spread_sv[0], spread_sv[1], spread_sv[2]];
    ev.sort_by(|a, b| b.total_cmp(a));
    if ev[0] <= f64::EPSILON {
        return Err(GeometryError::Degenerate("all source points coincide".into()));
    }
    let conditioning = (ev[1].max(0.0) / ev[0]).sqrt();
    if conditioning < MIN_SINE {
        return Err(GeometryError::Degenerate("the source points are collinear".into()));
    }
    let svd = cov.svd(true, true);
    let (u, v_t) = match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => (u, v_t),
        _ => return Err(GeometryError::Degenerate("SVD did not converge".into())),
    };
    let d = (u * v_t).determinant();
    let mut s = Matrix3::identity();
    if d < 0.0 {
        s[(2, 2)] = -1.0;
    }
    // With a (near) rank-2 covariance, as for three points or a planar set,
    // the sign flip only fixes the free third axis; it is a true reflection
    // only when the smallest singular value carries weight.
    let sv = svd.singular_values;
    let reflection_corrected = d < 0.0 && sv.min() > 1e-9 * sv.max();
    let r = u * s * v_t;
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = ct - rot * cs;
    let target_from_source = Isometry3::from_parts(Translation3::from(t), rot);
    if !is_finite(&target_from_source) {
        return Err(GeometryError::NonFinite("rigid fit result (coordinates too large)"));
    }
    let residuals: Vec<f64> = source.iter().zip(target).map(|(s, t)| (t - target_from_source * s).norm()).collect();
    let rms = (residuals.iter().map(|r| r * r).sum::<f64>() * inv_n).sqrt();
    if !rms.is_finite() {
        return Err(GeometryError::NonFinite("rigid fit residuals (coordinates too large)"));
    }
    Ok(RigidFit { target_from_source, residuals, rms, reflection_corrected, conditioning })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_transform(rng: &mut ChaCha8Rng) -> Isometry3<f64> {
        let axis = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let angle = rng.random_range(-3.0..3.0);
        let rot = UnitQuaternion::from_scaled_axis(axis.normalize() * angle);
        let t = Vector3::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
        Isometry3::from_parts(Translation3::from(t), rot)
    }

    fn random_points(rng: &mut ChaCha8Rng, n: usize) -> Vec<Point3<f64>> {
        (0..n)
            .map(|_| Point3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)))
            .collect()
    }

    /// Gaussian sample by Box–Muller, to keep the test free of extra crates.
    fn gauss(rng: &mut ChaCha8Rng) -> f64 {
        let u1: f64 = rng.random_range(1e-12..1.0);
        let u2: f64 = rng.random_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    #[test]
    fn three_point_frame_axes_follow_the_definition() {
        let f =
            three_point_frame(&Point3::new(1.0, 1.0, 0.0), &Point3::new(3.0, 1.0, 0.0), &Point3::new(1.0, 2.0, 0.0))
                .unwrap();
        let x = f.rotation * Vector3::x();
        let z = f.rotation * Vector3::z();
        assert!((x - Vector3::x()).norm() < 1e-12);
        assert!((z - Vector3::z()).norm() < 1e-12);
        assert!((f.translation.vector - Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn three_point_rejects_degenerate_sets() {
        let a = Point3::new(0.0, 0.0, 0.0);
        assert!(three_point_frame(&a, &a, &Point3::new(1.0, 0.0, 0.0)).is_err());
        assert!(three_point_frame(&a, &Point3::new(1.0, 0.0, 0.0), &Point3::new(2.0, 0.0, 0.0)).is_err());
        assert!(three_point_frame(&a, &Point3::new(f64::NAN, 0.0, 0.0), &Point3::new(0.0, 1.0, 0.0)).is_err());
    }

    #[test]
    fn three_point_and_least_squares_agree_on_exact_data() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..50 {
            let p_from_m = random_transform(&mut rng);
            let in_m = random_points(&mut rng, 3);
            let in_p: Vec<_> = in_m.iter().map(|q| p_from_m * q).collect();
            let three = three_point_transform(&[in_p[0], in_p[1], in_p[2]], &[in_m[0], in_m[1], in_m[2]]).unwrap();
            let ls = rigid_fit(&in_m, &in_p).unwrap();
            assert!((three.to_homogeneous() - p_from_m.to_homogeneous()).norm() < 1e-9);
            assert!((ls.target_from_source.to_homogeneous() - three.to_homogeneous()).norm() < 1e-9);
            assert!(ls.rms < 1e-9);
            assert!(!ls.reflection_corrected);
        }
    }

    #[test]
    fn rigid_fit_recovers_transform_from_noisy_points() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let sigma = 0.5e-3;
        for _ in 0..20 {
            let truth = random_transform(&mut rng);
            let src = random_points(&mut rng, 40);
            let dst: Vec<_> = src
                .iter()
                .map(|p| truth * p + Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)) * sigma)
                .collect();
            let fit = rigid_fit(&src, &dst).unwrap();
            let dt = (fit.target_from_source.translation.vector - truth.translation.vector).norm();
            let dr = fit.target_from_source.rotation.angle_to(&truth.rotation);
            assert!(dt < 1e-3, "translation error {dt}");
            assert!(dr < 2e-3, "rotation error {dr}");
            // RMS residual of 3-D isotropic noise is about sigma·√3.
            assert!(fit.rms > 0.5 * sigma && fit.rms < 3.0 * sigma, "rms {}", fit.rms);
            assert_eq!(fit.residuals.len(), 40);
        }
    }

    #[test]
    fn rigid_fit_guards_against_reflection() {
        // Target is a mirror image: the best proper rotation is not a reflection.
        let src = vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(0.0, 0.0, 1.0),
        ];
        let dst: Vec<_> = src.iter().map(|p| Point3::new(p.x, p.y, -p.z)).collect();
        let fit = rigid_fit(&src, &dst).unwrap();
        assert!(fit.reflection_corrected);
        assert!((fit.target_from_source.rotation.to_rotation_matrix().matrix().determinant() - 1.0).abs() < 1e-9);
        assert!(fit.rms > 0.1);
    }

    #[test]
    fn rigid_fit_rejects_bad_input() {
        let p = Point3::new(0.0, 0.0, 0.0);
        assert!(matches!(rigid_fit(&[p, p], &[p, p]), Err(GeometryError::TooFewPoints { .. })));
        assert!(matches!(rigid_fit(&[p, p, p], &[p, p]), Err(GeometryError::LengthMismatch(3, 2))));
        assert!(rigid_fit(&[p, p, p], &[p, p, p]).is_err());
        let line = [p, Point3::new(1.0, 0.0, 0.0), Point3::new(2.0, 0.0, 0.0)];
        assert!(rigid_fit(&line, &line).is_err());
    }
}
