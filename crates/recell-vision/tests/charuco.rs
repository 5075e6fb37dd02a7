//! ChArUco corners on rendered boards: interpolated between the detected
//! markers and refined to sub-pixel, against the exact projections.

use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use recell_vision::board::{Board, BoardSpec};
use recell_vision::camera::Distortion;
use recell_vision::charuco::{CharucoCorner, CharucoParams, interpolate_corners};
use recell_vision::map::MapPoseParams;
use recell_vision::render::RenderOptions;
use recell_vision::{CameraModel, Detector, DetectorParams, DictionaryName, GrayImage};

fn board() -> Board {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opencv_files/charuco_5x7.toml");
    let spec = BoardSpec::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    Board::new(spec, Arc::new(DictionaryName::Dict6x6_250.dictionary().clone())).unwrap()
}

fn pose(tilt_x: f64, tilt_y: f64, spin: f64, distance: f64, b: &Board) -> Isometry3<f64> {
    let [bw, bh] = b.size();
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt_x)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), tilt_y)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin);
    // The board's centre on the optical axis.
    let centre = rotation * Vector3::new(0.5 * bw, 0.5 * bh, 0.0);
    Isometry3::from_parts(Translation3::from(Vector3::new(0.0, 0.0, distance) - centre), rotation)
}

/// (corners found, largest error in pixels) against the true projections.
fn check(
    b: &Board,
    cam: &CameraModel,
    camera_from_board: &Isometry3<f64>,
    img: &GrayImage,
) -> (Vec<CharucoCorner>, f64) {
    let mut detector = Detector::with_dictionary(b.dictionary.clone(), DetectorParams::default()).unwrap();
    let found = detector.detect(img);
    let corners = interpolate_corners(b, img, &found, &CharucoParams::default()).unwrap();
    let truth = b.chessboard_corners();
    let worst = corners
        .iter()
        .map(|c| {
            let t = cam.project(&(camera_from_board * truth[c.id as usize])).unwrap();
            (c.pixel[0] - t[0]).hypot(c.pixel[1] - t[1])
        })
        .fold(0.0, f64::max);
    (corners, worst)
}

#[test]
fn charuco_corners_are_within_a_tenth_of_a_pixel_on_rendered_boards() {
    let b = board();
    let mut cam = CameraModel::ideal(800, 600, 55f64.to_radians());
    let views = [
        (0.0, 0.0, 0.0, 0.45, 0.0),
        (0.45, 0.2, 0.3, 0.5, 0.0),
        (-0.3, -0.5, -1.2, 0.55, 0.0),
        (0.2, 0.35, 1.57, 0.6, -0.08),
    ];
    for (i, (tx, ty, spin, distance, k1)) in views.into_iter().enumerate() {
        cam.distortion = Distortion { k1, ..Distortion::default() };
        let camera_from_board = pose(tx, ty, spin, distance, &b);
        // 10 x 10 sub-samples: the renderer's own edge quantisation (1/k px) stays at 0.05 px.
        let options = RenderOptions {
            blur_sigma_px: 0.7,
            noise_sigma: 2.0,
            supersampling: 10,
            seed: i as u64,
            ..RenderOptions::default()
        };
        let img = b.render_view(&cam, &camera_from_board, 0.02, &options).unwrap();
        let (corners, worst) = check(&b, &cam, &camera_from_board, &img);
        assert_eq!(corners.len(), 24, "view {i}: every inner corner");
        assert!(worst < 0.1, "view {i}: worst corner {worst:.3} px");
    }
}

#[test]
fn a_hand_over_the_board_hides_corners_but_moves_none() {
    let b = board();
    let cam = CameraModel::ideal(1280, 720, 69f64.to_radians());
    let camera_from_board = pose(0.3, -0.2, 0.4, 0.5, &b);
    let options = RenderOptions {
        blur_sigma_px: 0.8,
        noise_sigma: 3.0,
        light_gradient: 0.4,
        seed: 3,
        ..RenderOptions::default()
    };
    let mut img = b.render_view(&cam, &camera_from_board, 0.02, &options).unwrap();
    // A hand-like blob over the middle of the board, then JPEG.
    let centre = cam.project(&(camera_from_board * nalgebra::Point3::new(0.1, 0.16, 0.0))).unwrap();
    for y in 0..img.height {
        for x in 0..img.width {
            let (dx, dy) = (x as f64 - centre[0], (y as f64 - centre[1]) * 0.6);
            if dx.hypot(dy) < 40.0 {
                img.data[y * img.width + x] = 160;
            }
        }
    }
    let img = jpeg_round_trip(&img, 85);
    let (corners, worst) = check(&b, &cam, &camera_from_board, &img);
    assert!(corners.len() >= 12 && corners.len() < 24, "{} corners", corners.len());
    assert!(worst < 0.2, "worst corner {worst:.3} px after JPEG");
    let mut detector = Detector::with_dictionary(b.dictionary.clone(), DetectorParams::default()).unwrap();
    let pose = b.estimate_pose(&cam, &detector.detect(&img), &MapPoseParams::default()).unwrap();
    let error = camera_from_board.inverse() * pose.camera_from_pack;
    assert!(error.translation.vector.norm() < 1e-3, "{:.2} mm", 1e3 * error.translation.vector.norm());
}

