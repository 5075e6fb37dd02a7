//! Detection on a few images rendered with OpenCV (`tools/aruco_evalset.py`:
//! markers drawn by `cv2.aruco.generateImageMarker`, warped by
//! `cv2.warpPerspective`, exact ground-truth corners), committed as JPEG in
//! `tests/data/opencv/` so that CI needs neither Python nor OpenCV.

use recell_vision::pose::solve_square;
use recell_vision::{CameraModel, Detector, DetectorParams, DictionaryName, GrayImage};
use serde_json::Value;

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/opencv");

#[test]
fn opencv_rendered_markers_are_found_with_sub_pixel_corners_and_clutter_gives_nothing() {
    let gt: Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{DIR}/ground_truth.json")).unwrap()).unwrap();
    let camera =
        CameraModel::from_toml_str(&std::fs::read_to_string(format!("{DIR}/camera_1280x720.toml")).unwrap()).unwrap();
    let mut detector = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).unwrap();
    let mut checked = 0;
    for record in gt["images"].as_array().unwrap() {
        let name = record["image"].as_str().unwrap();
        let img = image::open(format!("{DIR}/{name}")).unwrap().to_luma8();
        let gray = GrayImage::from_raw(img.width() as usize, img.height() as usize, img.into_raw()).unwrap();
        let found = detector.detect(&gray);
        let markers = record["markers"].as_array().unwrap();
        for m in markers.iter().filter(|m| !m["occluded"].as_bool().unwrap()) {
            let id = m["id"].as_u64().unwrap() as u32;
            let d = found.iter().find(|d| d.id == id).unwrap_or_else(|| panic!("{name}: marker {id} not found"));
            let truth: Vec<[f64; 2]> = m["corners"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| [c[0].as_f64().unwrap(), c[1].as_f64().unwrap()])
                .collect();
            let err = d
                .corners
                .iter()
                .zip(&truth)
                .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
                .fold(0.0, f64::max);
            assert!(err < 0.5, "{name}: marker {id} corner error {err:.3} px");
            // Pose against the rendering pose.
            let pose = solve_square(&camera, &d.corners, 0.067).unwrap();
            let t = pose.best.camera_from_marker.translation.vector;
            let tvec: Vec<f64> = m["tvec"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            let dt = ((t.x - tvec[0]).powi(2) + (t.y - tvec[1]).powi(2) + (t.z - tvec[2]).powi(2)).sqrt();
            assert!(dt < 0.01 * tvec[2], "{name}: marker {id} translation error {dt:.4} m");
            checked += 1;
        }
        // Nothing that is not a marker of the image.
        for d in &found {
            assert!(
                markers.iter().any(|m| m["id"].as_u64() == Some(u64::from(d.id))),
                "{name}: false positive {}",
                d.id
            );
        }
    }
    assert!(checked >= 6, "only {checked} markers checked");
}
