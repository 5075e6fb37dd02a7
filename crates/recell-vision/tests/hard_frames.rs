//! A small generated set of hard frames: markers whose black border a thin
//! bar (a cable, a finger's edge; dark or light) crosses, four of the six
//! also smeared by motion blur of 3–5 px. The polygon of such a marker's
//! outline is not a quadrilateral; the convex-hull fallback
//! (`DetectorParams::hull_fallback`) recovers them with the right ids and
//! sub-pixel corners, and without it none is found.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use recell_vision::render::{RenderOptions, SceneMarker, add_noise, gaussian_blur, projected_corners, render_scene};
use recell_vision::{CameraModel, Detector, DetectorParams, DictionaryName, GrayImage};

/// What makes a frame hard: a bar across its border and motion blur.
#[derive(Debug, Clone, Copy)]
struct Hardness {
    /// The border side the bar crosses (0 = top, clockwise).
    side: usize,
    /// The bar's grey level.
    grey: f64,
    /// Length (px) of the straight motion blur.
    motion_px: f64,
    /// Direction of the motion (rad).
    motion_angle: f64,
}

/// Averages the image along a straight line of `length_px` (camera motion
/// during the exposure).
fn motion_blur(img: &GrayImage, length_px: f64, angle: f64) -> GrayImage {
    let steps = (length_px * 2.0).ceil() as usize + 1;
    let (dx, dy) = (angle.cos(), angle.sin());
    let mut out = img.clone();
    for y in 0..img.height {
        for x in 0..img.width {
            let mut sum = 0.0;
            for k in 0..steps {
                let t = -0.5 * length_px + length_px * k as f64 / (steps - 1) as f64;
                sum += img.sample(x as f64 + t * dx, y as f64 + t * dy);
            }
            out.data[y * img.width + x] = (sum / steps as f64).round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

/// Paints a bar of `width` px from `a` to `b` (4 × 4 sub-samples per pixel).
fn draw_bar(img: &mut GrayImage, a: [f64; 2], b: [f64; 2], width: f64, grey: f64) {
    let (ux, uy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = ux * ux + uy * uy;
    for y in 0..img.height {
        for x in 0..img.width {
            let mut covered = 0usize;
            for s in 0..16 {
                let px = x as f64 - 0.375 + 0.25 * (s % 4) as f64;
                let py = y as f64 - 0.375 + 0.25 * (s / 4) as f64;
                let t = (((px - a[0]) * ux + (py - a[1]) * uy) / len2).clamp(0.0, 1.0);
                let (qx, qy) = (a[0] + t * ux - px, a[1] + t * uy - py);
                covered += usize::from(qx * qx + qy * qy <= 0.25 * width * width);
            }
            if covered > 0 {
                let f = covered as f64 / 16.0;
                let v = &mut img.data[y * img.width + x];
                *v = (f64::from(*v) * (1.0 - f) + grey * f).round() as u8;
            }
        }
    }
}

/// One frame with the marker `distance_m` away: its marker id, true corners and image.
fn frame(index: usize, distance_m: f64, hardness: Hardness) -> (u32, [[f64; 2]; 4], GrayImage) {
    let cam = CameraModel::ideal(640, 480, 69f64.to_radians());
    let dict = DictionaryName::Dict6x6_100.dictionary();
    let id = 7 + 11 * index as u32;
    let tilt = 0.15 + 0.1 * index as f64;
    let marker = SceneMarker {
        id,
        side: 0.067,
        camera_from_marker: Isometry3::from_parts(
            Translation3::new(0.03 * index as f64 - 0.05, 0.02, distance_m),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI + tilt)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3 + 0.4 * index as f64),
        ),
        margin_cells: 2.0,
    };
    let options = RenderOptions { blur_sigma_px: 0.6, ..RenderOptions::default() };
    let mut img = render_scene(&cam, dict, std::slice::from_ref(&marker), &options).expect("renders");
    let truth = projected_corners(&cam, &marker).expect("in front of the camera");
    // A bar from a cell outside the border (inside the two-cell paper
    // margin) to 1.2 cells inside it, 0.6 of a cell wide, at 40 % of the side.
    let (a, b) = (truth[hardness.side], truth[(hardness.side + 1) % 4]);
    let centre = [truth.iter().map(|p| p[0]).sum::<f64>() / 4.0, truth.iter().map(|p| p[1]).sum::<f64>() / 4.0];
    let on = [a[0] + 0.4 * (b[0] - a[0]), a[1] + 0.4 * (b[1] - a[1])];
    let cell = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt() / 8.0;
    let (ix, iy) = (centre[0] - on[0], centre[1] - on[1]);
    let n = (ix * ix + iy * iy).sqrt();
    let (ix, iy) = (ix / n, iy / n);
    let start = [on[0] - cell * ix, on[1] - cell * iy];
    let end = [on[0] + 1.2 * cell * ix, on[1] + 1.2 * cell * iy];
    draw_bar(&mut img, start, end, 0.6 * cell, hardness.grey);
    gaussian_blur(&mut img, 0.5);
    if hardness.motion_px > 0.0 {
        img = motion_blur(&img, hardness.motion_px, hardness.motion_angle);
    }
    add_noise(&mut img, 2.0, 40 + index as u64);
    (id, truth, img)
}

fn hard_set() -> Vec<(u32, [[f64; 2]; 4], GrayImage)> {
    let bar = |side, grey, motion_px, motion_angle| Hardness { side, grey, motion_px, motion_angle };
    let cases = [
        (0.6, bar(0, 30.0, 0.0, 0.0)),
        (0.65, bar(1, 40.0, 3.0, 0.4)),
        (0.7, bar(2, 230.0, 4.0, 1.7)),
        (0.75, bar(3, 220.0, 0.0, 0.0)),
        (0.8, bar(1, 20.0, 5.0, 2.6)),
        (0.85, bar(3, 60.0, 4.0, 1.0)),
    ];
    cases.iter().enumerate().map(|(i, &(z, h))| frame(i, z, h)).collect()
}

/// Largest corner distance (px) of the detection of `id`, if detected.
fn corner_error(detector: &mut Detector, id: u32, truth: &[[f64; 2]; 4], img: &GrayImage) -> Option<f64> {
    let found = detector.detect(img);
    assert!(found.iter().all(|d| d.id == id), "only the marker itself: {found:?}");
    found.iter().find(|d| d.id == id).map(|d| {
        d.corners
            .iter()
            .zip(truth)
            .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
            .fold(0.0, f64::max)
    })
}

#[test]
fn markers_with_a_crossed_border_and_motion_blur_are_found_with_sub_pixel_corners() {
    let mut detector = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).unwrap();
    for (i, (id, truth, img)) in hard_set().iter().enumerate() {
        let err = corner_error(&mut detector, *id, truth, img);
        // Sharp frames within 0.1 px; motion blur moves the edges' half-level
        // crossings by up to about half a pixel on these small markers.
        let bound = if i == 0 || i == 3 { 0.1 } else { 0.75 };
        assert!(err.is_some_and(|e| e < bound), "frame {i} (marker {id}): corner error {err:?}");
    }
}

#[test]
fn without_the_hull_fallback_no_hard_frame_is_found() {
    let params = DetectorParams { hull_fallback: false, merged_outlines: false, ..DetectorParams::default() };
    let mut detector = Detector::new(DictionaryName::Dict6x6_100, params).unwrap();
    for (i, (id, truth, img)) in hard_set().iter().enumerate() {
        assert!(corner_error(&mut detector, *id, truth, img).is_none(), "frame {i} found without the fallback");
    }
}

/// A marker on paper with a one-cell margin before a darker background,
/// and a dark bar from half a cell past the paper's edge to 1.2 cells inside
/// the border: the adaptive threshold leaves a dark rim around the paper,
/// and the bar joins the marker's border to it, so the marker is no dark
/// component of its own.
fn merged_frame(index: usize) -> (u32, [[f64; 2]; 4], GrayImage) {
    let cam = CameraModel::ideal(640, 480, 69f64.to_radians());
    let dict = DictionaryName::Dict6x6_100.dictionary();
    let id = 3 + 13 * index as u32;
    let marker = SceneMarker {
        id,
        side: 0.067,
        camera_from_marker: Isometry3::from_parts(
            Translation3::new(0.02 * index as f64 - 0.03, -0.01, 0.55 + 0.1 * index as f64),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI + 0.2 + 0.1 * index as f64)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5 + 0.7 * index as f64),
        ),
        margin_cells: 1.0,
    };
    let options = RenderOptions { background: 95, blur_sigma_px: 0.6, ..RenderOptions::default() };
    let mut img = render_scene(&cam, dict, std::slice::from_ref(&marker), &options).expect("renders");
    let truth = projected_corners(&cam, &marker).expect("in front of the camera");
    let side = index % 4;
    let (a, b) = (truth[side], truth[(side + 1) % 4]);
    let centre = [truth.iter().map(|p| p[0]).sum::<f64>() / 4.0, truth.iter().map(|p| p[1]).sum::<f64>() / 4.0];
    let on = [a[0] + 0.55 * (b[0] - a[0]), a[1] + 0.55 * (b[1] - a[1])];
    let cell = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt() / 8.0;
    let (ix, iy) = (centre[0] - on[0], centre[1] - on[1]);
    let n = (ix * ix + iy * iy).sqrt();
    let (ix, iy) = (ix / n, iy / n);
    draw_bar(
        &mut img,
        [on[0] - 1.5 * cell * ix, on[1] - 1.5 * cell * iy],
        [on[0] + 1.2 * cell * ix, on[1] + 1.2 * cell * iy],
        0.6 * cell,
        25.0,
    );
    gaussian_blur(&mut img, 0.5);
    add_noise(&mut img, 2.0, 70 + index as u64);
    (id, truth, img)
}

