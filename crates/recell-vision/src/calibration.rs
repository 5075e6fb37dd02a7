//! The cell's calibrations between measuring systems, each with residuals
//! and warnings when the geometry is poor:
//!
//! - two tracking systems from corresponding points (§3.5.2, MiR odometry vs
//!   Optitrack): the three-point auxiliary frame (eq. 3.51–3.59) and least
//!   squares over N points;
//! - the Kinect frame from the three cone markers on the table (§5.1.1): the
//!   reference frame is built on the first cone (x towards the second, z
//!   normal to the plane of the three);
//! - camera to arm (§5.1.4): see [`recell_core::handeye`].

use nalgebra::{Isometry3, Point3};
use recell_core::handeye::HandEyeFit;
use recell_core::registration::{rigid_fit, three_point_frame, three_point_transform};

use crate::VisionError;

/// Smallest triangle angle, below which a three-point frame is poorly
/// conditioned (its axes swing with millimetre errors).
pub const MIN_TRIANGLE_ANGLE_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;
/// Conditioning (second over first spread singular value) below which a
/// least-squares fit is flagged.
pub const MIN_CONDITIONING: f64 = 0.1;

/// A transform between two frames with its quality.
#[derive(Debug, Clone)]
pub struct CalibrationReport {
    /// The transform mapping source-frame coordinates into the target frame.
    pub target_from_source: Isometry3<f64>,
    /// Per correspondence, |target − T·source|, metres.
    pub residuals: Vec<f64>,
    /// RMS of the residuals, metres.
    pub rms: f64,
    /// Human-readable warnings about the geometry or the fit.
    pub warnings: Vec<String>,
}

fn residuals_of(t: &Isometry3<f64>, source: &[Point3<f64>], target: &[Point3<f64>]) -> (Vec<f64>, f64) {
    let r: Vec<f64> = source.iter().zip(target).map(|(s, p)| (p - t * s).norm()).collect();
    let rms = (r.iter().map(|v| v * v).sum::<f64>() / r.len().max(1) as f64).sqrt();
    (r, rms)
}