fn jpeg_round_trip(img: &GrayImage, quality: u8) -> GrayImage {
    let mut bytes = Vec::new();
    let buf = image::GrayImage::from_raw(img.width as u32, img.height as u32, img.data.clone()).unwrap();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality).encode_image(&buf).unwrap();
    let back = image::load_from_memory(&bytes).unwrap().to_luma8();
    GrayImage::from_raw(img.width, img.height, back.into_raw()).unwrap()
}

#[test]
fn calibration_from_rendered_charuco_views_recovers_the_intrinsics() {
    use recell_vision::intrinsics::{View, calibrate_camera};
    let b = board();
    let truth = CameraModel {
        width: 800,
        height: 600,
        fx: 760.0,
        fy: 755.0,
        cx: 402.0,
        cy: 297.0,
        distortion: Distortion { k1: -0.15, k2: 0.1, p1: 0.0008, p2: -0.0005, k3: 0.0 },
    };
    // Tilts of 20-40° about varied axes, the board pushed towards the image's edges and corners.
    let poses = [
        (0.5, 0.0, 0.0, 0.55, [0.0, 0.0]),
        (-0.5, 0.2, 0.3, 0.6, [0.15, 0.0]),
        (0.1, 0.6, -0.3, 0.6, [-0.15, 0.0]),
        (0.3, -0.5, 1.2, 0.65, [0.0, 0.07]),
        (-0.4, -0.4, -1.0, 0.6, [0.0, -0.07]),
        (0.6, 0.3, 0.5, 0.7, [0.13, 0.06]),
        (-0.2, 0.5, 1.57, 0.6, [-0.13, -0.06]),
        (0.4, -0.2, -0.6, 0.7, [0.13, -0.06]),
        (-0.6, -0.1, 0.2, 0.65, [-0.13, 0.06]),
        (0.2, 0.45, -1.4, 0.6, [0.05, -0.03]),
    ];
    let mut views = Vec::new();
    for (i, (tx, ty, spin, distance, shift)) in poses.into_iter().enumerate() {
        let mut camera_from_board = pose(tx, ty, spin, distance, &b);
        camera_from_board.translation.vector += nalgebra::Vector3::new(shift[0], shift[1], 0.0);
        let options = RenderOptions {
            blur_sigma_px: 0.7,
            noise_sigma: 2.0,
            supersampling: 6,
            seed: 10 + i as u64,
            ..RenderOptions::default()
        };
        let img = b.render_view(&truth, &camera_from_board, 0.02, &options).unwrap();
        let mut detector = Detector::with_dictionary(b.dictionary.clone(), DetectorParams::default()).unwrap();
        let corners = interpolate_corners(&b, &img, &detector.detect(&img), &CharucoParams::default()).unwrap();
        assert!(corners.len() >= 6, "view {i}: {} corners", corners.len());
        let all = b.chessboard_corners();
        views.push(View {
            object: corners.iter().map(|c| all[c.id as usize]).collect(),
            image: corners.iter().map(|c| c.pixel).collect(),
        });
    }
    let cal = calibrate_camera(800, 600, &views).unwrap();
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    eprintln!(
        "calibration: fx {:.3} ({:+.4} %), fy {:.3} ({:+.4} %), cx {:.3}, cy {:.3}, k1 {:.4}, RMS {:.4} px, std fx {:.3}",
        cal.camera.fx,
        100.0 * (cal.camera.fx / truth.fx - 1.0),
        cal.camera.fy,
        100.0 * (cal.camera.fy / truth.fy - 1.0),
        cal.camera.cx,
        cal.camera.cy,
        cal.camera.distortion.k1,
        cal.rms_px,
        cal.std_dev[0]
    );
    assert!(rel(cal.camera.fx, truth.fx) < 1e-3, "fx {} vs {}", cal.camera.fx, truth.fx);
    assert!(rel(cal.camera.fy, truth.fy) < 1e-3, "fy {} vs {}", cal.camera.fy, truth.fy);
    assert!((cal.camera.cx - truth.cx).abs() < 1.0 && (cal.camera.cy - truth.cy).abs() < 1.0, "{:?}", cal.camera);
    assert!(cal.rms_px < 0.1, "RMS {}", cal.rms_px);
    assert!(cal.std_dev[0] > 0.0 && cal.std_dev[0] < 1.0, "std fx {}", cal.std_dev[0]);
    assert!(cal.warnings.is_empty(), "{:?}", cal.warnings);
}
