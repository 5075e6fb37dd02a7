//! Render-and-detect round trips on images the crate renders itself.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use recell_vision::detect::Detection;
use recell_vision::dictionary::Dictionary;
use recell_vision::map::{MapPoseParams, MarkerMap, estimate_map_pose};
use recell_vision::pose::solve_square;
use recell_vision::render::{RenderOptions, SceneMarker, projected_corners, render_scene};
use recell_vision::{CameraModel, Detector, DetectorParams, DictionaryName, GrayImage};
use std::f64::consts::{FRAC_PI_2, PI};

fn camera() -> CameraModel {
    CameraModel::ideal(1280, 720, 69f64.to_radians())
}

/// A marker facing the camera at `distance`, tilted by `tilt` about its x
/// axis and turned by `spin` about its normal.
fn facing(distance: f64, offset: [f64; 2], tilt: f64, spin: f64) -> Isometry3<f64> {
    let face_camera = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
    Isometry3::from_parts(
        Translation3::new(offset[0], offset[1], distance),
        face_camera
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin),
    )
}

fn render(cam: &CameraModel, dict: &Dictionary, markers: &[SceneMarker], options: &RenderOptions) -> GrayImage {
    render_scene(cam, dict, markers, options).unwrap()
}

fn max_corner_error(det: &Detection, truth: &[[f64; 2]; 4]) -> f64 {
    det.corners
        .iter()
        .zip(truth)
        .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
        .fold(0.0, f64::max)
}

#[test]
fn every_dictionary_round_trips_with_sub_pixel_corners() {
    let cam = camera();
    for name in DictionaryName::ALL {
        let dict = name.dictionary();
        let ids = [0, dict.len() as u32 / 2, dict.len() as u32 - 1];
        let markers: Vec<SceneMarker> = ids
            .iter()
            .enumerate()
            .map(|(i, &id)| SceneMarker {
                id,
                side: 0.08,
                camera_from_marker: facing(
                    0.7 + 0.1 * i as f64,
                    [-0.25 + 0.25 * i as f64, 0.0],
                    0.3 * (i as f64 - 1.0),
                    0.4 * i as f64,
                ),
                margin_cells: 1.5,
            })
            .collect();
        let options = RenderOptions { blur_sigma_px: 0.6, noise_sigma: 2.0, ..RenderOptions::default() };
        let img = render(&cam, dict, &markers, &options);
        let mut det = Detector::new(name, DetectorParams::default()).unwrap();
        let found = det.detect(&img);
        let mut got: Vec<u32> = found.iter().map(|d| d.id).collect();
        got.sort_unstable();
        let mut want = ids.to_vec();
        want.sort_unstable();
        assert_eq!(got, want, "{name}");
        for m in &markers {
            let d = found.iter().find(|d| d.id == m.id).unwrap();
            // A rotationally symmetric code (ARUCO_ORIGINAL has some) leaves
            // the corner order open up to its symmetry.
            let truth = projected_corners(&cam, m).unwrap();
            let code = dict.code(m.id).unwrap();
            let mut rotated = code;
            let mut err = f64::INFINITY;
            for k in 0..4 {
                if rotated == code {
                    let shifted = [truth[k], truth[(k + 1) % 4], truth[(k + 2) % 4], truth[(k + 3) % 4]];
                    err = err.min(max_corner_error(d, &shifted));
                }
                rotated = recell_vision::dictionary::rotate_code(rotated, dict.marker_size);
            }
            assert!(err < 0.35, "{name} id {}: corner error {err:.3} px", m.id);
        }
    }
}

#[test]
fn rotations_give_the_right_id_and_corner_order() {
    let cam = camera();
    let dict = DictionaryName::Dict6x6_100.dictionary();
    for quarter in 0..4 {
        let m = SceneMarker {
            id: 7,
            side: 0.067,
            camera_from_marker: facing(0.6, [0.02, -0.01], 0.2, quarter as f64 * FRAC_PI_2),
            margin_cells: 1.5,
        };
        let img = render(&cam, dict, std::slice::from_ref(&m), &RenderOptions::default());
        let found = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).unwrap().detect(&img);
        assert_eq!(found.len(), 1, "rotation {quarter}");
        assert_eq!(found[0].id, 7);
        let truth = projected_corners(&cam, &m).unwrap();
        assert!(max_corner_error(&found[0], &truth) < 0.3, "rotation {quarter}: {:?} vs {:?}", found[0].corners, truth);
    }
}

