//! Writes rendered photos of the 5×7 ChArUco test board seen by a known
//! camera (the calibration comparison set of `tools/aruco_calibrate.py`):
//!
//! ```sh
//! cargo run --release -p recell-vision --example charuco_views -- out/charuco_views
//! ```
//!
//! Writes `view_NN.png` (800×600, blur 0.7 px, noise σ 2, JPEG-free) and
//! `truth.toml`, the camera that rendered them.

use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use recell_vision::board::{Board, BoardSpec};
use recell_vision::camera::Distortion;
use recell_vision::render::RenderOptions;
use recell_vision::{CameraModel, DictionaryName};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(std::env::args().nth(1).ok_or("usage: charuco_views OUT_DIR")?);
    std::fs::create_dir_all(&out)?;
    let board_file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opencv_files/charuco_5x7.toml");
    let board = Board::new(
        BoardSpec::from_toml_str(&std::fs::read_to_string(board_file)?)?,
        Arc::new(DictionaryName::Dict6x6_250.dictionary().clone()),
    )?;
    let truth = CameraModel {
        width: 800,
        height: 600,
        fx: 760.0,
        fy: 755.0,
        cx: 402.0,
        cy: 297.0,
        distortion: Distortion { k1: -0.15, k2: 0.1, p1: 0.0008, p2: -0.0005, k3: 0.0 },
    };
    // (tilt about x, tilt about y, spin, distance, shift x, shift y), radians and metres.
    let views = [
        (0.5, 0.0, 0.0, 0.55, 0.0, 0.0),
        (-0.5, 0.2, 0.3, 0.6, 0.15, 0.0),
        (0.1, 0.6, -0.3, 0.6, -0.15, 0.0),
        (0.3, -0.5, 1.2, 0.65, 0.0, 0.07),
        (-0.4, -0.4, -1.0, 0.6, 0.0, -0.07),
        (0.6, 0.3, 0.5, 0.7, 0.13, 0.06),
        (-0.2, 0.5, 1.57, 0.6, -0.13, -0.06),
        (0.4, -0.2, -0.6, 0.7, 0.13, -0.06),
        (-0.6, -0.1, 0.2, 0.65, -0.13, 0.06),
        (0.2, 0.45, -1.4, 0.6, 0.05, -0.03),
    ];
    let [bw, bh] = board.size();
    for (i, &(tx, ty, spin, z, sx, sy)) in views.iter().enumerate() {
        let rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tx)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), ty)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin);
        let centre = rotation * Vector3::new(0.5 * bw, 0.5 * bh, 0.0);
        let camera_from_board = Isometry3::from_parts(Translation3::from(Vector3::new(sx, sy, z) - centre), rotation);
        let options = RenderOptions {
            blur_sigma_px: 0.7,
            noise_sigma: 2.0,
            supersampling: 6,
            seed: 10 + i as u64,
            ..RenderOptions::default()
        };
        let img = board.render_view(&truth, &camera_from_board, 0.02, &options)?;
        let path = out.join(format!("view_{i:02}.png"));
        image::GrayImage::from_raw(img.width as u32, img.height as u32, img.data).ok_or("image size")?.save(&path)?;
    }
    std::fs::write(out.join("truth.toml"), toml::to_string(&truth)?)?;
    println!("wrote {} views and truth.toml to {}", views.len(), out.display());
    Ok(())
}
