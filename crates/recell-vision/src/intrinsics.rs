//! Camera calibration from views of a planar board: Zhang's closed-form
//! start (homographies, the image of the absolute conic with zero skew),
//! then Levenberg–Marquardt over the intrinsics, Brown–Conrady distortion
//! (k1 k2 p1 p2 k3) and every view's pose, minimising the reprojection error
//! in pixels (what OpenCV's `calibrateCamera` minimises). It reports the RMS
//! per view and overall (OpenCV's definition: the root of the mean squared
//! point distance), the intrinsics' standard deviations from the Gauss–Newton
//! covariance, and warnings when the views cannot pin the model down.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::camera::Distortion;
use crate::homography;
use crate::{CameraModel, VisionError};

/// One view: board points (z = 0 in the board frame) and where they were seen.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// Points in the board frame, metres, z = 0.
    pub object: Vec<Point3<f64>>,
    /// Their pixels (OpenCV's convention).
    pub image: Vec<[f64; 2]>,
}

/// The calibrated camera and how well the views determine it.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraCalibration {
    /// Intrinsics and distortion.
    pub camera: CameraModel,
    /// Reprojection RMS over all points, pixels.
    pub rms_px: f64,
    /// Reprojection RMS of each view, pixels.
    pub view_rms_px: Vec<f64>,
    /// Standard deviations of fx, fy, cx, cy (pixels) and k1, k2, p1, p2, k3.
    pub std_dev: [f64; 9],
    /// Each view's board pose.
    pub camera_from_board: Vec<Isometry3<f64>>,
    /// Why the result may be poor (coverage, views, tilt).
    pub warnings: Vec<String>,
}

/// Names of the nine intrinsic parameters, in [`CameraCalibration::std_dev`] order.
pub const INTRINSIC_NAMES: [&str; 9] = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"];

/// Fewer views than this give a warning.
const MIN_GOOD_VIEWS: usize = 8;
/// A view set whose largest board tilt is below this (degrees) gives a warning.
const MIN_TILT_DEG: f64 = 20.0;
/// Corners must reach within this fraction of the image size of the border.
const EDGE_REACH: f64 = 0.15;

/// Calibrates a `width` × `height` camera from at least three views with at
/// least six points each.
pub fn calibrate_camera(width: u32, height: u32, views: &[View]) -> Result<CameraCalibration, VisionError> {
    if views.len() < 3 {
        return Err(VisionError::TooFew { what: "board views", needed: 3, got: views.len() });
    }
    for (i, v) in views.iter().enumerate() {
        if v.object.len() != v.image.len() || v.object.len() < 6 {
            return Err(VisionError::InvalidField {
                field: format!("views[{i}]"),
                reason: format!(
                    "{} board points and {} pixels; need at least 6 of each, paired",
                    v.object.len(),
                    v.image.len()
                ),
            });
        }
    }
    let (w, h) = (f64::from(width), f64::from(height));
    // Zhang's start, in pixels normalised to about [-1, 1] for conditioning.
    let norm = Matrix3::new(2.0 / w, 0.0, -1.0, 0.0, 2.0 / h, -1.0, 0.0, 0.0, 1.0);
    let mut homographies = Vec::with_capacity(views.len());
    for (i, v) in views.iter().enumerate() {
        let src: Vec<[f64; 2]> = v.object.iter().map(|p| [p.x, p.y]).collect();
        let hm = homography::from_points(&src, &v.image)
            .ok_or_else(|| VisionError::Degenerate(format!("view {i}: the board points give no homography")))?;
        homographies.push(norm * hm);
    }
    let k_norm = zhang_intrinsics(&homographies)?;
    let k = norm.try_inverse().expect("scaling") * k_norm;
    let k = Matrix3::new(k[(0, 0)], 0.0, k[(0, 2)], 0.0, k[(1, 1)], k[(1, 2)], 0.0, 0.0, 1.0);
    let k_inv = k.try_inverse().ok_or_else(|| VisionError::Degenerate("the start intrinsics are singular".into()))?;
    let mut params = vec![k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)], 0.0, 0.0, 0.0, 0.0, 0.0];
    for hn in &homographies {
        let hm = norm.try_inverse().expect("scaling") * hn;
        let pose = pose_from_homography(&k_inv, &hm);
        let r = pose.rotation.scaled_axis();
        let t = pose.translation.vector;
        params.extend([r.x, r.y, r.z, t.x, t.y, t.z]);
    }
    let (params, jtj, cost) = levenberg_marquardt(views, params, width, height)?;
    let camera = camera_of(&params, width, height);
    let n_points: usize = views.iter().map(|v| v.object.len()).sum();
    let view_rms_px: Vec<f64> = views
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let pose = view_pose(&params, i);
            let sq: f64 = v.object.iter().zip(&v.image).map(|(p, q)| point_sq_error(&camera, &pose, p, q)).sum();
            (sq / v.object.len() as f64).sqrt()
        })
        .collect();
    let rms_px = (cost / n_points as f64).sqrt();
    // Gauss–Newton covariance: σ² (JᵀJ)⁻¹ with σ² from the residuals.
    let dof = (2 * n_points).saturating_sub(params.len()).max(1);
    let sigma2 = cost / dof as f64;
    let mut std_dev = [f64::NAN; 9];
    if let Some(cov) = jtj.clone().try_inverse() {
        for (j, s) in std_dev.iter_mut().enumerate() {
            *s = (sigma2 * cov[(j, j)]).max(0.0).sqrt();
        }
    }
    let camera_from_board: Vec<Isometry3<f64>> = (0..views.len()).map(|i| view_pose(&params, i)).collect();
    let warnings = coverage_warnings(views, &camera_from_board, &camera, &std_dev);
    camera.validate()?;
    Ok(CameraCalibration { camera, rms_px, view_rms_px, std_dev, camera_from_board, warnings })
}