/// Flips `count` inner bits of marker `id` so that the result is not within
/// `limit` bits of any other marker either.
fn corrupted(dict: &Dictionary, id: u32, count: u32, limit: u32) -> Dictionary {
    let n = dict.marker_size * dict.marker_size;
    let code = dict.code(id).unwrap();
    for offset in 0..n {
        let mut c = code;
        for k in 0..count as usize {
            c ^= 1 << ((offset + 5 * k) % n);
        }
        let nearest_other = dict.codes.iter().enumerate().filter(|(i, _)| *i as u32 != id).map(|(_, &o)| {
            let mut best = u32::MAX;
            let mut r = c;
            for _ in 0..4 {
                best = best.min((r ^ o).count_ones());
                r = recell_vision::dictionary::rotate_code(r, dict.marker_size);
            }
            best
        });
        if (c ^ code).count_ones() == count && nearest_other.min().unwrap_or(u32::MAX) > limit {
            let mut out = dict.clone();
            out.codes[id as usize] = c;
            return out;
        }
    }
    panic!("no suitable bit pattern");
}

#[test]
fn bit_errors_up_to_the_limit_are_corrected_and_beyond_it_rejected() {
    let cam = camera();
    let name = DictionaryName::Dict6x6_100;
    let dict = name.dictionary();
    let m =
        SceneMarker { id: 23, side: 0.067, camera_from_marker: facing(0.5, [0.0, 0.0], 0.1, 0.3), margin_cells: 1.5 };
    for rate in [0.6, 1.0] {
        let params = DetectorParams { error_correction_rate: rate, ..DetectorParams::default() };
        let limit = (f64::from(dict.max_correction_bits) * rate).floor() as u32;
        for flips in 0..=limit + 1 {
            let bad = corrupted(dict, m.id, flips, limit);
            let img = render(&cam, &bad, std::slice::from_ref(&m), &RenderOptions::default());
            let found = Detector::new(name, params.clone()).unwrap().detect(&img);
            if flips <= limit {
                assert_eq!(found.len(), 1, "rate {rate}, {flips} flips");
                assert_eq!((found[0].id, found[0].bit_errors), (m.id, flips));
            } else {
                assert!(found.is_empty(), "rate {rate}: {flips} flips must be rejected, got {found:?}");
            }
        }
    }
}

#[test]
fn pose_recovers_the_rendering_pose() {
    let cam = camera();
    let dict = DictionaryName::Dict6x6_100.dictionary();
    let mut det = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).unwrap();
    for (k, (distance, tilt)) in [(0.5, 0.0), (1.0, 0.5), (1.0, -0.9), (1.5, 0.3)].into_iter().enumerate() {
        let m = SceneMarker {
            id: 3,
            side: 0.067,
            camera_from_marker: facing(distance, [0.05, -0.03], tilt, 0.7),
            margin_cells: 1.5,
        };
        let options =
            RenderOptions { blur_sigma_px: 0.7, noise_sigma: 2.0, seed: k as u64, ..RenderOptions::default() };
        let img = render(&cam, dict, std::slice::from_ref(&m), &options);
        let found = det.detect(&img);
        assert_eq!(found.len(), 1);
        let pose = solve_square(&cam, &found[0].corners, m.side).unwrap();
        let est = pose.best.camera_from_marker;
        let dt = (est.translation.vector - m.camera_from_marker.translation.vector).norm();
        assert!(dt < 0.005 * distance, "distance {distance}, tilt {tilt}: translation error {dt}");
        assert!(est.rotation.angle_to(&m.camera_from_marker.rotation) < 3f64.to_radians(), "rotation error");
        assert!(pose.best.reprojection_error_px < 0.5);
    }
}

