//! Per-person gaze calibration from K ≥ 5 fixations on known bench points.
//!
//! OpenFace's ~9° mean error is mostly a per-person offset (the optical axis
//! it measures is a few degrees off the visual axis a person looks along),
//! so no real person's gaze can drive the arm without a calibration. The
//! operator fixates known points on the bench (the TCP pointing at them, or
//! marks on the table) during known time windows; from the samples of each
//! window [`calibrate`] fits:
//!
//! - for the **angle mapping**, the affine map `[x, y] = o + G a` from the
//!   gaze angles to the bench point (least squares over the fixations);
//! - for the **plane mapping** (the gaze ray), per-eye angular offsets
//!   ([`EyeOffsets`]): the mean over the fixations of the median difference between
//!   each eye's measured gaze angles and those of the ray from that eye's
//!   centre (the mean of its 3D eye landmarks, else the head position) to
//!   the point. The offsets are taken in the head frame (`pose_R*`), so a
//!   head turn turns them with it: that is the head-pose correction (the
//!   offset is anatomical, fixed to the eye, not to the camera).
//!
//! Rejection: blink samples ([`BlinkGate`], default rule), then per window
//! the samples farther than 3 scaled MADs (at least 1°) from the window's
//! median, then, while more than 5 points remain, the point whose residual
//! exceeds 3× the median residual and 1° (a point the operator did not look
//! at). Residuals are reported in degrees of gaze and in metres on the bench.

use nalgebra::{Matrix3, Point3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::GazeError;
use crate::blink::{BlinkConfig, BlinkGate};
use crate::openface::GazeSample;
use crate::target::{GazeRayMapping, GazeTarget, LinearAngleMapping};

/// Fewest calibration points.
pub const MIN_POINTS: usize = 5;

/// OpenFace's gaze angles of a direction (a gaze into the camera, or along
/// the head's forward axis in the head frame, is (0, 0, −1)).
fn angles(d: &Vector3<f64>) -> [f64; 2] {
    [d.x.atan2(-d.z), d.y.atan2(-d.z)]
}

fn direction(a: [f64; 2]) -> Vector3<f64> {
    Vector3::new(a[0].tan(), a[1].tan(), -1.0).normalize()
}

/// Per-eye angular offsets of OpenFace's gaze, subtracted from each eye's
/// gaze angles (in the head frame when the sample has head pose and
/// `head_frame` is set, else in the camera frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EyeOffsets {
    /// `[eye][axis]`: offsets of `gaze_angle_x`-like and `gaze_angle_y`-like
    /// angles of eye 0 and eye 1, deg.
    pub eye_offsets_deg: [[f64; 2]; 2],
    /// The offsets turn with the head.
    pub head_frame: bool,
}

impl EyeOffsets {
    /// The sample with both eyes' gaze corrected and `gaze_angle` recomputed
    /// from their mean, as OpenFace computes it.
    pub fn apply(&self, sample: &GazeSample) -> GazeSample {
        let head = sample.head.filter(|_| self.head_frame).map(|h| h.camera_from_head());
        let mut out = *sample;
        let mut corrected = [sample.gaze_0_in_camera, sample.gaze_1_in_camera];
        for (eye, d) in corrected.iter_mut().enumerate() {
            let in_head = head.map_or(*d, |r| r.inverse() * *d);
            let a = angles(&in_head);
            let off = self.eye_offsets_deg[eye];
            let fixed = direction([a[0] - off[0].to_radians(), a[1] - off[1].to_radians()]);
            *d = head.map_or(fixed, |r| r * fixed);
        }
        out.gaze_0_in_camera = corrected[0];
        out.gaze_1_in_camera = corrected[1];
        let mean = angles(&(corrected[0] + corrected[1]));
        out.gaze_angle_rad = Vector2::new(mean[0], mean[1]);
        out
    }
}

/// One fixation of the calibration: a bench point and when it was looked at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CalibrationPoint {
    /// The point, base frame, on the work plane (x, y), m.
    pub point_xy_m: [f64; 2],
    /// Samples from this time on belong to it, s (OpenFace clock).
    pub start_s: f64,
    /// Up to this time, s.
    pub end_s: f64,
}

/// How one point fits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointResidual {
    /// Index in the input list.
    pub index: usize,
    /// Samples used (after blink and outlier rejection).
    pub samples: usize,
    /// Angle mapping: angular residual, deg, and on the bench, m.
    pub angle_deg: f64,
    /// Angle mapping residual on the bench, m.
    pub angle_m: f64,
    /// Plane mapping (both eyes' mean gaze), deg, when fitted.
    pub plane_deg: Option<f64>,
    /// Plane mapping residual on the bench, m, when fitted.
    pub plane_m: Option<f64>,
    /// Left out of the fit as an outlier.
    pub rejected: bool,
}