/// Zhang's closed form with zero skew: the image of the absolute conic
/// B = K⁻ᵀK⁻¹ from two constraints per homography plus B₁₂ = 0.
fn zhang_intrinsics(homographies: &[Matrix3<f64>]) -> Result<Matrix3<f64>, VisionError> {
    let v = |hm: &Matrix3<f64>, i: usize, j: usize| {
        let (a, b) = (hm.column(i), hm.column(j));
        [
            a[0] * b[0],
            a[0] * b[1] + a[1] * b[0],
            a[1] * b[1],
            a[2] * b[0] + a[0] * b[2],
            a[2] * b[1] + a[1] * b[2],
            a[2] * b[2],
        ]
    };
    let rows = 2 * homographies.len() + 1;
    let mut a = DMatrix::<f64>::zeros(rows.max(6), 6);
    for (n, hm) in homographies.iter().enumerate() {
        let (v12, v11, v22) = (v(hm, 0, 1), v(hm, 0, 0), v(hm, 1, 1));
        for c in 0..6 {
            a[(2 * n, c)] = v12[c];
            a[(2 * n + 1, c)] = v11[c] - v22[c];
        }
    }
    a[(rows - 1, 1)] = 1.0;
    let svd = a.svd(false, true);
    let v_t = svd.v_t.ok_or_else(|| VisionError::Degenerate("SVD failed".into()))?;
    let smallest = (0..6).min_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j])).expect("six");
    let mut b = v_t.row(smallest).transpose();
    if b[0] < 0.0 {
        b = -b;
    }
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let degenerate = || {
        VisionError::Degenerate(
            "the views do not determine the focal lengths (too few or too similar board poses)".into(),
        )
    };
    if den <= 0.0 {
        return Err(degenerate());
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    if lambda / b11 <= 0.0 {
        return Err(degenerate());
    }
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    let u0 = -b13 * alpha * alpha / lambda;
    Ok(Matrix3::new(alpha, 0.0, u0, 0.0, beta, v0, 0.0, 0.0, 1.0))
}

/// The board pose from its homography and the intrinsics.
fn pose_from_homography(k_inv: &Matrix3<f64>, hm: &Matrix3<f64>) -> Isometry3<f64> {
    let m = k_inv * hm;
    let scale = 1.0 / m.column(0).norm();
    let sign = if m[(2, 2)] * scale < 0.0 { -1.0 } else { 1.0 };
    let (r1, r2) = (m.column(0) * scale * sign, m.column(1) * scale * sign);
    let t = m.column(2) * scale * sign;
    let r = Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]);
    let svd = r.svd(true, true);
    let (u, v_t) = (svd.u.expect("u"), svd.v_t.expect("v"));
    let mut rot = u * v_t;
    if rot.determinant() < 0.0 {
        rot = -rot;
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot));
    Isometry3::from_parts(Translation3::from(Vector3::new(t[0], t[1], t[2])), rotation)
}

fn camera_of(p: &[f64], width: u32, height: u32) -> CameraModel {
    CameraModel {
        width,
        height,
        fx: p[0],
        fy: p[1],
        cx: p[2],
        cy: p[3],
        distortion: Distortion { k1: p[4], k2: p[5], p1: p[6], p2: p[7], k3: p[8] },
    }
}

fn view_pose(p: &[f64], i: usize) -> Isometry3<f64> {
    let o = 9 + 6 * i;
    Isometry3::from_parts(
        Translation3::new(p[o + 3], p[o + 4], p[o + 5]),
        UnitQuaternion::from_scaled_axis(Vector3::new(p[o], p[o + 1], p[o + 2])),
    )
}

