//! Demo leg: marker-based localisation of the arm on the battery (§5.1.4,
//! §5.4.2). The mobile base stops in front of the table with the ~50 mm
//! error of its navigation; the synthetic RealSense on the robot renders the
//! table's markers from the true pose; the detector, the multi-marker pose,
//! the hand-eye calibration (least squares over presentations of a marker on
//! the arm's flange, each rendered and detected) and the chain of eq.
//! 5.2–5.4 give the bolt in the arm base frame, compared with the truth and
//! with what odometry alone would give.

use std::path::Path;

use anyhow::Context;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use recell_core::handeye::hand_eye_least_squares;
use recell_sim::camera::{HeldMarker, SyntheticCamera};
use recell_vision::chain::locate;
use recell_vision::map::{MapPoseParams, MarkerMap, estimate_map_pose};
use recell_vision::pose::{marker_corners, solve_square};
use recell_vision::render::RenderOptions;
use recell_vision::{CameraModel, Detector, DetectorParams};
use serde_json::json;

use super::Leg;
use crate::output::Output;

const CAMERA: &str = recell_vision::bundled::REALSENSE_D435_1280X720_TOML;
const TABLE: &str = recell_vision::bundled::TABLE_MARKERS_TOML;
/// The object the arm is sent to (the screw of §5.4.2).
const OBJECT: &str = "bolt-3";
/// Presentations of the hand's marker for the hand-eye calibration.
const PRESENTATIONS: u64 = 8;
/// The marker on the arm's flange (not one of the table's).
const HAND_MARKER: u32 = 10;

