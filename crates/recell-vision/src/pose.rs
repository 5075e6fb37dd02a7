//! Pose of a planar square marker (IPPE) and Levenberg–Marquardt refinement
//! of a pose from 2D–3D correspondences.
//!
//! IPPE (Collins & Bartoli, "Infinitesimal Plane-Based Pose Estimation",
//! IJCV 2014): the homography from the marker plane to normalised image
//! coordinates is differentiated at the marker centre; its 2×2 Jacobian and
//! the centre's viewing ray give exactly two rotations that are consistent to
//! first order (the well-known planar ambiguity). Each gets its least-squares
//! translation and reprojection error; both are refined and returned sorted.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};

use crate::{CameraModel, VisionError, homography};

/// One pose hypothesis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseCandidate {
    /// The marker's pose in the camera frame.
    pub camera_from_marker: Isometry3<f64>,
    /// Root-mean-square reprojection error over the corners, pixels.
    pub reprojection_error_px: f64,
}

/// The pose of one square marker with both IPPE candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerPose {
    /// The better (refined) candidate.
    pub best: PoseCandidate,
    /// The other (refined) candidate of the planar ambiguity.
    pub alternative: PoseCandidate,
}

impl MarkerPose {
    /// The ratio of the alternative's to the best's reprojection error: large
    /// means the ambiguity is resolved, near 1 that it is not.
    pub fn ambiguity_ratio(&self) -> f64 {
        self.alternative.reprojection_error_px / self.best.reprojection_error_px.max(1e-12)
    }
}

/// The corners of a square marker of side `side` in its own frame, in
/// OpenCV's order (printed top-left, top-right, bottom-right, bottom-left).
pub fn marker_corners(side: f64) -> [Point3<f64>; 4] {
    let h = 0.5 * side;
    [Point3::new(-h, h, 0.0), Point3::new(h, h, 0.0), Point3::new(h, -h, 0.0), Point3::new(-h, -h, 0.0)]
}

/// OpenCV's rotation vector (axis × angle) of a pose.
pub fn rvec(pose: &Isometry3<f64>) -> [f64; 3] {
    let v = pose.rotation.scaled_axis();
    [v.x, v.y, v.z]
}

/// Pose from an OpenCV rotation vector and translation.
pub fn from_rvec_tvec(rvec: [f64; 3], tvec: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(tvec[0], tvec[1], tvec[2]),
        UnitQuaternion::from_scaled_axis(Vector3::from(rvec)),
    )
}

/// RMS reprojection error of a pose, pixels (infinite when a point is behind the camera).
pub fn reprojection_rms(
    camera: &CameraModel,
    camera_from_object: &Isometry3<f64>,
    object: &[Point3<f64>],
    image: &[[f64; 2]],
) -> f64 {
    let mut sum = 0.0;
    for (p, q) in object.iter().zip(image) {
        match camera.project(&(camera_from_object * p)) {
            Some(px) => sum += (px[0] - q[0]).powi(2) + (px[1] - q[1]).powi(2),
            None => return f64::INFINITY,
        }
    }
    (sum / object.len().max(1) as f64).sqrt()
}

/// The two IPPE rotations from the Jacobian `j` of the plane-to-image
/// homography at the origin and the origin's normalised image point `(p, q)`.
fn ippe_rotations(j: [[f64; 2]; 2], p: f64, q: f64) -> Option<[Matrix3<f64>; 2]> {
    // Rotation taking the optical axis onto the origin's viewing ray.
    let t = (p * p + q * q).sqrt();
    let s = (p * p + q * q + 1.0).sqrt();
    let rv = if t < 1e-12 {
        Matrix3::identity()
    } else {
        let axis = nalgebra::Unit::new_normalize(Vector3::new(-q, p, 0.0));
        Rotation3::from_axis_angle(&axis, (1.0 / s).acos()).into_inner()
    };
    // B = first two rows of (Rv columns 0,1) minus the ray times Rv's third row.
    let b = nalgebra::Matrix2::new(
        rv[(0, 0)] - p * rv[(2, 0)],
        rv[(0, 1)] - p * rv[(2, 1)],
        rv[(1, 0)] - q * rv[(2, 0)],
        rv[(1, 1)] - q * rv[(2, 1)],
    );
    let binv = b.try_inverse()?;
    let a = binv * nalgebra::Matrix2::new(j[0][0], j[0][1], j[1][0], j[1][1]);
    // Largest singular value of A.
    let ata00 = a[(0, 0)] * a[(0, 0)] + a[(0, 1)] * a[(0, 1)];
    let ata01 = a[(0, 0)] * a[(1, 0)] + a[(0, 1)] * a[(1, 1)];
    let ata11 = a[(1, 0)] * a[(1, 0)] + a[(1, 1)] * a[(1, 1)];
    let gamma2 = 0.5 * (ata00 + ata11 + ((ata00 - ata11).powi(2) + 4.0 * ata01 * ata01).sqrt());
    if gamma2 <= f64::EPSILON {
        return None;
    }
    let r = a / gamma2.sqrt();
    let b0 = (1.0 - r[(0, 0)].powi(2) - r[(1, 0)].powi(2)).max(0.0).sqrt();
    let mut b1 = (1.0 - r[(0, 1)].powi(2) - r[(1, 1)].powi(2)).max(0.0).sqrt();
    if -r[(0, 0)] * r[(0, 1)] - r[(1, 0)] * r[(1, 1)] < 0.0 {
        b1 = -b1;
    }
    let make = |sign: f64| {
        let c0 = Vector3::new(r[(0, 0)], r[(1, 0)], sign * b0);
        let c1 = Vector3::new(r[(0, 1)], r[(1, 1)], sign * b1);
        let c2 = c0.cross(&c1);
        rv * Matrix3::from_columns(&[c0, c1, c2])
    };
    Some([make(1.0), make(-1.0)])
}