/// Squared pixel distance of one point (a large value behind the camera).
fn point_sq_error(camera: &CameraModel, pose: &Isometry3<f64>, p: &Point3<f64>, q: &[f64; 2]) -> f64 {
    match camera.project(&(pose * p)) {
        Some(px) => (px[0] - q[0]).powi(2) + (px[1] - q[1]).powi(2),
        None => 1e12,
    }
}

/// The residuals (x and y per point) of view `i`.
fn view_residuals(p: &[f64], views: &[View], i: usize, width: u32, height: u32, out: &mut Vec<f64>) {
    let camera = camera_of(p, width, height);
    let pose = view_pose(p, i);
    for (obj, q) in views[i].object.iter().zip(&views[i].image) {
        match camera.project(&(pose * obj)) {
            Some(px) => out.extend([px[0] - q[0], px[1] - q[1]]),
            None => out.extend([1e6, 1e6]),
        }
    }
}

fn residuals(p: &[f64], views: &[View], width: u32, height: u32) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 0..views.len() {
        view_residuals(p, views, i, width, height, &mut out);
    }
    out
}

/// The Jacobian by central differences; a view's pose touches only its own rows.
fn jacobian(p: &[f64], views: &[View], width: u32, height: u32, rows: usize) -> DMatrix<f64> {
    let mut jac = DMatrix::<f64>::zeros(rows, p.len());
    let mut q = p.to_vec();
    let step = |v: f64| 1e-6 * v.abs().max(1e-2);
    for j in 0..9 {
        let hj = step(p[j]);
        q[j] = p[j] + hj;
        let plus = residuals(&q, views, width, height);
        q[j] = p[j] - hj;
        let minus = residuals(&q, views, width, height);
        q[j] = p[j];
        for r in 0..rows {
            jac[(r, j)] = (plus[r] - minus[r]) / (2.0 * hj);
        }
    }
    let mut row0 = 0;
    let (mut plus, mut minus) = (Vec::new(), Vec::new());
    for (i, v) in views.iter().enumerate() {
        for k in 0..6 {
            let j = 9 + 6 * i + k;
            let hj = step(p[j]);
            q[j] = p[j] + hj;
            plus.clear();
            view_residuals(&q, views, i, width, height, &mut plus);
            q[j] = p[j] - hj;
            minus.clear();
            view_residuals(&q, views, i, width, height, &mut minus);
            q[j] = p[j];
            for r in 0..plus.len() {
                jac[(row0 + r, j)] = (plus[r] - minus[r]) / (2.0 * hj);
            }
        }
        row0 += 2 * v.object.len();
    }
    jac
}

/// Levenberg–Marquardt with Marquardt's diagonal scaling. Returns the
/// parameters, JᵀJ at the solution and the sum of squared residuals.
fn levenberg_marquardt(
    views: &[View],
    mut p: Vec<f64>,
    width: u32,
    height: u32,
) -> Result<(Vec<f64>, DMatrix<f64>, f64), VisionError> {
    let mut r = DVector::from_vec(residuals(&p, views, width, height));
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    let rows = r.len();
    let mut jac = jacobian(&p, views, width, height, rows);
    let mut jtj = jac.transpose() * &jac;
    for _ in 0..200 {
        let g = jac.transpose() * &r;
        let mut improved = false;
        while lambda < 1e12 {
            let mut a = jtj.clone();
            for d in 0..a.nrows() {
                a[(d, d)] += lambda * jtj[(d, d)].max(1e-12);
            }
            let Some(delta) = a.cholesky().map(|c| c.solve(&(-&g))) else {
                lambda *= 10.0;
                continue;
            };
            let trial: Vec<f64> = p.iter().zip(delta.iter()).map(|(a, b)| a + b).collect();
            let r_trial = DVector::from_vec(residuals(&trial, views, width, height));
            let c_trial = r_trial.norm_squared();
            if c_trial.is_finite() && c_trial < cost {
                let relative = (cost - c_trial) / cost.max(1e-300);
                p = trial;
                r = r_trial;
                cost = c_trial;
                lambda = (lambda / 10.0).max(1e-12);
                improved = relative > 1e-12;
                break;
            }
            lambda *= 10.0;
        }
        jac = jacobian(&p, views, width, height, rows);
        jtj = jac.transpose() * &jac;
        if !improved {
            break;
        }
    }
    if !cost.is_finite() {
        return Err(VisionError::Degenerate("the calibration diverged".into()));
    }
    Ok((p, jtj, cost))
}