/// Summary of the fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationReport {
    /// Points used in the fit.
    pub points_used: usize,
    /// Samples left out as blink samples or outliers.
    pub samples_rejected: usize,
    /// RMS over the used points: angle mapping, deg.
    pub angle_rms_deg: f64,
    /// RMS over the used points: angle mapping, m on the bench.
    pub angle_rms_m: f64,
    /// RMS over the used points: plane mapping, deg.
    pub plane_rms_deg: Option<f64>,
    /// RMS over the used points: plane mapping, m on the bench.
    pub plane_rms_m: Option<f64>,
    /// Every point.
    pub points: Vec<PointResidual>,
}

/// What `recell gaze calibrate` writes and `recell gaze follow
/// --calibration` reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GazeCalibration {
    /// The fitted angle mapping.
    pub angle: LinearAngleMapping,
    /// The fitted per-eye offsets (needs the pose columns).
    pub plane: Option<EyeOffsets>,
    /// The residuals.
    pub report: CalibrationReport,
}

/// The robust centre of one window.
struct Window {
    index: usize,
    point: Point3<f64>,
    samples: Vec<GazeSample>,
    /// Median gaze angles (both eyes' mean), rad.
    angle: [f64; 2],
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 { values[n / 2] } else { 0.5 * (values[n / 2 - 1] + values[n / 2]) }
}

/// Keeps the samples within 3 scaled MADs (at least 1°) of the median on
/// both angles.
fn reject_outliers(samples: &[GazeSample]) -> Vec<GazeSample> {
    let mut centre = [0.0; 2];
    let mut spread = [0.0; 2];
    for axis in 0..2 {
        let mut v: Vec<f64> = samples.iter().map(|s| s.gaze_angle_rad[axis]).collect();
        centre[axis] = median(&mut v);
        let mut dev: Vec<f64> = v.iter().map(|x| (x - centre[axis]).abs()).collect();
        spread[axis] = (3.0 * 1.4826 * median(&mut dev)).max(1f64.to_radians());
    }
    samples
        .iter()
        .filter(|s| (0..2).all(|axis| (s.gaze_angle_rad[axis] - centre[axis]).abs() <= spread[axis]))
        .copied()
        .collect()
}

