//! `recell markers` with OpenCV's files: `--dict FILE.yml` for generate and
//! detect, `--params FILE.yml`, and malformed files refused with exit code 2.
//! The files are recell-vision's test data, written by OpenCV 5.1
//! (`tools/aruco_files.py`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn opencv_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../recell-vision/tests/data/opencv_files").join(name)
}

fn recell(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recell")).args(args).output().expect("run recell")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("recell-markers-opencv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn generate_with_a_dictionary_file_draws_what_opencv_draws() {
    let dict = opencv_file("dict_8x8_30.yml");
    let png = scratch("m29.png");
    let out = recell(&[
        "markers",
        "generate",
        "--dict",
        dict.to_str().unwrap(),
        "--id",
        "29",
        "--pixels",
        "100",
        png.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((doc["dictionary"].as_str(), doc["marker_bits"].as_u64()), (Some("dict_8x8_30"), Some(8)));
    let ours = std::fs::read(&png).unwrap();
    let theirs = std::fs::read(opencv_file("dict_8x8_30_id29.png")).unwrap();
    let decode = |bytes: &[u8]| image::load_from_memory(bytes).unwrap().to_luma8().into_raw();
    assert_eq!(decode(&ours), decode(&theirs));
}

#[test]
fn detect_reads_a_dictionary_file_and_opencv_parameters() {
    // A marker of the 5x5 file, drawn by recell with a white quiet zone.
    let dict = opencv_file("dict_5x5_60.yml");
    let png = scratch("m59.png");
    let out = recell(&["markers", "generate", "--dict", dict.to_str().unwrap(), "--id", "59", "--pixels", "140"]);
    assert!(!out.status.success(), "the output file is required");
    let out = recell(&[
        "markers",
        "generate",
        "--dict",
        dict.to_str().unwrap(),
        "--id",
        "59",
        "--pixels",
        "140",
        png.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let marker = image::open(&png).unwrap().to_luma8();
    let mut framed = image::GrayImage::from_pixel(300, 240, image::Luma([255]));
    image::imageops::overlay(&mut framed, &marker, 80, 50);
    let scene = scratch("scene.png");
    framed.save(&scene).unwrap();
    let params = opencv_file("detector_params_tuned.yml");
    let out = recell(&[
        "markers",
        "detect",
        "--dict",
        dict.to_str().unwrap(),
        "--params",
        params.to_str().unwrap(),
        scene.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let markers = doc["images"][0]["markers"].as_array().unwrap();
    assert_eq!(markers.len(), 1, "{doc}");
    assert_eq!(markers[0]["id"], 59);
    // The marker's outer corners: (80, 50) to (80 + 139, 50 + 139) give or take the pixel edge.
    let corner = &markers[0]["corners"][0];
    assert!((corner[0].as_f64().unwrap() - 79.5).abs() < 0.6, "{corner}");
    let report = &doc["detector_params"];
    assert_eq!(report["mapped"].as_array().unwrap().len(), 14);
    let notes = report["notes"].as_array().unwrap();
    assert!(notes.iter().any(|n| n["key"] == "useAruco3Detection" && n["kind"] == "no_equivalent"), "{report}");
}

#[test]
fn malformed_files_exit_2_naming_file_line_and_field() {
    let bad = scratch("bad_dict.yml");
    std::fs::write(&bad, "%YAML:1.0\n---\nnmarkers: 1\nmarkersize: 4\nmarker_0: \"0101\"\n").unwrap();
    let out = recell(&["markers", "generate", "--dict", bad.to_str().unwrap(), "--id", "0", "x.png"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad_dict.yml") && err.contains("line 5: marker_0: 4 bits, expected 16"), "{err}");

    let params = scratch("bad_params.yml");
    std::fs::write(&params, "%YAML:1.0\nadaptiveThreshWinSizeMin: 3\nerrorCorrectionRate: 2.\n").unwrap();
    let img = scratch("blank.png");
    image::GrayImage::from_pixel(64, 64, image::Luma([200])).save(&img).unwrap();
    let out = recell(&["markers", "detect", "--params", params.to_str().unwrap(), img.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad_params.yml") && err.contains("line 3: errorCorrectionRate: 2"), "{err}");

    let out = recell(&["markers", "detect", "--dict", "9x9_50", img.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_generated_charuco_board_is_detected_with_its_corners_and_pose() {
    let board = opencv_file("charuco_5x7.toml");
    let png = scratch("charuco.png");
    let out =
        recell(&["markers", "generate", "--board", board.to_str().unwrap(), "--pixels", "500", png.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let img = image::open(&png).unwrap().to_luma8();
    assert_eq!(img.dimensions(), (500, 692), "0.2 x 0.28 m in 480 px plus 10 px margins");
    // A camera that sees the picture as the board straight ahead.
    let camera = scratch("cam.toml");
    std::fs::write(&camera, "width = 500\nheight = 692\nfx = 600.0\nfy = 600.0\ncx = 249.5\ncy = 345.5\n").unwrap();
    let out = recell(&[
        "markers",
        "detect",
        "--board",
        board.to_str().unwrap(),
        "--camera",
        camera.to_str().unwrap(),
        png.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let b = &doc["images"][0]["board"];
    assert_eq!(b["markers_seen"].as_array().unwrap().len(), 17, "{b}");
    let corners = b["charuco_corners"].as_array().unwrap();
    assert_eq!(corners.len(), 24);
    // Corner 0 is one square (480 px / 5 = 96 px) in from the board's top-left (10, 10) px.
    let first = &corners[0]["pixel"];
    assert!(
        (first[0].as_f64().unwrap() - 105.5).abs() < 0.3 && (first[1].as_f64().unwrap() - 105.5).abs() < 0.3,
        "{first}"
    );
    // At fx = 600 px, 0.04 m squares 96 px wide are 0.25 m away.
    let z = b["camera_from_board"]["xyz"][2].as_f64().unwrap();
    assert!((z - 0.25).abs() < 0.0025, "z = {z}");
}
