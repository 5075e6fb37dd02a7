//! `recell markers generate|detect|bench`: print ArUco markers, detect them
//! in images (with pose when a camera is given), and time the detector.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Subcommand};
use recell_vision::board::BoardKind;
use recell_vision::charuco::{CharucoParams, interpolate_corners};
use recell_vision::map::MapPoseParams;
use recell_vision::opencv_params::{NoteKind, OpenCvParams};
use recell_vision::pose::{rvec, solve_square};
use recell_vision::render::{marker_image, marker_svg};
use recell_vision::{Detector, DetectorParams, Dictionary};
use serde_json::{Value, json};

use super::vision_io::{load_board, load_camera, load_dictionary, load_gray, load_opencv_params, pose_json};
use crate::output::{Output, bad_input};

/// Marker subcommands.
#[derive(Debug, Subcommand)]
pub enum MarkersCommand {
    /// Write a marker (as OpenCV's generateImageMarker draws it) or a board as PNG or SVG.
    Generate(GenerateArgs),
    /// Detect markers in PNG/JPEG images.
    Detect(DetectArgs),
    /// Time detection (not decoding) over every image of a folder, single-threaded.
    Bench(BenchArgs),
}

/// Arguments of `recell markers generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Dictionary: a predefined one (6x6_100, 4x4_50, 7x7_1000, aruco_original,
    /// apriltag_36h11, …) or an OpenCV dictionary file (FILE.yml from writeDictionary).
    #[arg(long, default_value = "6x6_100")]
    pub dict: String,
    /// Marker id (or give --board).
    #[arg(long, required_unless_present = "board", conflicts_with = "board")]
    pub id: Option<u32>,
    /// A board file (TOML: grid or ChArUco, see docs/vision.md) to draw instead of one marker.
    #[arg(long)]
    pub board: Option<PathBuf>,
    /// Side of the image in pixels (PNG) or user units (SVG); the width for a board.
    #[arg(long, default_value_t = 600)]
    pub pixels: usize,
    /// Black border width in cells.
    #[arg(long, default_value_t = 1)]
    pub border: usize,
    /// White margin around a board, pixels (PNG; the SVG keeps the same share of the width).
    #[arg(long, default_value_t = 10)]
    pub margin: usize,
    /// Output file, .png or .svg.
    pub out: PathBuf,
}

/// Detector options shared by `detect` and `bench`.
#[derive(Debug, Args)]
pub struct DetectorArgs {
    /// Dictionary of the markers: a predefined name or an OpenCV dictionary file (FILE.yml).
    #[arg(long, default_value = "6x6_100")]
    pub dict: String,
    /// OpenCV DetectorParameters file (YAML from writeDetectorParameters); the
    /// options below override it.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Adaptive-threshold window sides in pixels (odd; repeat for several passes).
    #[arg(long = "threshold-window")]
    pub threshold_windows: Vec<usize>,
    /// Fraction of the dictionary's correction bits to use (0..1).
    #[arg(long)]
    pub error_correction_rate: Option<f64>,
    /// Least black/white contrast of a marker, grey levels.
    #[arg(long)]
    pub min_contrast: Option<f64>,
}

impl DetectorArgs {
    /// The detector (for `dictionary`, or `--dict`'s), and what became of the
    /// OpenCV parameter file's keys (for the output).
    fn detector(&self, dictionary: Option<Arc<Dictionary>>, out: &Output) -> anyhow::Result<(Detector, Option<Value>)> {
        let dict = match dictionary {
            Some(d) => d,
            None => load_dictionary(&self.dict)?,
        };
        let (mut params, report) = match &self.params {
            Some(path) => {
                let read = load_opencv_params(path)?;
                report_params(path, &read, out);
                let report = params_json(path, &read);
                (read.params, Some(report))
            }
            None => (DetectorParams::default(), None),
        };
        if !self.threshold_windows.is_empty() {
            params.threshold_windows = self.threshold_windows.clone();
        }
        if let Some(r) = self.error_correction_rate {
            params.error_correction_rate = r;
        }
        if let Some(c) = self.min_contrast {
            params.min_contrast = c;
        }
        let detector =
            Detector::with_dictionary(dict, params).map_err(|e| bad_input(format!("detector option: {e}")))?;
        Ok((detector, report))
    }
}