pub fn run(dir: &Path, out: &Output) -> anyhow::Result<Leg> {
    out.status("demo: marker localisation of the arm on the battery");
    let model = CameraModel::from_toml_str(CAMERA).context("bundled camera file")?;
    let map = MarkerMap::from_toml_str(TABLE).context("bundled table map")?;
    // The pack frame in the world; the base is planned 0.6 m in front of
    // the markers, arm base 0.45 m above the floor.
    let world_from_pack = Isometry3::translation(1.3, 0.0, 0.95);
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
        world_from_pack,
        options: RenderOptions {
            blur_sigma_px: 0.7,
            noise_sigma: 3.0,
            light_gradient: 0.25,
            seed: 5,
            ..RenderOptions::default()
        },
        margin_cells: 1.5,
    };

    let mut detector = Detector::new(map.dictionary, DetectorParams::default())?;

    // Hand-eye calibration from pixels (§5.1.4): with the base parked, the
    // arm presents a marker on its flange to the camera in eight poses,
    // 0.2–0.35 m in front of it (the table's markers are 0.49 m away); the
    // synthetic camera renders each presentation (the table's markers
    // behind it), the detector finds the hand's marker and its pose comes
    // from the detected corners. The TCP poses are the arm's (exact).
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let tcp_from_marker = Isometry3::translation(0.0, 0.0, 0.01);
    // Marker facing the camera: z towards −x of the base, printed top up.
    let facing = UnitQuaternion::from_basis_unchecked(&[-Vector3::y(), Vector3::z(), -Vector3::x()]);
    let (mut tcp, mut seen) = (Vec::new(), Vec::new());
    let mut reprojection_px = Vec::new();
    for k in 0..PRESENTATIONS {
        // Poses drawn until the whole marker (with a 20 px margin) is in view,
        // as the presentation planner would choose them.
        let mut base_from_marker;
        let mut draws = 0;
        loop {
            draws += 1;
            anyhow::ensure!(draws <= 1000, "no presentation pose in view of the camera");
            let turn = UnitQuaternion::from_euler_angles(
                rng.random_range(-0.45..0.45),
                rng.random_range(-0.45..0.45),
                rng.random_range(-0.6..0.6),
            );
            base_from_marker = Isometry3::from_parts(
                Translation3::new(
                    rng.random_range(0.3..0.42),
                    rng.random_range(-0.08..0.08),
                    rng.random_range(0.05..0.2),
                ),
                facing * turn,
            );
            let camera_from_marker = base_from_camera.inverse() * base_from_marker;
            let in_view = marker_corners(map.markers[0].side).iter().all(|c| {
                camera.model.project(&(camera_from_marker * c)).is_some_and(|[u, v]| {
                    (20.0..f64::from(camera.model.width) - 20.0).contains(&u)
                        && (20.0..f64::from(camera.model.height) - 20.0).contains(&v)
                })
            });
            if in_view {
                break;
            }
        }
        let held = HeldMarker { id: HAND_MARKER, side: map.markers[0].side, base_from_marker };
        let image = camera.capture_with_held(&world_from_base, std::slice::from_ref(&held), 100 + k)?;
        let Some(det) = detector.detect(&image).into_iter().find(|d| d.id == HAND_MARKER) else { continue };
        let pose = solve_square(&camera.model, &det.corners, held.side)?;
        reprojection_px.push(pose.best.reprojection_error_px);
        tcp.push(base_from_marker * tcp_from_marker.inverse());
        seen.push(pose.best.camera_from_marker);
    }
    let hand_eye = hand_eye_least_squares(&tcp, &seen)
        .with_context(|| format!("hand-eye from {} detected presentations of {PRESENTATIONS}", tcp.len()))?;
    let hand_eye_error_m = (hand_eye.base_from_camera.translation.vector - base_from_camera.translation.vector).norm();
    let hand_eye_error_rad = hand_eye.base_from_camera.rotation.angle_to(&base_from_camera.rotation);

    // One image from the true base pose → detections → table pose → bolt.
    let image = camera.capture(&world_from_base, 0)?;
    let png = dir.join("vision_table_markers.png");
    image::GrayImage::from_raw(image.width as u32, image.height as u32, image.data.clone())
        .context("image buffer")?
        .save(&png)
        .with_context(|| format!("writing {}", png.display()))?;
    let detections = detector.detect(&image);
    let map_pose = estimate_map_pose(&map, &camera.model, &detections, &MapPoseParams::default())?;
    let located = locate(&map, &map_pose, &hand_eye.base_from_camera, OBJECT)?;
    let pack_from_object = map.object(OBJECT).context("bolt in the map")?.pack_from_object;
    let truth = world_from_base.inverse() * world_from_pack * pack_from_object;
    let by_odometry = planned_world_from_base.inverse() * world_from_pack * pack_from_object;
    let vision_error_m = (located.base_from_object.translation.vector - truth.translation.vector).norm();
    let odometry_error_m = (by_odometry.translation.vector - truth.translation.vector).norm();
    let p = located.base_from_object.translation.vector;
    let summary = format!(
        "Vision — {} of {} table markers detected in a rendered 1280x720 frame (ids {:?}, RMS {:.2} px)\n  \
         hand-eye from pixels (least squares, {} of {PRESENTATIONS} presentations detected, \
         marker reprojection {:.2} px max): camera error {:.2} mm, {:.2}°\n  \
         {OBJECT} in the arm base: ({:+.4}, {:+.4}, {:+.4}) m, error {:.2} mm (odometry alone: {:.1} mm)\n",
        detections.len(),
        map.markers.len(),
        map_pose.inliers,
        map_pose.rms_px,
        tcp.len(),
        reprojection_px.iter().copied().fold(0.0, f64::max),
        hand_eye_error_m * 1e3,
        hand_eye_error_rad.to_degrees(),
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
            "hand_eye_presentations": PRESENTATIONS,
            "hand_eye_presentations_detected": tcp.len(),
            "hand_eye_position_error_m": hand_eye_error_m,
            "hand_eye_rotation_error_rad": hand_eye_error_rad,
            "object": OBJECT,
            "base_from_object_xyz": [p.x, p.y, p.z],
            "error_m": vision_error_m,
            "odometry_error_m": odometry_error_m,
            "image": png.display().to_string(),
        }),
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_leg_calibrates_from_rendered_presentations_and_localises_the_bolt() {
        let dir = std::env::temp_dir().join(format!("recell-demo-vision-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let leg = run(&dir, &Output::new(true)).unwrap();
        let j = &leg.json;
        assert_eq!(j["detected"], json!([0, 1, 2, 3]), "all four table markers");
        assert_eq!(j["hand_eye_presentations_detected"], json!(PRESENTATIONS), "every presentation detected");
        // From pixels the hand-eye is good to a millimetre and a tenth of a degree …
        assert!(j["hand_eye_position_error_m"].as_f64().unwrap() < 1e-3, "{j}");
        assert!(j["hand_eye_rotation_error_rad"].as_f64().unwrap() < 0.1f64.to_radians(), "{j}");
        // … and the bolt to 2 mm, against 40 mm by odometry.
        assert!(j["error_m"].as_f64().unwrap() < 2e-3, "{j}");
        assert!(j["odometry_error_m"].as_f64().unwrap() > 0.03, "{j}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
