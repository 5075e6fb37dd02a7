//! `recell calibrate camera`: intrinsics and Brown–Conrady distortion from
//! photos of a ChArUco or grid board, written as the camera TOML that
//! `markers detect` and `locate` read.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use recell_vision::board::BoardKind;
use recell_vision::charuco::{CharucoParams, interpolate_corners};
use recell_vision::intrinsics::{INTRINSIC_NAMES, View, calibrate_camera};
use recell_vision::{Detector, DetectorParams, VisionError};
use serde_json::{Value, json};

use super::vision_io::{load_board, load_gray, load_opencv_params};
use crate::output::{Output, bad_input};

/// Fewest board points a photo must give to be used.
const MIN_POINTS: usize = 6;

/// Arguments of `recell calibrate camera`.
#[derive(Debug, Args)]
pub struct CameraArgs {
    /// Photos of the board (PNG or JPEG), all of the same size from the same camera.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// The board file (TOML, grid or ChArUco; see docs/vision.md).
    #[arg(long)]
    pub board: PathBuf,
    /// OpenCV DetectorParameters file (YAML) for the marker detector.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Write the camera TOML here.
    #[arg(long)]
    pub write: Option<PathBuf>,
}

/// Runs `recell calibrate camera`.
pub fn run(args: CameraArgs, out: &Output) -> anyhow::Result<()> {
    let board = load_board(&args.board)?;
    let params = match &args.params {
        Some(p) => load_opencv_params(p)?.params,
        None => DetectorParams::default(),
    };
    let mut detector =
        Detector::with_dictionary(board.dictionary.clone(), params).map_err(|e| bad_input(format!("--params: {e}")))?;
    let chessboard = board.chessboard_corners();
    let mut size: Option<(usize, usize, String)> = None;
    let (mut views, mut used, mut skipped) = (Vec::new(), Vec::new(), Vec::new());
    for path in &args.images {
        let gray = load_gray(path).map_err(|e| bad_input(format!("{e:#}")))?;
        match &size {
            Some((w, h, first)) if (*w, *h) != (gray.width, gray.height) => {
                return Err(bad_input(format!(
                    "{}: {}x{} but {first} is {w}x{h}; one calibration is for one image size",
                    path.display(),
                    gray.width,
                    gray.height
                )));
            }
            None => size = Some((gray.width, gray.height, path.display().to_string())),
            _ => {}
        }
        let found = detector.detect(&gray);
        let view = match board.spec.kind {
            BoardKind::Charuco { .. } => {
                let corners = interpolate_corners(&board, &gray, &found, &CharucoParams::default())?;
                View {
                    object: corners.iter().map(|c| chessboard[c.id as usize]).collect(),
                    image: corners.iter().map(|c| c.pixel).collect(),
                }
            }
            BoardKind::Grid { .. } => {
                let mut view = View { object: Vec::new(), image: Vec::new() };
                for d in &found {
                    if let Some(object) = board.marker_object_corners(d.id) {
                        view.object.extend(object);
                        view.image.extend(d.corners);
                    }
                }
                view
            }
        };
        if view.object.len() < MIN_POINTS {
            out.status(&format!(
                "warning: {}: {} board points (fewer than {MIN_POINTS}), not used",
                path.display(),
                view.object.len()
            ));
            skipped.push(path.display().to_string());
        } else {
            used.push((path.display().to_string(), view.object.len()));
            views.push(view);
        }
    }
    let (width, height, _) = size.expect("at least one image");
    let cal = calibrate_camera(width as u32, height as u32, &views).map_err(|e| match e {
        VisionError::TooFew { .. } => {
            bad_input(format!("{e} (usable photos; {} had too few board points)", skipped.len()))
        }
        other => anyhow::Error::new(other).context("calibration failed"),
    })?;
    let c = &cal.camera;
    if let Some(path) = &args.write {
        let body = toml::to_string(c).context("camera TOML")?;
        let text = format!(
            "# recell calibrate camera: {} photos of {}, reprojection RMS {:.3} px\n{body}",
            views.len(),
            args.board.display(),
            cal.rms_px
        );
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    let std_dev: serde_json::Map<String, Value> =
        INTRINSIC_NAMES.iter().zip(cal.std_dev).map(|(n, s)| (n.to_string(), json!(s))).collect();
    let per_view: Vec<Value> = used
        .iter()
        .zip(&cal.view_rms_px)
        .map(|((image, points), rms)| json!({"image": image, "points": points, "rms_px": rms}))
        .collect();
    let doc = json!({
        "camera": c,
        "rms_px": cal.rms_px,
        "std_dev": std_dev,
        "views": per_view,
        "skipped": skipped,
        "warnings": cal.warnings,
        "written": args.write.as_ref().map(|p| p.display().to_string()),
    });
    out.emit(&doc, || {
        let d = c.distortion;
        let mut text = format!(
            "camera {}x{} from {} photos: fx {:.2} ± {:.2}, fy {:.2} ± {:.2}, cx {:.2} ± {:.2}, cy {:.2} ± {:.2} px\n  k1 {:+.5} k2 {:+.5} p1 {:+.6} p2 {:+.6} k3 {:+.5}\n  reprojection RMS {:.3} px\n",
            c.width, c.height, views.len(), c.fx, cal.std_dev[0], c.fy, cal.std_dev[1], c.cx, cal.std_dev[2], c.cy, cal.std_dev[3],
            d.k1, d.k2, d.p1, d.p2, d.k3, cal.rms_px
        );
        for ((image, points), rms) in used.iter().zip(&cal.view_rms_px) {
            text += &format!("  {image}: {points} points, RMS {rms:.3} px\n");
        }
        for w in &cal.warnings {
            text += &format!("warning: {w}\n");
        }
        if let Some(p) = &args.write {
            text += &format!("wrote {}\n", p.display());
        }
        text
    })
}
