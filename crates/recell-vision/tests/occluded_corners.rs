//! Markers with a corner under an occluder, cropped from rendered frames of
//! `tools/aruco_evalset.py --per-size 100 --clutter 30` (seeds 8 and 9; the
//! source image and crop origin of each are in
//! `tests/data/occluded_corners/truth.json`). A light blob over one corner,
//! a grey blob over another and a dark blob over a third, reaching past the
//! border into the white margin: the edge points near the covered corner
//! follow the blob's outline, so each side's line bends and the corner was
//! reported 5.2–5.9 px off (a false positive) before the bend test of the
//! edge refinement. Beside them, two unoccluded markers of the same frames.

use recell_vision::{Detector, DetectorParams, DictionaryName, GrayImage};
use serde_json::Value;

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/occluded_corners");

fn worst_corner_error(found: &[[f64; 2]; 4], truth: &[[f64; 2]; 4]) -> f64 {
    found.iter().zip(truth).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).fold(0.0, f64::max)
}

#[test]
fn a_marker_with_an_occluded_corner_is_refused_rather_than_reported_pixels_off() {
    let truth: Value = serde_json::from_str(&std::fs::read_to_string(format!("{DIR}/truth.json")).unwrap()).unwrap();
    let mut detector = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).unwrap();
    let (mut occluded, mut clear) = (0, 0);
    for m in truth["markers"].as_array().unwrap() {
        let file = m["file"].as_str().unwrap();
        let img = image::open(format!("{DIR}/{file}")).unwrap().to_luma8();
        let gray = GrayImage::from_raw(img.width() as usize, img.height() as usize, img.into_raw()).unwrap();
        let id = m["id"].as_u64().unwrap() as u32;
        let corners = m["corners"].as_array().unwrap();
        let truth: [[f64; 2]; 4] =
            std::array::from_fn(|k| [corners[k][0].as_f64().unwrap(), corners[k][1].as_f64().unwrap()]);
        let found = detector.detect(&gray);
        if m["occluded"].as_bool().unwrap() {
            occluded += 1;
            // Nothing with a corner off: either refused, or found right.
            for d in &found {
                let err = worst_corner_error(&d.corners, &truth);
                assert!(err < 1.0, "{file}: id {} reported with a corner {err:.2} px off", d.id);
            }
        } else {
            clear += 1;
            let d = found.iter().find(|d| d.id == id).unwrap_or_else(|| panic!("{file}: marker {id} not found"));
            let err = worst_corner_error(&d.corners, &truth);
            assert!(err < 0.3, "{file}: worst corner {err:.3} px off");
        }
    }
    assert_eq!((occluded, clear), (3, 2));
}