const TABLE: &str = r#"
dictionary = "6x6_100"
marker_size = 0.067
[[markers]]
id = 1
xyz = [-0.3, 0.0, 0.0]
[[markers]]
id = 2
xyz = [0.0, 0.0, 0.0]
[[markers]]
id = 3
xyz = [0.3, 0.0, 0.0]
[[markers]]
id = 4
xyz = [0.0, 0.2, 0.0]
rpy_deg = [0.0, 0.0, 30.0]
[[objects]]
name = "bolt-3"
xyz = [0.1, 0.1, 0.02]
"#;

#[test]
fn map_pose_is_robust_to_a_moved_marker() {
    let cam = camera();
    let map = MarkerMap::from_toml_str(TABLE).unwrap();
    let camera_from_pack = Isometry3::from_parts(
        Translation3::new(0.0, 0.05, 1.0),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI - 0.4)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.1),
    );
    let mut scene: Vec<SceneMarker> = map.scene_markers(&camera_from_pack, 1.5).collect();
    // Marker 3 was knocked 4 cm and turned: the map is wrong about it.
    scene[2].camera_from_marker *=
        Isometry3::from_parts(Translation3::new(0.04, 0.0, 0.0), UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3));
    let img = render(
        &cam,
        map.dictionary.dictionary(),
        &scene,
        &RenderOptions { noise_sigma: 2.0, blur_sigma_px: 0.6, ..RenderOptions::default() },
    );
    let found = Detector::new(map.dictionary, DetectorParams::default()).unwrap().detect(&img);
    assert_eq!(found.len(), 4);
    let pose = estimate_map_pose(&map, &cam, &found, &MapPoseParams::default()).unwrap();
    assert_eq!(pose.outliers, vec![3]);
    assert_eq!(pose.inliers.len(), 3);
    let dt = (pose.camera_from_pack.translation.vector - camera_from_pack.translation.vector).norm();
    assert!(dt < 0.003, "translation error {dt}");
    assert!(pose.camera_from_pack.rotation.angle_to(&camera_from_pack.rotation) < 0.5f64.to_radians());
}

#[test]
fn clutter_without_markers_gives_no_detections() {
    use rand::{Rng, SeedableRng};
    let cam = camera();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for name in [DictionaryName::Dict6x6_100, DictionaryName::Dict4x4_50, DictionaryName::ArucoOriginal] {
        let mut det = Detector::new(name, DetectorParams::default()).unwrap();
        for _ in 0..4 {
            let mut img = GrayImage::filled(cam.width as usize, cam.height as usize, 150);
            // Dark and light rectangles, checkerboards and random grids with dark frames.
            for _ in 0..120 {
                let (w, h) = (rng.random_range(8..160usize), rng.random_range(8..160usize));
                let (x0, y0) = (rng.random_range(0..1280 - w), rng.random_range(0..720 - h));
                let kind = rng.random_range(0..3);
                let cell = rng.random_range(3..20usize);
                let base: u8 = rng.random_range(0..255);
                let bits: Vec<bool> = (0..64).map(|_| rng.random_bool(0.5)).collect();
                for y in y0..y0 + h {
                    for x in x0..x0 + w {
                        let (cx, cy) = ((x - x0) / cell, (y - y0) / cell);
                        let v = match kind {
                            0 => base,
                            1 => {
                                if (cx + cy) % 2 == 0 {
                                    20
                                } else {
                                    230
                                }
                            }
                            _ => {
                                let frame = cx == 0 || cy == 0 || (x - x0) >= w - cell || (y - y0) >= h - cell;
                                if frame || !bits[(cy * 8 + cx) % 64] { 20 } else { 230 }
                            }
                        };
                        img.data[y * 1280 + x] = v;
                    }
                }
            }
            recell_vision::render::gaussian_blur(&mut img, 0.8);
            recell_vision::render::add_noise(&mut img, 4.0, rng.random());
            let found = det.detect(&img);
            assert!(found.is_empty(), "{name}: false positives {found:?}");
        }
    }
}