/// One status line per unknown or repeated key, one summary line for the rest.
fn report_params(path: &std::path::Path, read: &OpenCvParams, out: &Output) {
    for n in read.notes.iter().filter(|n| n.kind != NoteKind::NoEquivalent) {
        out.status(&format!("warning: {}: line {}: {}: {}", path.display(), n.line, n.key, n.text));
    }
    let unmapped: Vec<&str> =
        read.notes.iter().filter(|n| n.kind == NoteKind::NoEquivalent).map(|n| n.key.as_str()).collect();
    out.status(&format!(
        "{}: {} OpenCV parameter(s) mapped; no equivalent in recell for: {}",
        path.display(),
        read.mapped.len(),
        if unmapped.is_empty() { "none".to_string() } else { unmapped.join(", ") }
    ));
}

fn params_json(path: &std::path::Path, read: &OpenCvParams) -> Value {
    let notes: Vec<Value> = read
        .notes
        .iter()
        .map(|n| {
            let kind = match n.kind {
                NoteKind::NoEquivalent => "no_equivalent",
                NoteKind::Unknown => "unknown",
                NoteKind::Repeated => "repeated",
            };
            json!({"key": n.key, "line": n.line, "kind": kind, "text": n.text})
        })
        .collect();
    json!({"file": path.display().to_string(), "mapped": read.mapped, "notes": notes})
}

/// Arguments of `recell markers detect`.
#[derive(Debug, Args)]
pub struct DetectArgs {
    /// Images (PNG or JPEG).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    #[command(flatten)]
    pub detector: DetectorArgs,
    /// Camera file (TOML); with it each marker gets a pose (and the board, with --board).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// A board file (TOML); its dictionary replaces --dict, its marker
    /// length --marker-size, and the board's pose is estimated from all its
    /// visible markers together.
    #[arg(long)]
    pub board: Option<PathBuf>,
    /// Marker side in metres (for the pose).
    #[arg(long, default_value_t = 0.067)]
    pub marker_size: f64,
}

/// Arguments of `recell markers bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Folder of PNG/JPEG images.
    pub dir: PathBuf,
    #[command(flatten)]
    pub detector: DetectorArgs,
    /// Detections per image (the median over all runs is reported).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
}

/// Runs a marker subcommand.
pub fn run(cmd: MarkersCommand, out: &Output) -> anyhow::Result<()> {
    match cmd {
        MarkersCommand::Generate(a) => generate(a, out),
        MarkersCommand::Detect(a) => detect(a, out),
        MarkersCommand::Bench(a) => bench(a, out),
    }
}

fn generate(args: GenerateArgs, out: &Output) -> anyhow::Result<()> {
    let ext = args.out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let svg = match ext.as_deref() {
        Some("svg") => true,
        Some("png") => false,
        _ => return Err(bad_input(format!("{}: the output must end in .png or .svg", args.out.display()))),
    };
    let write_err = || format!("writing {}", args.out.display());
    if let Some(board_path) = &args.board {
        let board = load_board(board_path)?;
        let [w_m, h_m] = board.size();
        let inner = args.pixels.saturating_sub(2 * args.margin);
        let height = (inner as f64 * h_m / w_m).round() as usize + 2 * args.margin;
        if svg {
            let margin_m = w_m * args.margin as f64 / inner.max(1) as f64;
            std::fs::write(&args.out, board.svg(margin_m).map_err(|e| bad_input(e.to_string()))?)
                .with_context(write_err)?;
        } else {
            let img = board
                .image(args.pixels, height, args.margin, args.border)
                .map_err(|e| bad_input(format!("--pixels/--margin: {e}")))?;
            save_png(&img, &args.out)?;
        }
        let doc = json!({"board": board_path.display().to_string(), "dictionary": board.dictionary.name,
            "markers": board.markers().len(), "width_m": w_m, "height_m": h_m,
            "pixels": [args.pixels, height], "file": args.out.display().to_string()});
        return out.emit(&doc, || {
            format!(
                "{} board, {} markers of {} → {}\n",
                board_path.display(),
                board.markers().len(),
                board.dictionary.name,
                args.out.display()
            )
        });
    }
    let id = args.id.ok_or_else(|| bad_input("--id or --board is required"))?;
    let dict = load_dictionary(&args.dict)?;
    let dict = dict.as_ref();
    if svg {
        let text = marker_svg(dict, id, args.pixels as f64, args.border, 0).map_err(|e| bad_input(e.to_string()))?;
        std::fs::write(&args.out, text).with_context(write_err)?;
    } else {
        let img = marker_image(dict, id, args.pixels, args.border).map_err(|e| bad_input(e.to_string()))?;
        save_png(&img, &args.out)?;
    }
    let doc = json!({"dictionary": dict.name, "marker_bits": dict.marker_size, "id": id, "pixels": args.pixels, "border": args.border, "file": args.out.display().to_string()});
    out.emit(&doc, || format!("{} id {} → {}\n", dict.name, id, args.out.display()))
}