#[test]
fn a_marker_whose_border_an_occluder_joins_to_the_dark_rim_is_found_from_the_merged_outline() {
    let holes = DetectorParams { hole_borders: true, ..DetectorParams::default() };
    let mut with = Detector::new(DictionaryName::Dict6x6_100, holes).unwrap();
    let params = DetectorParams { merged_outlines: false, ..DetectorParams::default() };
    let mut without = Detector::new(DictionaryName::Dict6x6_100, params).unwrap();
    for i in 0..4 {
        let (id, truth, img) = merged_frame(i);
        assert!(corner_error(&mut without, id, &truth, &img).is_none(), "frame {i} found without merged outlines");
        let err = corner_error(&mut with, id, &truth, &img);
        assert!(err.is_some_and(|e| e < 0.15), "frame {i} (marker {id}): corner error {err:?}");
    }
}

#[test]
fn markers_smeared_by_six_to_eight_pixels_of_motion_blur_are_found_with_sub_pixel_corners() {
    let cam = CameraModel::ideal(640, 480, 69f64.to_radians());
    let dict = DictionaryName::Dict6x6_100.dictionary();
    let mut detector = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).unwrap();
    for (i, (distance_m, motion_px, angle)) in
        [(0.5, 6.0, 0.3), (0.55, 7.0, 1.2), (0.6, 8.0, 2.2)].into_iter().enumerate()
    {
        let marker = SceneMarker {
            id: 21 + i as u32,
            side: 0.067,
            camera_from_marker: Isometry3::from_parts(
                Translation3::new(0.01, -0.02, distance_m),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI + 0.3)
                    * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.2 + 0.5 * i as f64),
            ),
            margin_cells: 1.0,
        };
        let options = RenderOptions { background: 120, blur_sigma_px: 0.6, ..RenderOptions::default() };
        let img = render_scene(&cam, dict, std::slice::from_ref(&marker), &options).expect("renders");
        let mut img = motion_blur(&img, motion_px, angle);
        add_noise(&mut img, 3.0, 90 + i as u64);
        let truth = projected_corners(&cam, &marker).expect("in front of the camera");
        let err = corner_error(&mut detector, marker.id, &truth, &img);
        assert!(err.is_some_and(|e| e < 0.75), "{motion_px} px of motion blur: corner error {err:?}");
    }
}
