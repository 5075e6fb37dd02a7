//! `recell calibrate camera` on rendered photos of a ChArUco board with a
//! known camera: the intrinsics recovered, the camera TOML written and read
//! back by `markers detect`, warnings on a poor set, bad input refused.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use recell_vision::board::{Board, BoardSpec};
use recell_vision::camera::Distortion;
use recell_vision::render::RenderOptions;
use recell_vision::{CameraModel, DictionaryName};

fn board_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../recell-vision/tests/data/opencv_files/charuco_5x7.toml")
}

fn recell(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recell")).args(args).output().expect("run recell")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("recell-calibrate-camera-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn truth() -> CameraModel {
    CameraModel {
        width: 800,
        height: 600,
        fx: 700.0,
        fy: 702.0,
        cx: 398.0,
        cy: 303.0,
        distortion: Distortion { k1: -0.1, k2: 0.05, p1: 0.0, p2: 0.0, k3: 0.0 },
    }
}

/// Renders the board from `(tilt x, tilt y, spin, distance, shift x, shift y)` and saves PNGs.
fn photos(prefix: &str, views: &[(f64, f64, f64, f64, f64, f64)]) -> Vec<String> {
    let spec = BoardSpec::from_toml_str(&std::fs::read_to_string(board_file()).unwrap()).unwrap();
    let board = Board::new(spec, Arc::new(DictionaryName::Dict6x6_250.dictionary().clone())).unwrap();
    let [bw, bh] = board.size();
    views
        .iter()
        .enumerate()
        .map(|(i, &(tx, ty, spin, z, sx, sy))| {
            let rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tx)
                * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), ty)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin);
            let centre = rotation * Vector3::new(0.5 * bw, 0.5 * bh, 0.0);
            let pose = Isometry3::from_parts(Translation3::from(Vector3::new(sx, sy, z) - centre), rotation);
            let options =
                RenderOptions { blur_sigma_px: 0.7, noise_sigma: 2.0, seed: i as u64, ..RenderOptions::default() };
            let img = board.render_view(&truth(), &pose, 0.02, &options).unwrap();
            let path = scratch(&format!("{prefix}{i:02}.png"));
            image::GrayImage::from_raw(img.width as u32, img.height as u32, img.data).unwrap().save(&path).unwrap();
            path.display().to_string()
        })
        .collect()
}

#[test]
fn calibrate_camera_recovers_the_intrinsics_and_writes_a_camera_file() {
    let images = photos(
        "good",
        &[
            (0.5, 0.0, 0.0, 0.5, 0.0, 0.0),
            (-0.5, 0.2, 0.3, 0.45, 0.12, 0.0),
            (0.1, 0.6, -0.3, 0.45, -0.12, 0.0),
            (0.3, -0.5, 1.2, 0.5, 0.0, 0.05),
            (-0.4, -0.4, -1.0, 0.5, 0.0, -0.05),
            (0.6, 0.3, 0.5, 0.5, 0.11, 0.05),
            (-0.2, 0.5, 1.57, 0.45, -0.11, -0.05),
            (0.4, -0.2, -0.6, 0.5, 0.11, -0.05),
            (-0.6, -0.1, 0.2, 0.5, -0.11, 0.05),
        ],
    );
    let cam = scratch("cam.toml");
    let board = board_file();
    let mut args =
        vec!["calibrate", "camera", "--board", board.to_str().unwrap(), "--write", cam.to_str().unwrap(), "--json"];
    args.extend(images.iter().map(String::as_str));
    let out = recell(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let fx = doc["camera"]["fx"].as_f64().unwrap();
    let fy = doc["camera"]["fy"].as_f64().unwrap();
    assert!((fx / 700.0 - 1.0).abs() < 1e-3 && (fy / 702.0 - 1.0).abs() < 1e-3, "{}", doc["camera"]);
    assert!(doc["rms_px"].as_f64().unwrap() < 0.1, "{}", doc["rms_px"]);
    let (used, skipped) = (doc["views"].as_array().unwrap().len(), doc["skipped"].as_array().unwrap().len());
    assert!(used >= 8 && used + skipped == 9, "{used} used, {skipped} skipped");
    assert!(doc["std_dev"]["fx"].as_f64().unwrap() > 0.0);
    assert!(doc["warnings"].as_array().unwrap().is_empty(), "{}", doc["warnings"]);
    // The file is a camera `markers detect` reads.
    let out = recell(&[
        "markers",
        "detect",
        "--camera",
        cam.to_str().unwrap(),
        "--board",
        board.to_str().unwrap(),
        &images[0],
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let z = doc["images"][0]["board"]["camera_from_board"]["xyz"][2].as_f64().unwrap();
    assert!(z > 0.4 && z < 0.6, "board at z = {z}");
}

#[test]
fn a_poor_photo_set_is_warned_about_and_bad_input_refused() {
    let images = photos(
        "poor",
        &[(0.05, 0.0, 0.0, 0.6, 0.0, 0.0), (0.0, 0.08, 0.2, 0.6, 0.0, 0.0), (-0.06, 0.02, -0.2, 0.65, 0.0, 0.0)],
    );
    let board = board_file();
    let mut args = vec!["calibrate", "camera", "--board", board.to_str().unwrap(), "--json"];
    args.extend(images.iter().map(String::as_str));
    let out = recell(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let warnings = doc["warnings"].to_string();
    assert!(
        warnings.contains("only 3 views") && warnings.contains("image centre") && warnings.contains("too little tilt"),
        "{warnings}"
    );
    // Two photos are too few; a photo of another size is refused.
    let out = recell(&["calibrate", "camera", "--board", board.to_str().unwrap(), &images[0], &images[1]]);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    let small = scratch("small.png");
    image::GrayImage::from_pixel(320, 240, image::Luma([200])).save(&small).unwrap();
    let out = recell(&["calibrate", "camera", "--board", board.to_str().unwrap(), &images[0], small.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("one calibration is for one image size"));
}
