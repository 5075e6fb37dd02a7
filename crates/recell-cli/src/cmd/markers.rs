//! `recell markers generate|detect|bench`: print ArUco markers, detect them
//! in images (with pose when a camera is given), and time the detector.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Subcommand};
use recell_vision::pose::{rvec, solve_square};
use recell_vision::render::{marker_image, marker_svg};
use recell_vision::{Detector, DetectorParams, DictionaryName};
use serde_json::{Value, json};

use super::vision_io::{load_camera, load_gray};
use crate::output::{Output, bad_input};

/// Marker subcommands.
#[derive(Debug, Subcommand)]
pub enum MarkersCommand {
    /// Write a marker as PNG or SVG (as OpenCV's generateImageMarker draws it).
    Generate(GenerateArgs),
    /// Detect markers in PNG/JPEG images.
    Detect(DetectArgs),
    /// Time detection (not decoding) over every image of a folder, single-threaded.
    Bench(BenchArgs),
}

/// Arguments of `recell markers generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Dictionary, e.g. 6x6_100, 4x4_50, 7x7_1000, aruco_original, apriltag_36h11.
    #[arg(long, default_value = "6x6_100")]
    pub dict: String,
    /// Marker id.
    #[arg(long)]
    pub id: u32,
    /// Side of the image in pixels (PNG) or user units (SVG).
    #[arg(long, default_value_t = 600)]
    pub pixels: usize,
    /// Black border width in cells.
    #[arg(long, default_value_t = 1)]
    pub border: usize,
    /// Output file, .png or .svg.
    pub out: PathBuf,
}

/// Detector options shared by `detect` and `bench`.
#[derive(Debug, Args)]
pub struct DetectorArgs {
    /// Dictionary of the markers.
    #[arg(long, default_value = "6x6_100")]
    pub dict: String,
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
    fn detector(&self) -> anyhow::Result<Detector> {
        let dict: DictionaryName = self.dict.parse().map_err(|e| bad_input(format!("--dict: {e}")))?;
        let mut params = DetectorParams::default();
        if !self.threshold_windows.is_empty() {
            params.threshold_windows = self.threshold_windows.clone();
        }
        if let Some(r) = self.error_correction_rate {
            params.error_correction_rate = r;
        }
        if let Some(c) = self.min_contrast {
            params.min_contrast = c;
        }
        Detector::new(dict, params).map_err(|e| bad_input(format!("detector option: {e}")))
    }
}

/// Arguments of `recell markers detect`.
#[derive(Debug, Args)]
pub struct DetectArgs {
    /// Images (PNG or JPEG).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    #[command(flatten)]
    pub detector: DetectorArgs,
    /// Camera file (TOML); with it each marker gets a pose.
    #[arg(long)]
    pub camera: Option<PathBuf>,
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
    let name: DictionaryName = args.dict.parse().map_err(|e| bad_input(format!("--dict: {e}")))?;
    let dict = name.dictionary();
    let ext = args.out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("svg") => {
            let svg =
                marker_svg(dict, args.id, args.pixels as f64, args.border, 0).map_err(|e| bad_input(e.to_string()))?;
            std::fs::write(&args.out, svg).with_context(|| format!("writing {}", args.out.display()))?;
        }
        Some("png") => {
            let img = marker_image(dict, args.id, args.pixels, args.border).map_err(|e| bad_input(e.to_string()))?;
            let buf =
                image::GrayImage::from_raw(img.width as u32, img.height as u32, img.data).context("image buffer")?;
            buf.save(&args.out).with_context(|| format!("writing {}", args.out.display()))?;
        }
        _ => return Err(bad_input(format!("{}: the output must end in .png or .svg", args.out.display()))),
    }
    let doc = json!({"dictionary": name.opencv_name(), "id": args.id, "pixels": args.pixels, "border": args.border, "file": args.out.display().to_string()});
    out.emit(&doc, || format!("{} id {} → {}\n", name.opencv_name(), args.id, args.out.display()))
}

fn detect(args: DetectArgs, out: &Output) -> anyhow::Result<()> {
    let mut detector = args.detector.detector()?;
    let camera = args.camera.as_deref().map(load_camera).transpose()?;
    if !(args.marker_size.is_finite() && args.marker_size > 0.0) {
        return Err(bad_input(format!("--marker-size {} must be a positive length in metres", args.marker_size)));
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
                match solve_square(cam, &d.corners, args.marker_size) {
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
        results.push(json!({"image": path.display().to_string(), "markers": markers}));
    }
    out.emit(&json!({"images": results}), || text)?;
    if failed.is_empty() {
        Ok(())
    } else {
        anyhow::bail!("{} of {} image(s) could not be read: {}", failed.len(), args.images.len(), failed.join(", "))
    }
}

fn bench(args: BenchArgs, out: &Output) -> anyhow::Result<()> {
    let mut detector = args.detector.detector()?;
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
    let doc = json!({"images": images.len(), "total_s": total_s, "per_image_ms_median": median, "repeat": repeat, "per_image": per_image});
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
