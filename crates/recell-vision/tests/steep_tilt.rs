//! Small, steeply tilted markers whose cells are 1–2 px across the tilt.
//!
//! The poses are those of markers in sets made by
//! `tools/aruco_evalset.py --per-size 100 --clutter 30 --seed S` (the seed
//! and frame named per case) that the detector missed before its edge reach
//! followed the cells across each side, before thin outlines were retried
//! with a finer polygon tolerance, and before narrow cells were searched a
//! whole reach further out. Each is rendered here again alone, on a plain
//! background with the frame's blur and noise σ 2, in a 320×240 window of
//! the set's camera (69° horizontal field of view, 1280×720 or 1920×1080).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use recell_vision::render::{RenderOptions, SceneMarker, add_noise, projected_corners, render_scene};
use recell_vision::{CameraModel, Detector, DetectorParams, DictionaryName};

/// One marker of an evaluation-set frame (OpenCV's rvec/tvec of the marker).
struct Case {
    seed: u32,
    frame: &'static str,
    id: u32,
    blur_sigma_px: f64,
    rvec: [f64; 3],
    tvec: [f64; 3],
}

const CASES: [Case; 17] = [
    Case {
        seed: 7,
        frame: "1920x1080/0070",
        id: 1,
        blur_sigma_px: 0.62,
        rvec: [-0.779174, -2.113146, -0.78583],
        tvec: [-1.590225, -0.119393, 2.416894],
    },
    Case {
        seed: 8,
        frame: "1280x720/0026",
        id: 35,
        blur_sigma_px: 1.5,
        rvec: [-2.277931, 1.248285, 0.937045],
        tvec: [0.380306, 0.413182, 2.385598],
    },
    Case {
        seed: 8,
        frame: "1920x1080/0079",
        id: 2,
        blur_sigma_px: 0.07,
        rvec: [2.114902, 0.623284, -0.54847],
        tvec: [-1.194521, -0.392695, 2.111285],
    },
    Case {
        seed: 10,
        frame: "1280x720/0031",
        id: 18,
        blur_sigma_px: 1.27,
        rvec: [-0.513197, 2.348366, -0.228586],
        tvec: [0.570608, 0.485249, 2.191864],
    },
    Case {
        seed: 10,
        frame: "1280x720/0064",
        id: 99,
        blur_sigma_px: 0.29,
        rvec: [0.618974, 2.18234, 0.335614],
        tvec: [0.643318, -0.164134, 1.15422],
    },
    Case {
        seed: 10,
        frame: "1280x720/0092",
        id: 48,
        blur_sigma_px: 0.63,
        rvec: [-1.560191, -1.690831, 0.555377],
        tvec: [-0.566726, -0.126406, 1.148926],
    },
    Case {
        seed: 11,
        frame: "1280x720/0082",
        id: 3,
        blur_sigma_px: 1.34,
        rvec: [-0.683491, 2.065472, -0.105822],
        tvec: [-0.310733, 0.688123, 2.389108],
    },
    Case {
        seed: 12,
        frame: "1280x720/0031",
        id: 24,
        blur_sigma_px: 1.28,
        rvec: [1.099787, 1.967528, -0.932116],
        tvec: [0.102688, -0.306998, 0.898272],
    },
    Case {
        seed: 12,
        frame: "1280x720/0039",
        id: 94,
        blur_sigma_px: 1.22,
        rvec: [2.434632, -0.179284, 0.502482],
        tvec: [-1.333865, -0.854313, 2.435317],
    },
    Case {
        seed: 12,
        frame: "1280x720/0048",
        id: 97,
        blur_sigma_px: 0.16,
        rvec: [1.182545, -1.852032, -0.265185],
        tvec: [-0.571296, -0.220856, 1.279523],
    },
    Case {
        seed: 12,
        frame: "1920x1080/0075",
        id: 98,
        blur_sigma_px: 1.28,
        rvec: [-2.239858, 0.322619, 0.110292],
        tvec: [0.786636, 0.673457, 1.885808],
    },
    Case {
        seed: 101,
        frame: "1920x1080/0034",
        id: 73,
        blur_sigma_px: 0.17,
        rvec: [-0.997839, -1.905449, -0.147318],
        tvec: [-1.138761, -0.103073, 2.175223],
    },
    Case {
        seed: 102,
        frame: "1280x720/0093",
        id: 26,
        blur_sigma_px: 0.79,
        rvec: [2.40455, -0.18742, -1.236494],
        tvec: [-0.24968, -0.100646, 0.524202],
    },
    Case {
        seed: 103,
        frame: "1280x720/0081",
        id: 78,
        blur_sigma_px: 0.59,
        rvec: [0.672298, 2.220537, -0.600698],
        tvec: [0.405339, -0.213395, 0.657063],
    },
    Case {
        seed: 103,
        frame: "1920x1080/0010",
        id: 18,
        blur_sigma_px: 0.41,
        rvec: [2.678265, -0.506383, -1.275766],
        tvec: [-0.804925, 0.127492, 1.191432],
    },
    Case {
        seed: 103,
        frame: "1920x1080/0031",
        id: 93,
        blur_sigma_px: 0.16,
        rvec: [0.044562, 2.202813, 0.774227],
        tvec: [1.395562, -0.463369, 2.183399],
    },
    Case {
        seed: 104,
        frame: "1280x720/0032",
        id: 73,
        blur_sigma_px: 0.58,
        rvec: [1.631384, -1.41897, -0.24544],
        tvec: [-0.395579, -0.228834, 0.905843],
    },
];