fn save_png(img: &recell_vision::GrayImage, path: &std::path::Path) -> anyhow::Result<()> {
    let buf =
        image::GrayImage::from_raw(img.width as u32, img.height as u32, img.data.clone()).context("image buffer")?;
    buf.save(path).with_context(|| format!("writing {}", path.display()))
}

fn detect(args: DetectArgs, out: &Output) -> anyhow::Result<()> {
    let board = args.board.as_deref().map(load_board).transpose()?;
    let (mut detector, params_report) = args.detector.detector(board.as_ref().map(|b| b.dictionary.clone()), out)?;
    let camera = args.camera.as_deref().map(load_camera).transpose()?;
    let marker_size = board.as_ref().map_or(args.marker_size, |b| b.spec.marker_length);
    if !(marker_size.is_finite() && marker_size > 0.0) {
        return Err(bad_input(format!("--marker-size {marker_size} must be a positive length in metres")));
    }
    let mut results = Vec::new();
    let mut failed = Vec::new();
    let mut text = String::new();
    for path in &args.images {
        let gray = match load_gray(path) {
            Ok(g) => g,
            Err(e) => {
                eprintln!("error: {e:#}");
                failed.push(path.display().to_string());
                results.push(json!({"image": path.display().to_string(), "error": format!("{e:#}")}));
                continue;
            }
        };
        if let Some(cam) = &camera
            && (gray.width != cam.width as usize || gray.height != cam.height as usize)
        {
            out.status(&format!(
                "warning: {} is {}x{} but the camera file says {}x{}",
                path.display(),
                gray.width,
                gray.height,
                cam.width,
                cam.height
            ));
        }
        let found = detector.detect(&gray);
        text += &format!("{}: {} marker(s)\n", path.display(), found.len());
        let mut markers = Vec::new();
        for d in &found {
            let mut m = json!({"id": d.id, "corners": d.corners, "bit_errors": d.bit_errors});
            text += &format!(
                "  id {:>4}  corners {}",
                d.id,
                d.corners.iter().map(|c| format!("({:.2}, {:.2})", c[0], c[1])).collect::<Vec<_>>().join(" ")
            );
            if let Some(cam) = &camera {
                match solve_square(cam, &d.corners, marker_size) {
                    Ok(p) => {
                        let t = p.best.camera_from_marker.translation.vector;
                        m["pose"] = json!({
                            "rvec": rvec(&p.best.camera_from_marker),
                            "tvec": [t.x, t.y, t.z],
                            "reprojection_error_px": p.best.reprojection_error_px,
                            "alternative_reprojection_error_px": p.alternative.reprojection_error_px,
                        });
                        text += &format!("  at ({:+.4}, {:+.4}, {:+.4}) m", t.x, t.y, t.z);
                    }
                    Err(e) => text += &format!("  (no pose: {e})"),
                }
            }
            text += "\n";
            markers.push(m);
        }
        let mut result = json!({"image": path.display().to_string(), "markers": markers});
        if let Some(b) = &board {
            let on_board: Vec<u32> =
                found.iter().map(|d| d.id).filter(|id| b.markers().iter().any(|m| m.id == *id)).collect();
            text += &format!("  board: {} of {} markers seen", on_board.len(), b.markers().len());
            let mut doc = json!({"markers_seen": on_board, "markers_total": b.markers().len()});
            if matches!(b.spec.kind, BoardKind::Charuco { .. }) {
                let corners = interpolate_corners(b, &gray, &found, &CharucoParams::default())
                    .map_err(|e| bad_input(format!("--board: {e}")))?;
                text += &format!("  ChArUco corners: {} of {}\n", corners.len(), b.chessboard_corners().len());
                doc["charuco_corners"] =
                    json!(corners.iter().map(|c| json!({"id": c.id, "pixel": c.pixel})).collect::<Vec<_>>());
            }
            if let Some(cam) = &camera {
                match b.estimate_pose(cam, &found, &MapPoseParams::default()) {
                    Ok(p) => {
                        doc["camera_from_board"] = pose_json(&p.camera_from_pack);
                        doc["inliers"] = json!(p.inliers);
                        doc["outliers"] = json!(p.outliers);
                        doc["rms_px"] = json!(p.rms_px);
                        let t = p.camera_from_pack.translation.vector;
                        text += &format!(", at ({:+.4}, {:+.4}, {:+.4}) m, RMS {:.2} px", t.x, t.y, t.z, p.rms_px);
                    }
                    Err(e) => {
                        doc["pose_error"] = json!(e.to_string());
                        text += &format!(" (no pose: {e})");
                    }
                }
            }
            text += "\n";
            result["board"] = doc;
        }
        results.push(result);
    }
    let mut doc = json!({"dictionary": detector.dictionary().name, "images": results});
    if let Some(report) = params_report {
        doc["detector_params"] = report;
    }
    out.emit(&doc, || text)?;
    if failed.is_empty() {
        Ok(())
    } else {
        anyhow::bail!("{} of {} image(s) could not be read: {}", failed.len(), args.images.len(), failed.join(", "))
    }
}