/// Least-squares translation for a known rotation from normalised image points.
fn translation_for(rotation: &Matrix3<f64>, object: &[Point3<f64>], normalised: &[[f64; 2]]) -> Option<Vector3<f64>> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for (p, n) in object.iter().zip(normalised) {
        let rp = rotation * p.coords;
        // u (rp.z + tz) = rp.x + tx  →  tx − u tz = u rp.z − rp.x (same for v).
        for (row, rhs) in
            [(Vector3::new(1.0, 0.0, -n[0]), n[0] * rp.z - rp.x), (Vector3::new(0.0, 1.0, -n[1]), n[1] * rp.z - rp.y)]
        {
            ata += row * row.transpose();
            atb += row * rhs;
        }
    }
    ata.try_inverse().map(|inv| inv * atb)
}

/// Pose of a square marker of side `side` (metres) from its four corners in
/// pixels (OpenCV's order). Both IPPE candidates are refined.
pub fn solve_square(camera: &CameraModel, corners_px: &[[f64; 2]; 4], side: f64) -> Result<MarkerPose, VisionError> {
    if !(side.is_finite() && side > 0.0) {
        return Err(VisionError::InvalidField {
            field: "marker size".into(),
            reason: format!("{side} must be a positive length"),
        });
    }
    if !corners_px.iter().flatten().all(|v| v.is_finite()) {
        return Err(VisionError::Degenerate("non-finite corner".into()));
    }
    let object = marker_corners(side);
    let normalised: Vec<[f64; 2]> = corners_px.iter().map(|c| camera.undistort(*c)).collect();
    let plane: [[f64; 2]; 4] = [
        [object[0].x, object[0].y],
        [object[1].x, object[1].y],
        [object[2].x, object[2].y],
        [object[3].x, object[3].y],
    ];
    let dst = [normalised[0], normalised[1], normalised[2], normalised[3]];
    let h = homography::from_four_points(&plane, &dst)
        .ok_or_else(|| VisionError::Degenerate("corners are collinear".into()))?;
    // Jacobian of the homography at the plane origin (H normalised, H22 = 1).
    let j = [
        [h[(0, 0)] - h[(2, 0)] * h[(0, 2)], h[(0, 1)] - h[(2, 1)] * h[(0, 2)]],
        [h[(1, 0)] - h[(2, 0)] * h[(1, 2)], h[(1, 1)] - h[(2, 1)] * h[(1, 2)]],
    ];
    let rotations = ippe_rotations(j, h[(0, 2)], h[(1, 2)])
        .ok_or_else(|| VisionError::Degenerate("IPPE has no solution".into()))?;
    let mut candidates = Vec::with_capacity(2);
    for rot in rotations {
        let Some(t) = translation_for(&rot, &object, &normalised) else { continue };
        let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot));
        let initial = Isometry3::from_parts(Translation3::from(t), r);
        let refined = refine_pose(camera, &object, corners_px, &initial);
        candidates.push(PoseCandidate {
            camera_from_marker: refined,
            reprojection_error_px: reprojection_rms(camera, &refined, &object, corners_px),
        });
    }
    if candidates.len() < 2 {
        return Err(VisionError::Degenerate("no valid translation".into()));
    }
    candidates.sort_by(|a, b| a.reprojection_error_px.total_cmp(&b.reprojection_error_px));
    Ok(MarkerPose { best: candidates[0], alternative: candidates[1] })
}

