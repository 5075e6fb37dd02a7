//! Regression: the frame the `vision` leg of `recell demo` renders (the
//! bundled RealSense and table map, the base 50 mm and 2° off its planned
//! pose). Two of its four markers are seen almost frontally, slightly
//! rotated, about 125 px wide; the component's first pixel then lies in the
//! middle of the top edge, and the polygon approximation used to keep it as a
//! fifth vertex, so only markers 0 and 3 were found.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use recell_vision::map::{MapPoseParams, MarkerMap, estimate_map_pose};
use recell_vision::render::{RenderOptions, SceneMarker, projected_corners, render_scene};
use recell_vision::{CameraModel, Detector, DetectorParams};

const CAMERA: &str = include_str!("../data/realsense_d435_1280x720.toml");
const TABLE: &str = include_str!("../data/table_markers.toml");

/// The demo's geometry: `(camera_from_pack, markers)`.
fn demo_scene(map: &MarkerMap) -> (Isometry3<f64>, Vec<SceneMarker>) {
    let world_from_pack = Isometry3::translation(1.3, 0.0, 0.95);
    let nav_error = Isometry3::from_parts(
        Translation3::new(0.035, -0.035, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 2f64.to_radians()),
    );
    let world_from_base = Isometry3::translation(0.45, 0.0, 0.45) * nav_error;
    let look_forward = UnitQuaternion::from_basis_unchecked(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
    let tilt_up = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -5f64.to_radians());
    let base_from_camera = Isometry3::from_parts(Translation3::new(0.08, 0.0, 0.12), tilt_up * look_forward);
    let camera_from_pack = (world_from_base * base_from_camera).inverse() * world_from_pack;
    let markers = map.scene_markers(&camera_from_pack, 1.5).collect();
    (camera_from_pack, markers)
}

#[test]
fn all_four_table_markers_of_the_demo_frame_are_detected() {
    let model = CameraModel::from_toml_str(CAMERA).unwrap();
    let map = MarkerMap::from_toml_str(TABLE).unwrap();
    let (camera_from_pack, markers) = demo_scene(&map);
    let options = RenderOptions {
        blur_sigma_px: 0.7,
        noise_sigma: 3.0,
        light_gradient: 0.25,
        seed: 5,
        ..RenderOptions::default()
    };
    let image = render_scene(&model, map.dictionary.dictionary(), &markers, &options).unwrap();
    let mut detector = Detector::new(map.dictionary, DetectorParams::default()).unwrap();
    let found = detector.detect(&image);
    assert_eq!(found.iter().map(|d| d.id).collect::<Vec<_>>(), vec![0, 1, 2, 3], "{:?}", detector.stats);
    for (det, marker) in found.iter().zip(&markers) {
        let truth = projected_corners(&model, marker).unwrap();
        // The frontal ones really are ~125 px wide (the case that failed).
        let width = truth[1][0] - truth[0][0];
        assert!((100.0..200.0).contains(&width), "marker {} is {width:.0} px wide", det.id);
        for (c, t) in det.corners.iter().zip(&truth) {
            let err = ((c[0] - t[0]).powi(2) + (c[1] - t[1]).powi(2)).sqrt();
            assert!(err < 0.3, "marker {} corner off by {err:.2} px", det.id);
        }
    }
    let pose = estimate_map_pose(&map, &model, &found, &MapPoseParams::default()).unwrap();
    assert_eq!(pose.inliers.len(), 4);
    let error = (pose.camera_from_pack.translation.vector - camera_from_pack.translation.vector).norm();
    assert!(error < 0.003, "table position off by {:.1} mm", error * 1e3);
}
