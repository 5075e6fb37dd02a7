//! How to find ArUco markers in an image and where they are: detect the
//! markers of a dictionary, then solve each one's pose in the camera frame
//! from its four corners and the camera's intrinsics.
//!
//! `cargo run --release -p recell-vision --example detect_markers [IMAGE.png] [SIDE_M]`
//!
//! Without an image it renders one of the bundled camera (a RealSense D435 at
//! 1280×720): two 6x6 markers of 67 mm at known poses, and prints how far
//! each solved pose is from the truth.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use recell_vision::bundled::REALSENSE_D435_1280X720_TOML;
use recell_vision::pose::solve_square;
use recell_vision::render::{RenderOptions, SceneMarker, render_scene};
use recell_vision::{CameraModel, Detector, DetectorParams, DictionaryName, GrayImage};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let camera = CameraModel::from_toml_str(REALSENSE_D435_1280X720_TOML)?;
    let dictionary = DictionaryName::Dict6x6_100;
    let (image, side_m, truth) = match args.next() {
        Some(path) => {
            let grey = image::open(&path)?.to_luma8();
            let image = GrayImage::from_raw(grey.width() as usize, grey.height() as usize, grey.into_raw())?;
            let side_m: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(0.067);
            (image, side_m, Vec::new())
        }
        None => {
            let side_m = 0.067;
            let markers = vec![
                SceneMarker {
                    id: 3,
                    side: side_m,
                    camera_from_marker: Isometry3::from_parts(
                        Translation3::new(-0.12, 0.03, 0.9),
                        UnitQuaternion::from_euler_angles(std::f64::consts::PI + 0.3, 0.1, 0.2),
                    ),
                    margin_cells: 1.0,
                },
                SceneMarker {
                    id: 42,
                    side: side_m,
                    camera_from_marker: Isometry3::from_parts(
                        Translation3::new(0.15, -0.05, 1.3),
                        UnitQuaternion::from_euler_angles(std::f64::consts::PI - 0.4, -0.2, -0.6),
                    ),
                    margin_cells: 1.0,
                },
            ];
            let options = RenderOptions { blur_sigma_px: 0.6, noise_sigma: 2.0, ..RenderOptions::default() };
            let image = render_scene(&camera, dictionary.dictionary(), &markers, &options)?;
            (image, side_m, markers)
        }
    };

    let mut detector = Detector::new(dictionary, DetectorParams::default())?;
    for detection in detector.detect(&image) {
        let pose = solve_square(&camera, &detection.corners, side_m)?;
        let t = pose.best.camera_from_marker.translation.vector;
        print!("marker {:>3}: at ({:+.4}, {:+.4}, {:.4}) m in the camera frame", detection.id, t.x, t.y, t.z);
        if let Some(m) = truth.iter().find(|m| m.id == detection.id) {
            print!(", {:.2} mm from the truth", (t - m.camera_from_marker.translation.vector).norm() * 1e3);
        }
        println!();
    }
    Ok(())
}