/// The narrowest cell across a side (px): the quadrilateral's height over
/// each side over the 8 cells, the least of the four.
fn narrowest_cell(q: &[[f64; 2]; 4]) -> f64 {
    (0..4)
        .map(|k| {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let depth = |p: [f64; 2]| ((p[0] - a[0]) * (b[1] - a[1]) - (p[1] - a[1]) * (b[0] - a[0])).abs() / len;
            0.5 * (depth(q[(k + 2) % 4]) + depth(q[(k + 3) % 4])) / 8.0
        })
        .fold(f64::INFINITY, f64::min)
}

/// The case's marker in a 320×240 window of its frame around the marker:
/// the camera with the principal point moved, the marker and its true corners.
fn scene(case: &Case) -> (CameraModel, SceneMarker, [[f64; 2]; 4]) {
    let width = if case.frame.starts_with("1920") { 1920 } else { 1280 };
    let full = CameraModel::ideal(width, width * 9 / 16, 69f64.to_radians());
    let rotation = UnitQuaternion::from_scaled_axis(Vector3::from(case.rvec));
    let marker = SceneMarker {
        id: case.id,
        side: 0.067,
        camera_from_marker: Isometry3::from_parts(Translation3::from(Vector3::from(case.tvec)), rotation),
        margin_cells: 1.0,
    };
    let centre = projected_corners(&full, &marker).expect("in front");
    let u = centre.iter().map(|p| p[0]).sum::<f64>() / 4.0;
    let v = centre.iter().map(|p| p[1]).sum::<f64>() / 4.0;
    let window = CameraModel {
        width: 320,
        height: 240,
        cx: full.cx - (u.round() - 160.0),
        cy: full.cy - (v.round() - 120.0),
        ..full
    };
    let truth = projected_corners(&window, &marker).expect("in front");
    (window, marker, truth)
}

/// The detector before these changes found 5 of the 17 (corners within
/// 0.41 px); now 13, with the worst corner of each within 1.5 px (median
/// 0.26 px). The ones still missed have cells of 0.9–2 px across under a
/// blur of up to σ 1.3 px.
#[test]
fn small_steeply_tilted_markers_with_one_to_two_pixel_cells_are_found_with_their_ids() {
    let dict = DictionaryName::Dict6x6_100.dictionary();
    let mut detector = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).expect("detector");
    let mut worst = Vec::new();
    for (i, case) in CASES.iter().enumerate() {
        let (camera, marker, truth) = scene(case);
        assert!(
            narrowest_cell(&truth) < 2.2,
            "seed {} {}: cells of {:.2} px",
            case.seed,
            case.frame,
            narrowest_cell(&truth)
        );
        let options = RenderOptions { blur_sigma_px: case.blur_sigma_px, ..RenderOptions::default() };
        let mut img = render_scene(&camera, dict, std::slice::from_ref(&marker), &options).expect("renders");
        add_noise(&mut img, 2.0, 100 + i as u64);
        let found = detector.detect(&img);
        assert!(found.iter().all(|d| d.id == case.id), "seed {} {}: {found:?}", case.seed, case.frame);
        if let Some(d) = found.first() {
            let err = (0..4)
                .map(|k| (d.corners[k][0] - truth[k][0]).hypot(d.corners[k][1] - truth[k][1]))
                .fold(0.0, f64::max);
            assert!(err < 2.0, "seed {} {} id {}: a corner {err:.2} px off", case.seed, case.frame, case.id);
            worst.push(err);
        }
    }
    assert!(worst.len() >= 12, "found {} of {}", worst.len(), CASES.len());
    worst.sort_by(f64::total_cmp);
    assert!(worst[worst.len() / 2] < 0.5, "median worst corner {:.3} px", worst[worst.len() / 2]);
}
