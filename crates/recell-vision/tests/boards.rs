//! Boards: the layouts OpenCV 5.1 draws (`Board.generateImage`, committed by
//! `tools/aruco_files.py`), and the pose of a partly hidden board in a
//! photo-like frame (light gradient, blur, noise, JPEG).

use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use recell_vision::board::{Board, BoardSpec};
use recell_vision::map::MapPoseParams;
use recell_vision::render::{Occluder, RenderOptions, SceneMarker, render_scene_occluded};
use recell_vision::{CameraModel, Detector, DetectorParams, DictionaryName, GrayImage};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opencv_files").join(name)
}

fn board(name: &str) -> Board {
    let spec = BoardSpec::from_toml_str(&std::fs::read_to_string(data(&format!("{name}.toml"))).unwrap()).unwrap();
    let dict: DictionaryName = spec.dictionary.parse().unwrap();
    Board::new(spec, Arc::new(dict.dictionary().clone())).unwrap()
}

fn load_png(name: &str) -> GrayImage {
    let img = image::open(data(name)).unwrap().to_luma8();
    GrayImage::from_raw(img.width() as usize, img.height() as usize, img.into_raw()).unwrap()
}

const BOARDS: [&str; 3] = ["charuco_5x7", "charuco_4x6_legacy", "grid_4x3"];

#[test]
fn boards_are_laid_out_and_drawn_as_opencv_draws_them() {
    for name in BOARDS {
        let b = board(name);
        let theirs = load_png(&format!("{name}.png"));
        // Same ids in the same order as OpenCV's board.
        let ids: Vec<u32> = std::fs::read_to_string(data(&format!("{name}.ids")))
            .unwrap()
            .split_whitespace()
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(b.markers().iter().map(|m| m.id).collect::<Vec<_>>(), ids, "{name}");
        // The same picture but for OpenCV's rounding of cell edges: a pixel
        // that differs has a neighbour of OpenCV's colour in ours.
        let ours = b.image(theirs.width, theirs.height, 10, 1).unwrap();
        let (w, h) = (ours.width, ours.height);
        let mut differ = 0;
        for y in 0..h {
            for x in 0..w {
                let want = theirs.data[y * w + x];
                if ours.data[y * w + x] == want {
                    continue;
                }
                differ += 1;
                let near = (y.saturating_sub(1)..(y + 2).min(h))
                    .any(|yy| (x.saturating_sub(1)..(x + 2).min(w)).any(|xx| ours.data[yy * w + xx] == want));
                assert!(near, "{name}: pixel ({x}, {y}) differs away from any edge");
            }
        }
        let rate = differ as f64 / ours.data.len() as f64;
        assert!(rate < 0.03, "{name}: {:.2} % of the pixels differ", 100.0 * rate);
        // Every marker of OpenCV's image is found where the board puts it.
        let [bw, bh] = b.size();
        let scale = ((theirs.width - 20) as f64 / bw).min((theirs.height - 20) as f64 / bh);
        let (ox, oy) = (0.5 * (theirs.width as f64 - bw * scale), 0.5 * (theirs.height as f64 - bh * scale));
        let mut detector = Detector::with_dictionary(b.dictionary.clone(), DetectorParams::default()).unwrap();
        let found = detector.detect(&theirs);
        assert_eq!(found.iter().map(|d| d.id).collect::<Vec<_>>(), ids, "{name}");
        for d in &found {
            let object = b.marker_object_corners(d.id).unwrap();
            for (c, p) in d.corners.iter().zip(&object) {
                let expect = [ox + p.x * scale - 0.5, oy + p.y * scale - 0.5];
                let err = (c[0] - expect[0]).hypot(c[1] - expect[1]);
                assert!(err < 1.0, "{name} id {}: corner {c:?} vs {expect:?}", d.id);
            }
        }
    }
}

#[test]
fn a_partly_hidden_board_gives_its_pose_in_a_photo_like_frame() {
    let spec = BoardSpec::from_toml_str(
        "type = \"grid\"\ncolumns = 5\nrows = 4\nmarker_length = 0.04\nmarker_separation = 0.012\ndictionary = \"6x6_250\"\nfirst_id = 3\n",
    )
    .unwrap();
    let b = Board::new(spec, Arc::new(DictionaryName::Dict6x6_250.dictionary().clone())).unwrap();
    let cam = CameraModel::ideal(1280, 720, 69f64.to_radians());
    // The board 0.6 m ahead, tilted 30° about its x axis and 15° about y, turned 10°.
    let [bw, bh] = b.size();
    let camera_from_board = Isometry3::from_parts(
        Translation3::new(-0.5 * bw + 0.03, -0.5 * bh, 0.6),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.52)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.26)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.17),
    );
    let markers: Vec<SceneMarker> = b
        .markers()
        .iter()
        .map(|m| SceneMarker {
            id: m.id,
            side: m.side,
            camera_from_marker: camera_from_board * m.pack_from_marker,
            margin_cells: 1.0,
        })
        .collect();
    // A hand-sized ball in front of the board's right part.
    let hand =
        Occluder { center: camera_from_board * Point3::new(0.8 * bw, 0.45 * bh, -0.12), radius: 0.05, grey: 150.0 };
    let options = RenderOptions {
        light_gradient: 0.35,
        blur_sigma_px: 0.9,
        noise_sigma: 3.0,
        seed: 7,
        ..RenderOptions::default()
    };
    let rendered = render_scene_occluded(&cam, &b.dictionary, &markers, &[hand], &options).unwrap();
    let photo = jpeg_round_trip(&rendered, 80);
    let mut detector = Detector::with_dictionary(b.dictionary.clone(), DetectorParams::default()).unwrap();
    let found = detector.detect(&photo);
    assert!(found.len() >= 10 && found.len() < 20, "the hand hides some of the 20 markers: {} found", found.len());
    let pose = b.estimate_pose(&cam, &found, &MapPoseParams::default()).unwrap();
    let error = camera_from_board.inverse() * pose.camera_from_pack;
    assert!(error.translation.vector.norm() < 1e-3, "position off by {:.2} mm", 1e3 * error.translation.vector.norm());
    assert!(error.rotation.angle().to_degrees() < 0.1, "rotation off by {:.3}°", error.rotation.angle().to_degrees());
    assert!(pose.outliers.is_empty() && pose.rms_px < 0.5, "{pose:?}");
}

fn jpeg_round_trip(img: &GrayImage, quality: u8) -> GrayImage {
    let mut bytes = Vec::new();
    let buf = image::GrayImage::from_raw(img.width as u32, img.height as u32, img.data.clone()).unwrap();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality).encode_image(&buf).unwrap();
    let back = image::load_from_memory(&bytes).unwrap().to_luma8();
    GrayImage::from_raw(img.width, img.height, back.into_raw()).unwrap()
}
