//! `recell locate`: the pose of a battery object in the arm base frame from
//! one camera image, through the chain of eq. 5.2–5.4: markers with known
//! poses in the pack frame → the pack in the camera → the object in the
//! camera → (hand-eye calibration) the object in the arm base.

use std::path::PathBuf;

use clap::Args;
use recell_vision::chain::locate;
use recell_vision::map::{MapPoseParams, estimate_map_pose};
use recell_vision::{Detector, DetectorParams};
use serde_json::json;

use super::vision_io::{load_camera, load_gray, load_map, pose_json, pose_text, read_text};
use crate::output::{Output, bad_input};

/// Arguments of `recell locate`.
#[derive(Debug, Args)]
pub struct LocateArgs {
    /// Marker map: markers and objects in the pack frame (TOML).
    #[arg(long)]
    pub map: PathBuf,
    /// Camera intrinsics (TOML).
    #[arg(long)]
    pub camera: PathBuf,
    /// Hand-eye calibration: `[base_from_camera]` with `xyz`, `rpy_deg` (TOML,
    /// as `recell calibrate hand-eye --write` produces).
    #[arg(long)]
    pub hand_eye: PathBuf,
    /// The image (PNG or JPEG).
    pub image: PathBuf,
    /// Only this object (default: every object of the map).
    #[arg(long)]
    pub object: Option<String>,
    /// A marker agrees with the pose when its corners reproject within this RMS, pixels.
    #[arg(long, default_value_t = 3.0)]
    pub inlier_px: f64,
}

/// Runs `recell locate`.
pub fn run(args: LocateArgs, out: &Output) -> anyhow::Result<()> {
    let map = load_map(&args.map)?;
    let camera = load_camera(&args.camera)?;
    let he_text = read_text(&args.hand_eye, "hand-eye file")?;
    let base_from_camera = recell_io::table::hand_eye_from_toml_str(&args.hand_eye.display().to_string(), &he_text)
        .map_err(|e| bad_input(e.to_string()))?;
    if let Some(name) = &args.object
        && map.object(name).is_none()
    {
        return Err(bad_input(format!("{}: no object '{name}' in the map", args.map.display())));
    }
    if !(args.inlier_px.is_finite() && args.inlier_px > 0.0) {
        return Err(bad_input("--inlier-px must be positive"));
    }
    let image = load_gray(&args.image)?;
    let mut detector = Detector::new(map.dictionary, DetectorParams::default())?;
    let detections = detector.detect(&image);
    let pose =
        estimate_map_pose(&map, &camera, &detections, &MapPoseParams { inlier_px: args.inlier_px }).map_err(|e| {
            anyhow::anyhow!(
                "{}: cannot localise the pack: {e} ({} marker(s) detected)",
                args.image.display(),
                detections.len()
            )
        })?;
    let names: Vec<String> = match &args.object {
        Some(n) => vec![n.clone()],
        None => map.objects.iter().map(|o| o.name.clone()).collect(),
    };
    let mut objects = Vec::new();
    let mut text = format!(
        "{}: {} marker(s) detected, map markers used {:?}, rejected {:?}, RMS {:.2} px{}\n  pack in camera: {}\n",
        args.image.display(),
        detections.len(),
        pose.inliers,
        pose.outliers,
        pose.rms_px,
        if pose.ambiguous { " (ambiguous: markers disagree)" } else { "" },
        pose_text(&pose.camera_from_pack)
    );
    for name in names {
        let located = locate(&map, &pose, &base_from_camera, &name)?;
        text += &format!("  {name} in arm base: {}\n", pose_text(&located.base_from_object));
        objects.push(json!({
            "name": name,
            "base_from_object": pose_json(&located.base_from_object),
            "camera_from_object": pose_json(&located.camera_from_object),
        }));
    }
    let doc = json!({
        "image": args.image.display().to_string(),
        "detected": detections.iter().map(|d| d.id).collect::<Vec<_>>(),
        "inliers": pose.inliers,
        "outliers": pose.outliers,
        "ambiguous": pose.ambiguous,
        "rms_px": pose.rms_px,
        "camera_from_pack": pose_json(&pose.camera_from_pack),
        "base_from_camera": pose_json(&base_from_camera),
        "objects": objects,
    });
    out.emit(&doc, || text)
}