/// Levenberg–Marquardt on the reprojection error (pixels, with distortion)
/// over a left rotation increment and the translation. Stops after 30
/// iterations or when the step is negligible.
pub fn refine_pose(
    camera: &CameraModel,
    object: &[Point3<f64>],
    image: &[[f64; 2]],
    initial: &Isometry3<f64>,
) -> Isometry3<f64> {
    let residual = |pose: &Isometry3<f64>| -> Option<Vec<f64>> {
        let mut r = Vec::with_capacity(2 * object.len());
        for (p, q) in object.iter().zip(image) {
            let px = camera.project(&(pose * p))?;
            r.push(px[0] - q[0]);
            r.push(px[1] - q[1]);
        }
        Some(r)
    };
    let perturb = |pose: &Isometry3<f64>, d: &SVector<f64, 6>| {
        let rot = UnitQuaternion::from_scaled_axis(Vector3::new(d[0], d[1], d[2])) * pose.rotation;
        Isometry3::from_parts(Translation3::from(pose.translation.vector + Vector3::new(d[3], d[4], d[5])), rot)
    };
    let mut pose = *initial;
    let Some(mut r) = residual(&pose) else { return pose };
    let mut cost: f64 = r.iter().map(|v| v * v).sum();
    let mut lambda = 1e-3;
    for _ in 0..30 {
        // Forward-difference Jacobian, 2N × 6.
        let mut jtj = SMatrix::<f64, 6, 6>::zeros();
        let mut jtr = SVector::<f64, 6>::zeros();
        let n = r.len();
        let mut jac = vec![[0.0; 6]; n];
        for k in 0..6 {
            let mut d = SVector::<f64, 6>::zeros();
            let h = if k < 3 { 1e-7 } else { 1e-7 * (1.0 + pose.translation.vector.norm()) };
            d[k] = h;
            let Some(rk) = residual(&perturb(&pose, &d)) else { return pose };
            for i in 0..n {
                jac[i][k] = (rk[i] - r[i]) / h;
            }
        }
        for (row, ri) in jac.iter().zip(&r) {
            for a in 0..6 {
                for b in 0..6 {
                    jtj[(a, b)] += row[a] * row[b];
                }
                jtr[a] += row[a] * ri;
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut damped = jtj;
            for d in 0..6 {
                damped[(d, d)] += lambda * (jtj[(d, d)] + 1e-12);
            }
            let Some(step) = damped.lu().solve(&(-jtr)) else { break };
            let candidate = perturb(&pose, &step);
            if let Some(rc) = residual(&candidate) {
                let c: f64 = rc.iter().map(|v| v * v).sum();
                if c < cost {
                    let small = step.norm() < 1e-12 || cost - c < 1e-14 * cost.max(1e-30);
                    pose = candidate;
                    r = rc;
                    cost = c;
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = !small;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    pose
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ippe_recovers_a_tilted_marker_and_reports_the_mirror_candidate() {
        let cam = CameraModel::ideal(1280, 720, 70f64.to_radians());
        let truth = Isometry3::from_parts(
            Translation3::new(0.1, -0.05, 0.8),
            UnitQuaternion::from_euler_angles(0.5, -0.3, 0.2)
                * UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        );
        let side = 0.067;
        let corners: Vec<[f64; 2]> = marker_corners(side).iter().map(|p| cam.project(&(truth * p)).unwrap()).collect();
        let corners = [corners[0], corners[1], corners[2], corners[3]];
        let pose = solve_square(&cam, &corners, side).unwrap();
        let est = pose.best.camera_from_marker;
        assert!((est.translation.vector - truth.translation.vector).norm() < 1e-9);
        assert!(est.rotation.angle_to(&truth.rotation) < 1e-8);
        assert!(pose.best.reprojection_error_px < 1e-6);
        assert!(pose.alternative.reprojection_error_px >= pose.best.reprojection_error_px);
        assert!(solve_square(&cam, &corners, -1.0).is_err());
    }

    #[test]
    fn rvec_round_trip() {
        let p = from_rvec_tvec([0.1, -0.2, 0.3], [1.0, 2.0, 3.0]);
        let r = rvec(&p);
        assert!((r[0] - 0.1).abs() < 1e-12 && (r[1] + 0.2).abs() < 1e-12 && (r[2] - 0.3).abs() < 1e-12);
    }
}
