//! Demo leg: marker-based localisation of the arm on the battery (§5.1.4,
//! §5.4.2). The mobile base stops in front of the table with the ~50 mm
//! error of its navigation; the synthetic RealSense on the robot renders the
//! table's markers from the true pose; the detector, the multi-marker pose,
//! the hand-eye calibration (least squares over noisy presentations) and the
//! chain of eq. 5.2–5.4 give the bolt in the arm base frame, compared with
//! the truth and with what odometry alone would give.

use std::path::Path;

use anyhow::Context;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use recell_core::handeye::hand_eye_least_squares;
use recell_sim::camera::SyntheticCamera;
use recell_vision::chain::locate;
use recell_vision::map::{MapPoseParams, MarkerMap, estimate_map_pose};
use recell_vision::render::RenderOptions;
use recell_vision::{CameraModel, Detector, DetectorParams};
use serde_json::json;

use super::Leg;
use crate::output::Output;

const CAMERA: &str = include_str!("../../../../recell-vision/data/realsense_d435_1280x720.toml");
const TABLE: &str = include_str!("../../../../recell-vision/data/table_markers.toml");
/// The object the arm is sent to (the screw of §5.4.2).
const OBJECT: &str = "bolt-3";

pub fn run(dir: &Path, out: &Output) -> anyhow::Result<Leg> {
    out.status("demo: marker localisation of the arm on the battery");
    let model = CameraModel::from_toml_str(CAMERA).context("bundled camera file")?;
    let map = MarkerMap::from_toml_str(TABLE).context("bundled table map")?;
    // The battery frame in the world; the base is planned 0.6 m in front of
    // the markers, arm base 0.45 m above the floor.
    let world_from_battery = Isometry3::translation(1.3, 0.0, 0.95);
    let planned_world_from_base = Isometry3::translation(0.45, 0.0, 0.45);
    // Navigation error of the base (about 50 mm, §5.1.4) and 2° of heading.
    let nav_error = Isometry3::from_parts(
        Translation3::new(0.035, -0.035, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 2f64.to_radians()),
    );
    let world_from_base = planned_world_from_base * nav_error;
    // RealSense on the robot looking forward (along the base's x), tilted 5° up.
    let look_forward = UnitQuaternion::from_basis_unchecked(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
    let tilt_up = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -5f64.to_radians());
    let base_from_camera = Isometry3::from_parts(Translation3::new(0.08, 0.0, 0.12), tilt_up * look_forward);
    let camera = SyntheticCamera {
        model,
        base_from_camera,
        map: map.clone(),
        world_from_battery,
        options: RenderOptions {
            blur_sigma_px: 0.7,
            noise_sigma: 3.0,
            light_gradient: 0.25,
            seed: 5,
            ..RenderOptions::default()
        },
        margin_cells: 1.5,
    };

    // Hand-eye calibration: the arm presents a marker on its hand in five
    // poses; the camera's marker poses carry 0.5 mm and 0.2° of noise.
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let tcp_from_marker = Isometry3::translation(0.0, 0.0, 0.01);
    let (mut tcp, mut seen) = (Vec::new(), Vec::new());
    for _ in 0..5 {
        let base_from_tcp = recell_core::frames::from_xyz_rpy(
            [rng.random_range(0.45..0.65), rng.random_range(-0.15..0.15), rng.random_range(0.05..0.25)],
            [
                rng.random_range(-0.5..0.5) + std::f64::consts::FRAC_PI_2,
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.4..0.4) - std::f64::consts::FRAC_PI_2,
            ],
        );
        let noise = recell_core::frames::from_xyz_rpy(
            [rng.random_range(-5e-4..5e-4), rng.random_range(-5e-4..5e-4), rng.random_range(-5e-4..5e-4)],
            [rng.random_range(-0.0035..0.0035), rng.random_range(-0.0035..0.0035), rng.random_range(-0.0035..0.0035)],
        );
        tcp.push(base_from_tcp);
        seen.push(base_from_camera.inverse() * base_from_tcp * tcp_from_marker * noise);
    }
    let hand_eye = hand_eye_least_squares(&tcp, &seen)?;
    let hand_eye_error_m = (hand_eye.base_from_camera.translation.vector - base_from_camera.translation.vector).norm();

    // One image from the true base pose → detections → table pose → bolt.
    let image = camera.capture(&world_from_base, 0)?;
    let png = dir.join("vision_table_markers.png");
    image::GrayImage::from_raw(image.width as u32, image.height as u32, image.data.clone())
        .context("image buffer")?
        .save(&png)
        .with_context(|| format!("writing {}", png.display()))?;
    let mut detector = Detector::new(map.dictionary, DetectorParams::default())?;
    let detections = detector.detect(&image);
    let map_pose = estimate_map_pose(&map, &camera.model, &detections, &MapPoseParams::default())?;
    let located = locate(&map, &map_pose, &hand_eye.base_from_camera, OBJECT)?;
    let battery_from_object = map.object(OBJECT).context("bolt in the map")?.battery_from_object;
    let truth = world_from_base.inverse() * world_from_battery * battery_from_object;
    let by_odometry = planned_world_from_base.inverse() * world_from_battery * battery_from_object;
    let vision_error_m = (located.base_from_object.translation.vector - truth.translation.vector).norm();
    let odometry_error_m = (by_odometry.translation.vector - truth.translation.vector).norm();
    let p = located.base_from_object.translation.vector;
    let summary = format!(
        "Vision — {} of {} table markers detected in a rendered 1280x720 frame (ids {:?}, RMS {:.2} px)\n  \
         hand-eye (least squares, 5 presentations): camera position error {:.2} mm\n  \
         {OBJECT} in the arm base: ({:+.4}, {:+.4}, {:+.4}) m, error {:.2} mm (odometry alone: {:.1} mm)\n",
        detections.len(),
        map.markers.len(),
        map_pose.inliers,
        map_pose.rms_px,
        hand_eye_error_m * 1e3,
        p.x,
        p.y,
        p.z,
        vision_error_m * 1e3,
        odometry_error_m * 1e3
    );
    Ok(Leg {
        name: "vision",
        json: json!({
            "detected": detections.iter().map(|d| d.id).collect::<Vec<_>>(),
            "inliers": map_pose.inliers,
            "rms_px": map_pose.rms_px,
            "hand_eye_position_error_m": hand_eye_error_m,
            "object": OBJECT,
            "base_from_object_xyz": [p.x, p.y, p.z],
            "error_m": vision_error_m,
            "odometry_error_m": odometry_error_m,
            "image": png.display().to_string(),
        }),
        summary,
    })
}