fn bench(args: BenchArgs, out: &Output) -> anyhow::Result<()> {
    let (mut detector, params_report) = args.detector.detector(None, out)?;
    let entries = std::fs::read_dir(&args.dir)
        .map_err(|e| bad_input(format!("{}: cannot list folder: {e}", args.dir.display())))?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(bad_input(format!("{}: no PNG or JPEG images", args.dir.display())));
    }
    // Decode everything first: only detection is timed.
    let images: Vec<_> = paths.iter().map(|p| load_gray(p)).collect::<anyhow::Result<_>>()?;
    let repeat = args.repeat.max(1);
    let mut per_image_ms = Vec::with_capacity(images.len());
    let start = Instant::now();
    for img in &images {
        let mut runs = Vec::with_capacity(repeat);
        for _ in 0..repeat {
            let t = Instant::now();
            std::hint::black_box(detector.detect(img));
            runs.push(t.elapsed().as_secs_f64() * 1e3);
        }
        runs.sort_by(f64::total_cmp);
        per_image_ms.push(runs[runs.len() / 2]);
    }
    let total_s = start.elapsed().as_secs_f64() / repeat as f64;
    let median = median_of(&mut per_image_ms.clone());
    let per_image: Vec<Value> = paths.iter().zip(&per_image_ms).zip(&images).map(|((p, ms), img)| json!({"image": p.display().to_string(), "width": img.width, "height": img.height, "ms": ms})).collect();
    let mut doc = json!({"images": images.len(), "total_s": total_s, "per_image_ms_median": median, "repeat": repeat, "per_image": per_image});
    if let Some(report) = params_report {
        doc["detector_params"] = report;
    }
    out.emit(&doc, || {
        format!(
            "{} images, {:.3} s in total, median {:.2} ms per image (single-threaded, decoding excluded)\n",
            images.len(),
            total_s,
            median
        )
    })
}

fn median_of(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}