/// Fits the calibration. `ray` gives the camera pose and the work plane;
/// the plane mapping's offsets are fitted when every sample has head pose.
pub fn calibrate(
    samples: &[GazeSample],
    points: &[CalibrationPoint],
    ray: &GazeRayMapping,
    tcp_z: f64,
) -> Result<GazeCalibration, GazeError> {
    let too_few = |found: usize| GazeError::BadConfig {
        field: "calibration points",
        reason: format!("{found} usable fixation points, at least {MIN_POINTS} needed"),
    };
    if points.len() < MIN_POINTS {
        return Err(too_few(points.len()));
    }
    // Blink samples out, in time order, as the follower would see them.
    let mut gate = BlinkGate::new(BlinkConfig::default());
    let mut open = Vec::with_capacity(samples.len());
    for s in samples {
        gate.push(s, |p| open.push(*p));
    }
    let mut rejected_samples = samples.len() - open.len();
    let mut windows = Vec::new();
    for (index, p) in points.iter().enumerate() {
        let inside: Vec<GazeSample> =
            open.iter().filter(|s| s.timestamp_s >= p.start_s && s.timestamp_s <= p.end_s).copied().collect();
        if inside.len() < 3 {
            continue;
        }
        let kept = reject_outliers(&inside);
        rejected_samples += inside.len() - kept.len();
        let mut ax: Vec<f64> = kept.iter().map(|s| s.gaze_angle_rad.x).collect();
        let mut ay: Vec<f64> = kept.iter().map(|s| s.gaze_angle_rad.y).collect();
        let angle = [median(&mut ax), median(&mut ay)];
        let point = Point3::new(p.point_xy_m[0], p.point_xy_m[1], ray.plane_z);
        windows.push(Window { index, point, samples: kept, angle });
    }
    let mut used: Vec<bool> = vec![true; windows.len()];
    if windows.len() < MIN_POINTS {
        return Err(too_few(windows.len()));
    }
    let with_pose = windows.iter().all(|w| w.samples.iter().all(|s| s.head.is_some()));
    loop {
        let angle = fit_affine(&windows, &used, tcp_z)?;
        let plane = with_pose.then(|| fit_offsets(&windows, &used, ray));
        let residuals: Vec<PointResidual> =
            windows.iter().zip(&used).map(|(w, &u)| residual(w, !u, &angle, plane.as_ref(), ray)).collect();
        // The worst used point, if it stands out.
        let used_count = used.iter().filter(|u| **u).count();
        let score = |r: &PointResidual| r.plane_deg.unwrap_or(0.0).max(r.angle_deg);
        let mut scores: Vec<f64> = residuals.iter().filter(|r| !r.rejected).map(score).collect();
        let typical = median(&mut scores);
        let worst = residuals
            .iter()
            .enumerate()
            .filter(|(_, r)| !r.rejected)
            .max_by(|a, b| score(a.1).total_cmp(&score(b.1)))
            .map(|(k, r)| (k, score(r)));
        if let Some((k, s)) = worst
            && used_count > MIN_POINTS
            && s > 3.0 * typical
            && s > 1.0
        {
            used[k] = false;
            continue;
        }
        let rms = |f: &dyn Fn(&PointResidual) -> Option<f64>| {
            let v: Vec<f64> = residuals.iter().filter(|r| !r.rejected).filter_map(f).collect();
            (!v.is_empty()).then(|| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
        };
        let report = CalibrationReport {
            points_used: used_count,
            samples_rejected: rejected_samples,
            angle_rms_deg: rms(&|r| Some(r.angle_deg)).unwrap_or(0.0),
            angle_rms_m: rms(&|r| Some(r.angle_m)).unwrap_or(0.0),
            plane_rms_deg: rms(&|r| r.plane_deg),
            plane_rms_m: rms(&|r| r.plane_m),
            points: residuals,
        };
        return Ok(GazeCalibration { angle, plane, report });
    }
}

/// Least squares of `[x, y] = o + G a` over the used windows.
fn fit_affine(windows: &[Window], used: &[bool], tcp_z: f64) -> Result<LinearAngleMapping, GazeError> {
    let mut normal = Matrix3::zeros();
    let mut rhs = [Vector3::zeros(); 2];
    for (w, _) in windows.iter().zip(used).filter(|(_, u)| **u) {
        let row = Vector3::new(1.0, w.angle[0], w.angle[1]);
        normal += row * row.transpose();
        rhs[0] += row * w.point.x;
        rhs[1] += row * w.point.y;
    }
    let degenerate = || GazeError::BadConfig {
        field: "calibration points",
        reason: "the fixations' gaze angles do not span two directions (points on one line?)".into(),
    };
    let inverse = normal.try_inverse().ok_or_else(degenerate)?;
    let [cx, cy] = rhs.map(|r| inverse * r);
    let mapping =
        LinearAngleMapping { origin_xy: [cx[0], cy[0]], gains_m_per_rad: [[cx[1], cx[2]], [cy[1], cy[2]]], tcp_z };
    mapping.validate().map_err(|_| degenerate())?;
    Ok(mapping)
}

/// Each eye's gaze angles (head frame when posed) and those of the ray from
/// its centre to `point`.
fn eye_angles(s: &GazeSample, point: &Point3<f64>, ray: &GazeRayMapping) -> Option<[([f64; 2], [f64; 2]); 2]> {
    let head = s.head?;
    let camera_from_head = head.camera_from_head();
    let point_in_camera = ray.base_from_camera.inverse() * point;
    let centres = s.eye_centres_in_camera_m.unwrap_or([head.position_in_camera_m; 2]);
    let measured = [s.gaze_0_in_camera, s.gaze_1_in_camera];
    Some([0, 1].map(|eye| {
        let truth = (point_in_camera.coords - centres[eye]).normalize();
        (angles(&(camera_from_head.inverse() * measured[eye])), angles(&(camera_from_head.inverse() * truth)))
    }))
}

/// Per-eye offsets: the mean over the used windows of each window's
/// median angular difference.
fn fit_offsets(windows: &[Window], used: &[bool], ray: &GazeRayMapping) -> EyeOffsets {
    let mut per_window: [[Vec<f64>; 2]; 2] = Default::default();
    for (w, _) in windows.iter().zip(used).filter(|(_, u)| **u) {
        let mut diffs: [[Vec<f64>; 2]; 2] = Default::default();
        for s in &w.samples {
            if let Some(eyes) = eye_angles(s, &w.point, ray) {
                for (eye, (m, t)) in eyes.iter().enumerate() {
                    for axis in 0..2 {
                        diffs[eye][axis].push(m[axis] - t[axis]);
                    }
                }
            }
        }
        for eye in 0..2 {
            for axis in 0..2 {
                if !diffs[eye][axis].is_empty() {
                    per_window[eye][axis].push(median(&mut diffs[eye][axis]));
                }
            }
        }
    }
    let mut eye_offsets_deg = [[0.0; 2]; 2];
    for eye in 0..2 {
        for axis in 0..2 {
            let v = &per_window[eye][axis];
            if !v.is_empty() {
                eye_offsets_deg[eye][axis] = (v.iter().sum::<f64>() / v.len() as f64).to_degrees();
            }
        }
    }
    EyeOffsets { eye_offsets_deg, head_frame: true }
}

/// The residuals of one window under the fitted mappings.
fn residual(
    w: &Window,
    rejected: bool,
    angle: &LinearAngleMapping,
    plane: Option<&EyeOffsets>,
    ray: &GazeRayMapping,
) -> PointResidual {
    let g = angle.gains_m_per_rad;
    let predicted = [
        angle.origin_xy[0] + g[0][0] * w.angle[0] + g[0][1] * w.angle[1],
        angle.origin_xy[1] + g[1][0] * w.angle[0] + g[1][1] * w.angle[1],
    ];
    let angle_m = (predicted[0] - w.point.x).hypot(predicted[1] - w.point.y);
    // The angles that would have mapped onto the point.
    let det = g[0][0] * g[1][1] - g[0][1] * g[1][0];
    let (dx, dy) = (w.point.x - angle.origin_xy[0], w.point.y - angle.origin_xy[1]);
    let needed = [(g[1][1] * dx - g[0][1] * dy) / det, (-g[1][0] * dx + g[0][0] * dy) / det];
    let angle_deg = (needed[0] - w.angle[0]).hypot(needed[1] - w.angle[1]).to_degrees();
    let (plane_deg, plane_m) = match plane {
        Some(offsets) => plane_residual(w, offsets, ray),
        None => (None, None),
    };
    PointResidual { index: w.index, samples: w.samples.len(), angle_deg, angle_m, plane_deg, plane_m, rejected }
}

/// Median over the window of the corrected mean gaze's angle to the true
/// ray (from the head) and of its bench point's distance to the point.
fn plane_residual(w: &Window, offsets: &EyeOffsets, ray: &GazeRayMapping) -> (Option<f64>, Option<f64>) {
    let point_in_camera = ray.base_from_camera.inverse() * w.point;
    let mut degs = Vec::new();
    let mut metres = Vec::new();
    for s in &w.samples {
        let Some(head) = s.head else { continue };
        let c = offsets.apply(s);
        let mean = c.gaze_0_in_camera + c.gaze_1_in_camera;
        let truth = point_in_camera.coords - head.position_in_camera_m;
        degs.push(mean.angle(&truth).to_degrees());
        if let GazeTarget::Point(p) = ray.target(&c) {
            metres.push((p.x - w.point.x).hypot(p.y - w.point.y));
        }
    }
    let m = |v: &mut Vec<f64>| (!v.is_empty()).then(|| median(v));
    (m(&mut degs), m(&mut metres))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::openface::HeadPose;

    #[test]
    fn offsets_applied_in_the_head_frame_turn_with_the_head() {
        let head = HeadPose { position_in_camera_m: Vector3::new(0.0, 0.0, 0.8), rotation_rad: Vector3::zeros() };
        let s = GazeSample {
            frame: 1,
            face_id: 0,
            timestamp_s: 0.0,
            confidence: 0.9,
            gaze_0_in_camera: direction([0.1, 0.2]),
            gaze_1_in_camera: direction([0.1, 0.2]),
            gaze_angle_rad: Vector2::new(0.1, 0.2),
            head: Some(head),
            eye_centres_in_camera_m: None,
            au45_intensity: None,
            au45_present: None,
        };
        let offsets = EyeOffsets { eye_offsets_deg: [[2.0, -3.0], [2.0, -3.0]], head_frame: true };
        let c = offsets.apply(&s);
        let a = angles(&c.gaze_0_in_camera);
        assert!((a[0] - (0.1 - 2f64.to_radians())).abs() < 1e-12 && (a[1] - (0.2 + 3f64.to_radians())).abs() < 1e-12);
        assert!((c.gaze_angle_rad.x - a[0]).abs() < 1e-12);
        // With the head rolled 90°, the head-frame x offset acts along camera y.
        let rolled = HeadPose { rotation_rad: Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2), ..head };
        let straight =
            GazeSample { head: Some(rolled), gaze_0_in_camera: -Vector3::z(), gaze_1_in_camera: -Vector3::z(), ..s };
        let only_x = EyeOffsets { eye_offsets_deg: [[2.0, 0.0], [2.0, 0.0]], head_frame: true };
        let a = angles(&only_x.apply(&straight).gaze_0_in_camera);
        assert!(a[0].abs() < 1e-9 && (a[1].abs() - 2f64.to_radians()).abs() < 1e-9, "{a:?}");
    }
}