/// Coverage, view count, tilt and uncertainty warnings.
fn coverage_warnings(
    views: &[View],
    poses: &[Isometry3<f64>],
    camera: &CameraModel,
    std_dev: &[f64; 9],
) -> Vec<String> {
    let mut out = Vec::new();
    if views.len() < MIN_GOOD_VIEWS {
        out.push(format!(
            "only {} views: {MIN_GOOD_VIEWS} or more, at different angles, give a reliable calibration",
            views.len()
        ));
    }
    let (w, h) = (f64::from(camera.width), f64::from(camera.height));
    let all = views.iter().flat_map(|v| v.image.iter());
    let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for p in all {
        x0 = x0.min(p[0]);
        y0 = y0.min(p[1]);
        x1 = x1.max(p[0]);
        y1 = y1.max(p[1]);
    }
    let reach = [x0 / w, y0 / h, 1.0 - x1 / w, 1.0 - y1 / h];
    if reach.iter().all(|&r| r > EDGE_REACH) {
        out.push(format!(
            "corners only in the image centre (x {x0:.0}..{x1:.0}, y {y0:.0}..{y1:.0} px of {w}x{h}): distortion is poorly determined; show the board near the edges and corners too"
        ));
    }
    let max_tilt =
        poses.iter().map(|p| (p.rotation * Vector3::z()).angle(&Vector3::z()).to_degrees()).fold(0.0, f64::max);
    if max_tilt < MIN_TILT_DEG {
        out.push(format!(
            "too little tilt (the most tilted view is {max_tilt:.1}° from facing the camera): the focal lengths are poorly determined; tilt the board by 30-45° in some views"
        ));
    }
    for (j, name) in INTRINSIC_NAMES.iter().enumerate().take(2) {
        let value = if j == 0 { camera.fx } else { camera.fy };
        let relative = std_dev[j] / value;
        if relative.is_nan() || relative >= 0.01 {
            out.push(format!(
                "{name} is uncertain: standard deviation {:.2} px ({:.2} %)",
                std_dev[j],
                100.0 * std_dev[j] / value
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Vec<Point3<f64>> {
        (0..6).flat_map(|y| (0..8).map(move |x| Point3::new(0.03 * x as f64, 0.03 * y as f64, 0.0))).collect()
    }

    fn truth() -> CameraModel {
        CameraModel {
            width: 1280,
            height: 720,
            fx: 910.0,
            fy: 905.0,
            cx: 645.0,
            cy: 355.0,
            distortion: Distortion { k1: -0.12, k2: 0.08, p1: 0.001, p2: -0.0008, k3: -0.02 },
        }
    }

    fn view(camera: &CameraModel, rx: f64, ry: f64, offset: [f64; 2], z: f64) -> View {
        let pose = Isometry3::from_parts(
            Translation3::new(offset[0] - 0.105, offset[1] - 0.075, z),
            UnitQuaternion::from_euler_angles(rx, ry, 0.1),
        );
        let object = grid();
        let image = object.iter().map(|p| camera.project(&(pose * p)).unwrap()).collect();
        View { object, image }
    }

    #[test]
    fn exact_views_recover_the_camera() {
        let cam = truth();
        let views: Vec<View> = [
            (0.5, 0.0, [0.0, 0.0], 0.5),
            (-0.5, 0.2, [0.15, 0.08], 0.55),
            (0.1, 0.6, [-0.15, -0.08], 0.5),
            (0.3, -0.5, [0.18, -0.1], 0.6),
            (-0.4, -0.4, [-0.18, 0.1], 0.55),
            (0.6, 0.3, [0.05, 0.12], 0.65),
            (-0.2, 0.5, [-0.1, -0.12], 0.5),
            (0.4, -0.2, [0.2, 0.1], 0.7),
        ]
        .iter()
        .map(|&(rx, ry, o, z)| view(&cam, rx, ry, o, z))
        .collect();
        let cal = calibrate_camera(1280, 720, &views).unwrap();
        assert!((cal.camera.fx - cam.fx).abs() < 1e-3, "{:?}", cal.camera);
        assert!((cal.camera.fy - cam.fy).abs() < 1e-3);
        assert!((cal.camera.distortion.k1 - cam.distortion.k1).abs() < 1e-5);
        assert!(cal.rms_px < 1e-4, "{}", cal.rms_px);
        assert!(cal.warnings.is_empty(), "{:?}", cal.warnings);
    }

    #[test]
    fn a_poor_view_set_is_warned_about() {
        let cam = truth();
        let views: Vec<View> = [(0.05, 0.0), (0.0, 0.08), (-0.06, 0.02)]
            .iter()
            .map(|&(rx, ry)| view(&cam, rx, ry, [0.0, 0.0], 0.9))
            .collect();
        let cal = calibrate_camera(1280, 720, &views).unwrap();
        let text = cal.warnings.join("\n");
        assert!(text.contains("only 3 views"), "{text}");
        assert!(text.contains("image centre"), "{text}");
        assert!(text.contains("too little tilt"), "{text}");
        let e = calibrate_camera(1280, 720, &views[..2]).unwrap_err().to_string();
        assert!(e.contains("need at least 3 board views"), "{e}");
    }
}
