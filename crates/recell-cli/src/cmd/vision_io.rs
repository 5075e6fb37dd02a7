//! File helpers shared by the vision subcommands (`markers`, `locate`,
//! `calibrate`): images, camera and map files, and pose output.

use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use nalgebra::Isometry3;
use recell_core::frames::{to_rows, to_xyz_rpy};
use recell_vision::board::{Board, BoardSpec};
use recell_vision::opencv_params::{self, OpenCvParams};
use recell_vision::{CameraModel, Dictionary, DictionaryName, GrayImage, MarkerMap, VisionError};
use serde_json::{Value, json};

use crate::output::bad_input;

/// The largest image side decoded, pixels (8K): a small file can declare
/// a huge image, and decoding and detection grow with its pixels.
pub const MAX_IMAGE_SIDE: u32 = 8192;

/// The image decoder's limits: [`MAX_IMAGE_SIDE`] a side, 512 MB at most.
pub fn image_limits() -> image::Limits {
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE);
    limits.max_image_height = Some(MAX_IMAGE_SIDE);
    limits.max_alloc = Some(512 << 20);
    limits
}

/// Decodes a PNG or JPEG into grayscale (OpenCV's RGB weights).
pub fn load_gray(path: &Path) -> anyhow::Result<GrayImage> {
    let mut reader = image::ImageReader::open(path)
        .and_then(|r| r.with_guessed_format())
        .with_context(|| format!("{}: cannot read image", path.display()))?;
    reader.limits(image_limits());
    let decoded = reader.decode().map_err(|e| bad_input(format!("{}: cannot decode image: {e}", path.display())))?;
    let (w, h) = (decoded.width() as usize, decoded.height() as usize);
    let gray = match decoded {
        image::DynamicImage::ImageLuma8(g) => GrayImage::from_raw(w, h, g.into_raw())?,
        other => GrayImage::from_rgb(w, h, other.to_rgb8().as_raw())?,
    };
    Ok(gray)
}

/// Reads a text file, reporting a missing one as bad input.
pub fn read_text(path: &Path, what: &str) -> anyhow::Result<String> {
    std::fs::read_to_string(path).map_err(|e| bad_input(format!("{}: cannot read {what}: {e}", path.display())))
}

fn vision_bad_input(path: &Path, e: VisionError) -> anyhow::Error {
    bad_input(format!("{}: {e}", path.display()))
}

/// Reads and validates a camera file.
pub fn load_camera(path: &Path) -> anyhow::Result<CameraModel> {
    CameraModel::from_toml_str(&read_text(path, "camera file")?).map_err(|e| vision_bad_input(path, e))
}

/// Reads and validates a marker map.
pub fn load_map(path: &Path) -> anyhow::Result<MarkerMap> {
    MarkerMap::from_toml_str(&read_text(path, "marker map")?).map_err(|e| vision_bad_input(path, e))
}

/// The dictionary `--dict` names: one of OpenCV's predefined ones
/// (`6x6_100`, `DICT_4X4_50`, …) or an OpenCV dictionary file (`.yml` or
/// `.yaml`, as `Dictionary::writeDictionary` writes it), named by its file stem.
pub fn load_dictionary(spec: &str) -> anyhow::Result<Arc<Dictionary>> {
    let path = Path::new(spec);
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("yml" | "yaml") => {
            let text = read_text(path, "dictionary file")?;
            let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or(spec);
            let dict = Dictionary::from_opencv_yaml(&text, stem).map_err(|e| vision_bad_input(path, e))?;
            Ok(Arc::new(dict))
        }
        Some("json" | "xml") => Err(bad_input(format!(
            "--dict {spec}: OpenCV's JSON and XML files are not read; save the dictionary as .yml \
             (cv2.FileStorage(\"dict.yml\", cv2.FILE_STORAGE_WRITE))"
        ))),
        _ => {
            let name: DictionaryName = spec
                .parse()
                .map_err(|e| bad_input(format!("--dict: {e}, or an OpenCV dictionary file ending in .yml")))?;
            Ok(Arc::new(name.dictionary().clone()))
        }
    }
}

/// A board file (TOML); a dictionary file it names is found relative to it.
pub fn load_board(path: &Path) -> anyhow::Result<Board> {
    let spec = BoardSpec::from_toml_str(&read_text(path, "board file")?).map_err(|e| vision_bad_input(path, e))?;
    let dict_path = path.parent().unwrap_or(Path::new(".")).join(&spec.dictionary);
    let is_file = matches!(
        Path::new(&spec.dictionary).extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref(),
        Some("yml" | "yaml" | "json" | "xml")
    );
    let dict = if is_file { load_dictionary(&dict_path.to_string_lossy()) } else { load_dictionary(&spec.dictionary) }
        .map_err(|e| bad_input(format!("{}: dictionary: {e:#}", path.display())))?;
    Board::new(spec, dict).map_err(|e| vision_bad_input(path, e))
}

/// OpenCV `DetectorParameters` from a YAML file, mapped onto recell's detector.
pub fn load_opencv_params(path: &Path) -> anyhow::Result<OpenCvParams> {
    opencv_params::from_opencv_yaml(&read_text(path, "detector parameters")?).map_err(|e| vision_bad_input(path, e))
}

/// A pose for JSON: translation, roll-pitch-yaw in degrees, quaternion, matrix.
pub fn pose_json(a_from_b: &Isometry3<f64>) -> Value {
    let p = to_xyz_rpy(a_from_b);
    let q = a_from_b.rotation;
    json!({
        "xyz": [p[0], p[1], p[2]],
        "rpy_deg": [p[3].to_degrees(), p[4].to_degrees(), p[5].to_degrees()],
        "quat_wxyz": [q.w, q.i, q.j, q.k],
        "matrix": to_rows(a_from_b),
    })
}

/// A pose for people: position in millimetres and angles in degrees.
pub fn pose_text(a_from_b: &Isometry3<f64>) -> String {
    let p = to_xyz_rpy(a_from_b);
    format!(
        "xyz ({:+.4}, {:+.4}, {:+.4}) m, rpy ({:+.2}, {:+.2}, {:+.2})°",
        p[0],
        p[1],
        p[2],
        p[3].to_degrees(),
        p[4].to_degrees(),
        p[5].to_degrees()
    )
}

/// A pose as the TOML the vision files use (`xyz`, `rpy_deg`) under `[table]`.
pub fn pose_toml(table: &str, comment: &str, a_from_b: &Isometry3<f64>) -> String {
    let p = to_xyz_rpy(a_from_b);
    format!(
        "# {comment}\n[{table}]\nxyz = [{:.6}, {:.6}, {:.6}]\nrpy_deg = [{:.5}, {:.5}, {:.5}]\n",
        p[0],
        p[1],
        p[2],
        p[3].to_degrees(),
        p[4].to_degrees(),
        p[5].to_degrees()
    )
}