/// The smallest angle of the triangle ABC, radians.
pub fn smallest_angle(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> f64 {
    let angle = |p: &Point3<f64>, q: &Point3<f64>, r: &Point3<f64>| (q - p).angle(&(r - p));
    angle(a, b, c).min(angle(b, c, a)).min(angle(c, a, b))
}

fn triangle_warnings(points: &[Point3<f64>; 3], which: &str, warnings: &mut Vec<String>) {
    let min_angle = smallest_angle(&points[0], &points[1], &points[2]);
    if min_angle < MIN_TRIANGLE_ANGLE_RAD {
        warnings.push(format!(
            "the three {which} points form a thin triangle (smallest angle {:.1}°): the frame's axes are sensitive to measurement error",
            min_angle.to_degrees()
        ));
    }
}

/// The three-point method (eq. 3.51): points A, B, C measured in both
/// frames. Extra correspondences (if any) are only used for residuals.
pub fn three_point(source: &[Point3<f64>], target: &[Point3<f64>]) -> Result<CalibrationReport, VisionError> {
    if source.len() != target.len() || source.len() < 3 {
        return Err(VisionError::TooFew {
            what: "corresponding points (same count in both frames)",
            needed: 3,
            got: source.len().min(target.len()),
        });
    }
    let s3 = [source[0], source[1], source[2]];
    let t3 = [target[0], target[1], target[2]];
    let t = three_point_transform(&t3, &s3)?;
    let mut warnings = Vec::new();
    triangle_warnings(&s3, "source", &mut warnings);
    let (residuals, rms) = residuals_of(&t, source, target);
    // Side lengths must agree between the frames: a rigid transform keeps them.
    for (i, j) in [(0, 1), (1, 2), (2, 0)] {
        let ds = (s3[i] - s3[j]).norm();
        let dt = (t3[i] - t3[j]).norm();
        if (ds - dt).abs() > 0.01 * ds.max(dt) + 1e-3 {
            warnings.push(format!("distance between points {i} and {j} is {ds:.4} m in the source but {dt:.4} m in the target: check the correspondences"));
        }
    }
    Ok(CalibrationReport { target_from_source: t, residuals, rms, warnings })
}

/// Least-squares rigid fit over N ≥ 3 correspondences.
pub fn rigid(source: &[Point3<f64>], target: &[Point3<f64>]) -> Result<CalibrationReport, VisionError> {
    let fit = rigid_fit(source, target)?;
    let mut warnings = Vec::new();
    if fit.conditioning < MIN_CONDITIONING {
        warnings.push(format!("the source points are nearly collinear (conditioning {:.3}): the rotation about their line is poorly determined", fit.conditioning));
    }
    if fit.reflection_corrected {
        warnings.push("the best fit was a reflection: the correspondences are probably mismatched".into());
    }
    if source.len() == 3 {
        triangle_warnings(&[source[0], source[1], source[2]], "source", &mut warnings);
    }
    // Leave-one-out: a point far from the fit of the others is suspect.
    if source.len() >= 4 {
        for i in 0..source.len() {
            let (s_rest, t_rest): (Vec<_>, Vec<_>) =
                source.iter().zip(target).enumerate().filter(|(k, _)| *k != i).map(|(_, (s, t))| (*s, *t)).unzip();
            if let Ok(other) = rigid_fit(&s_rest, &t_rest) {
                let r = (target[i] - other.target_from_source * source[i]).norm();
                if r > 0.005 && r > 5.0 * other.rms {
                    warnings.push(format!("point {i} is {:.1} mm from the fit of the other points (their RMS {:.1} mm): a bad measurement?", r * 1e3, other.rms * 1e3));
                }
            }
        }
    }
    Ok(CalibrationReport {
        target_from_source: fit.target_from_source,
        residuals: fit.residuals,
        rms: fit.rms,
        warnings,
    })
}

/// Kinect frame from the three cone markers (§5.1.1): returns
/// `kinect_from_cones`, the frame built on the first cone. With the cones'
/// positions also known in the world (`cones_in_world`), returns
/// `kinect_from_world` by the three-point method instead, with residuals.
pub fn kinect_from_cones(
    cones_in_kinect: &[Point3<f64>; 3],
    cones_in_world: Option<&[Point3<f64>; 3]>,
) -> Result<CalibrationReport, VisionError> {
    let mut warnings = Vec::new();
    triangle_warnings(cones_in_kinect, "cone", &mut warnings);
    match cones_in_world {
        None => {
            let kinect_from_cones = three_point_frame(&cones_in_kinect[0], &cones_in_kinect[1], &cones_in_kinect[2])?;
            Ok(CalibrationReport { target_from_source: kinect_from_cones, residuals: Vec::new(), rms: 0.0, warnings })
        }
        Some(world) => {
            let mut report = three_point(world, cones_in_kinect)?;
            report.warnings.extend(warnings);
            Ok(report)
        }
    }
}

/// Warnings for a hand-eye fit: poor rotation spread, large residuals.
pub fn hand_eye_warnings(fit: &HandEyeFit) -> Vec<String> {
    let mut warnings = Vec::new();
    if fit.conditioning < MIN_CONDITIONING {
        warnings.push(format!(
            "poor geometry (conditioning {:.3}): present the marker with rotations about at least two clearly different axes",
            fit.conditioning
        ));
    }
    let worst = fit.translation_residuals.iter().copied().fold(0.0, f64::max);
    if worst > 0.005 {
        warnings.push(format!(
            "largest translation residual {:.1} mm: check the presentations or the marker's mounting",
            worst * 1e3
        ));
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn known() -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::new(1.2, -0.4, 0.05), UnitQuaternion::from_euler_angles(0.02, -0.01, 0.8))
    }

    #[test]
    fn three_point_and_rigid_recover_a_known_transform_from_noisy_points() {
        let t = known();
        let src = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(2.0, 0.1, 0.0),
            Point3::new(0.5, 1.8, 0.0),
            Point3::new(1.5, 1.5, 0.3),
            Point3::new(-0.5, 0.8, 0.1),
        ];
        let noise = [
            Vector3::new(0.001, -0.0005, 0.0),
            Vector3::new(-0.0008, 0.0006, 0.0004),
            Vector3::new(0.0, 0.0009, -0.0007),
            Vector3::new(0.0005, 0.0, 0.0008),
            Vector3::new(-0.0006, -0.0004, 0.0),
        ];
        let dst: Vec<_> = src.iter().zip(&noise).map(|(p, n)| t * p + n).collect();
        let tp = three_point(&src, &dst).unwrap();
        assert!((tp.target_from_source.translation.vector - t.translation.vector).norm() < 5e-3);
        assert!(tp.target_from_source.rotation.angle_to(&t.rotation) < 2e-3);
        assert!(tp.warnings.is_empty(), "{:?}", tp.warnings);
        let ls = rigid(&src, &dst).unwrap();
        assert!((ls.target_from_source.translation.vector - t.translation.vector).norm() < 2e-3);
        assert!(ls.rms < 2e-3);
        assert!(ls.warnings.is_empty(), "{:?}", ls.warnings);
    }

    #[test]
    fn poor_geometry_and_bad_points_are_flagged() {
        let t = known();
        let thin = [Point3::new(0.0, 0.0, 0.0), Point3::new(2.0, 0.0, 0.0), Point3::new(1.0, 0.1, 0.0)];
        let dst: Vec<_> = thin.iter().map(|p| t * p).collect();
        assert!(!three_point(&thin, &dst).unwrap().warnings.is_empty());
        let src = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(1.0, 1.0, 0.0),
            Point3::new(0.5, 0.5, 0.5),
        ];
        let mut dst: Vec<_> = src.iter().map(|p| t * p).collect();
        dst[4] += Vector3::new(0.05, 0.0, 0.0);
        let r = rigid(&src, &dst).unwrap();
        assert!(r.warnings.iter().any(|w| w.contains("point 4")), "{:?}", r.warnings);
        assert!(three_point(&src[..2], &dst[..2]).is_err());
    }

    #[test]
    fn cone_frame_is_built_on_the_first_cone() {
        let t = known();
        let world = [Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0), Point3::new(0.0, 0.8, 0.0)];
        let kin = [t * world[0], t * world[1], t * world[2]];
        let r = kinect_from_cones(&kin, None).unwrap();
        // The world's axes happen to be the cone frame's (x to cone 2, z up).
        assert!((r.target_from_source.translation.vector - t.translation.vector).norm() < 1e-12);
        assert!(r.target_from_source.rotation.angle_to(&t.rotation) < 1e-12);
        let r = kinect_from_cones(&kin, Some(&world)).unwrap();
        assert!(r.rms < 1e-12);
    }
}
