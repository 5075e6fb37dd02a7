//! `recell calibrate three-point|rigid|cones|hand-eye`: transforms between
//! the cell's measuring systems from CSV files of correspondences, with
//! residuals and warnings when the geometry is poor.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use nalgebra::{Isometry3, Point3};
use recell_core::handeye::{HandEyeFit, hand_eye_least_squares, hand_eye_three_point};
use recell_vision::calibration::{CalibrationReport, hand_eye_warnings, kinect_from_cones, rigid, three_point};
use recell_vision::pose::from_rvec_tvec;
use serde_json::{Value, json};

use super::vision_io::{pose_json, pose_text, pose_toml};
use crate::output::{Output, bad_input};

/// Calibration subcommands.
#[derive(Debug, Subcommand)]
pub enum CalibrateCommand {
    /// Two frames from three points measured in both (eq. 3.51–3.59). CSV
    /// columns: source_x,source_y,source_z,target_x,target_y,target_z (the first three rows are used).
    ThreePoint(PointsArgs),
    /// Least-squares rigid fit over N ≥ 3 points (same CSV as three-point).
    Rigid(PointsArgs),
    /// Kinect frame from the three cone markers (§5.1.1). CSV columns:
    /// kinect_x,kinect_y,kinect_z and optionally world_x,world_y,world_z; three rows.
    Cones(ConesArgs),
    /// Camera-to-arm-base from marker presentations (§5.1.4). CSV columns:
    /// tcp_x,tcp_y,tcp_z,tcp_rx,tcp_ry,tcp_rz (base_from_tcp, rotation vector in rad),
    /// cam_x,cam_y,cam_z,cam_rx,cam_ry,cam_rz (camera_from_marker, OpenCV rvec/tvec).
    HandEye(HandEyeArgs),
    /// Camera intrinsics and distortion (k1 k2 p1 p2 k3) from photos of a
    /// ChArUco or grid board; writes the camera TOML.
    Camera(super::calibrate_camera::CameraArgs),
}

/// Arguments of `three-point` and `rigid`.
#[derive(Debug, Args)]
pub struct PointsArgs {
    /// CSV of corresponding points.
    pub csv: PathBuf,
    /// Write `[target_from_source]` as TOML here.
    #[arg(long)]
    pub write: Option<PathBuf>,
    /// Most rows read (the rigid fit's outlier check refits without each
    /// point, so its work grows with the square of the rows).
    #[arg(long, default_value_t = 10_000)]
    pub max_rows: u64,
}

/// Arguments of `cones`.
#[derive(Debug, Args)]
pub struct ConesArgs {
    /// CSV of the three cone tops.
    pub csv: PathBuf,
    /// Write the result as TOML here.
    #[arg(long)]
    pub write: Option<PathBuf>,
}

/// Which hand-eye solution to report (and write).
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum HandEyeMethod {
    /// The dissertation's: marker centre = TCP, three-point frame of the marker positions.
    Dissertation,
    /// Park–Martin least squares over all presentation pairs (marker offset estimated).
    LeastSquares,
}

/// Arguments of `hand-eye`.
#[derive(Debug, Args)]
pub struct HandEyeArgs {
    /// CSV of presentations.
    pub csv: PathBuf,
    /// Method whose result is written with --write (both are printed).
    #[arg(long, value_enum, default_value = "least-squares")]
    pub method: HandEyeMethod,
    /// Write `[base_from_camera]` as TOML here (the file `recell locate --hand-eye` reads).
    #[arg(long)]
    pub write: Option<PathBuf>,
    /// Most presentations read (least squares uses every pair, so its work
    /// grows with the square of the rows).
    #[arg(long, default_value_t = 2_000)]
    pub max_rows: u64,
}

/// Runs a calibration subcommand.
pub fn run(cmd: CalibrateCommand, out: &Output) -> anyhow::Result<()> {
    match cmd {
        CalibrateCommand::ThreePoint(a) => points(a, out, true),
        CalibrateCommand::Rigid(a) => points(a, out, false),
        CalibrateCommand::Cones(a) => cones(a, out),
        CalibrateCommand::HandEye(a) => hand_eye(a, out),
        CalibrateCommand::Camera(a) => super::calibrate_camera::run(a, out),
    }
}

/// Reads the named columns of a calibration CSV ([`recell_io::table`]).
fn read_columns(
    path: &Path,
    required: &[&str],
    optional: &[&str],
    max_rows: u64,
) -> anyhow::Result<(Vec<Vec<f64>>, bool)> {
    let bytes = std::fs::read(path).map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
    let t = recell_io::table::read_columns(
        &path.display().to_string(),
        &bytes,
        required,
        optional,
        max_rows,
        Some("--max-rows"),
    )
    .map_err(|e| bad_input(e.to_string()))?;
    Ok((t.rows, t.has_optional))
}

fn report_json(r: &CalibrationReport) -> Value {
    json!({"target_from_source": pose_json(&r.target_from_source), "residuals_m": r.residuals, "rms_m": r.rms, "warnings": r.warnings})
}

fn report_text(title: &str, r: &CalibrationReport) -> String {
    let mut t = format!("{title}\n  target_from_source: {}\n", pose_text(&r.target_from_source));
    if !r.residuals.is_empty() {
        t += &format!(
            "  residuals [mm]: {}  (RMS {:.2} mm)\n",
            r.residuals.iter().map(|v| format!("{:.2}", v * 1e3)).collect::<Vec<_>>().join(", "),
            r.rms * 1e3
        );
    }
    for w in &r.warnings {
        t += &format!("  warning: {w}\n");
    }
    t
}

fn write_toml(path: &Option<PathBuf>, table: &str, comment: &str, pose: &Isometry3<f64>) -> anyhow::Result<()> {
    if let Some(p) = path {
        std::fs::write(p, pose_toml(table, comment, pose)).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

fn points(args: PointsArgs, out: &Output, three: bool) -> anyhow::Result<()> {
    let (rows, _) = read_columns(
        &args.csv,
        &["source_x", "source_y", "source_z", "target_x", "target_y", "target_z"],
        &[],
        args.max_rows,
    )?;
    let source: Vec<Point3<f64>> = rows.iter().map(|r| Point3::new(r[0], r[1], r[2])).collect();
    let target: Vec<Point3<f64>> = rows.iter().map(|r| Point3::new(r[3], r[4], r[5])).collect();
    if rows.len() < 3 {
        return Err(bad_input(format!("{}: need at least 3 points, got {}", args.csv.display(), rows.len())));
    }
    let (report, method) = if three {
        (
            three_point(&source, &target).map_err(|e| bad_input(format!("{}: {e}", args.csv.display())))?,
            "three-point (eq. 3.51–3.59)",
        )
    } else {
        (
            rigid(&source, &target).map_err(|e| bad_input(format!("{}: {e}", args.csv.display())))?,
            "least-squares rigid fit",
        )
    };
    write_toml(&args.write, "target_from_source", method, &report.target_from_source)?;
    let mut doc = report_json(&report);
    doc["method"] = json!(method);
    doc["points"] = json!(rows.len());
    out.emit(&doc, || report_text(&format!("{method}, {} point(s)", rows.len()), &report))
}

fn cones(args: ConesArgs, out: &Output) -> anyhow::Result<()> {
    let (rows, with_world) =
        read_columns(&args.csv, &["kinect_x", "kinect_y", "kinect_z"], &["world_x", "world_y", "world_z"], 3)?;
    if rows.len() != 3 {
        return Err(bad_input(format!("{}: need exactly 3 cones, got {}", args.csv.display(), rows.len())));
    }
    let kin = [
        Point3::new(rows[0][0], rows[0][1], rows[0][2]),
        Point3::new(rows[1][0], rows[1][1], rows[1][2]),
        Point3::new(rows[2][0], rows[2][1], rows[2][2]),
    ];
    let world = with_world.then(|| {
        [
            Point3::new(rows[0][3], rows[0][4], rows[0][5]),
            Point3::new(rows[1][3], rows[1][4], rows[1][5]),
            Point3::new(rows[2][3], rows[2][4], rows[2][5]),
        ]
    });
    let report =
        kinect_from_cones(&kin, world.as_ref()).map_err(|e| bad_input(format!("{}: {e}", args.csv.display())))?;
    let (name, title) = if with_world {
        ("kinect_from_world", "Kinect from world (three cones with known world positions)")
    } else {
        ("kinect_from_cones", "Kinect from the cone frame (origin on cone 1, x to cone 2, z normal)")
    };
    write_toml(&args.write, name, title, &report.target_from_source)?;
    let doc = json!({name: pose_json(&report.target_from_source), "residuals_m": report.residuals, "rms_m": report.rms, "warnings": report.warnings});
    out.emit(&doc, || report_text(title, &report).replace("target_from_source", name))
}

fn fit_json(fit: &HandEyeFit, warnings: &[String]) -> Value {
    json!({
        "base_from_camera": pose_json(&fit.base_from_camera),
        "tcp_from_marker": pose_json(&fit.tcp_from_marker),
        "translation_residuals_m": fit.translation_residuals,
        "rotation_residuals_deg": fit.rotation_residuals.iter().map(|r| r.to_degrees()).collect::<Vec<_>>(),
        "conditioning": fit.conditioning,
        "warnings": warnings,
    })
}

fn fit_text(title: &str, fit: &HandEyeFit, warnings: &[String]) -> String {
    let mut t = format!(
        "{title}\n  base_from_camera: {}\n  tcp_from_marker:  {}\n",
        pose_text(&fit.base_from_camera),
        pose_text(&fit.tcp_from_marker)
    );
    t += &format!(
        "  residuals: translation [mm] {}; rotation [°] {}\n",
        fit.translation_residuals.iter().map(|v| format!("{:.2}", v * 1e3)).collect::<Vec<_>>().join(", "),
        fit.rotation_residuals.iter().map(|v| format!("{:.2}", v.to_degrees())).collect::<Vec<_>>().join(", ")
    );
    for w in warnings {
        t += &format!("  warning: {w}\n");
    }
    t
}

fn hand_eye(args: HandEyeArgs, out: &Output) -> anyhow::Result<()> {
    let cols = [
        "tcp_x", "tcp_y", "tcp_z", "tcp_rx", "tcp_ry", "tcp_rz", "cam_x", "cam_y", "cam_z", "cam_rx", "cam_ry",
        "cam_rz",
    ];
    let (rows, _) = read_columns(&args.csv, &cols, &[], args.max_rows)?;
    if rows.len() < 3 {
        return Err(bad_input(format!("{}: need at least 3 presentations, got {}", args.csv.display(), rows.len())));
    }
    let base_from_tcp: Vec<_> = rows.iter().map(|r| from_rvec_tvec([r[3], r[4], r[5]], [r[0], r[1], r[2]])).collect();
    let camera_from_marker: Vec<_> =
        rows.iter().map(|r| from_rvec_tvec([r[9], r[10], r[11]], [r[6], r[7], r[8]])).collect();
    let dissertation = hand_eye_three_point(&base_from_tcp, &camera_from_marker)
        .map_err(|e| bad_input(format!("{}: dissertation method: {e}", args.csv.display())))?;
    let least_squares = hand_eye_least_squares(&base_from_tcp, &camera_from_marker);
    let mut text = String::new();
    let mut doc = json!({"presentations": rows.len()});
    let dw = hand_eye_warnings(&dissertation);
    text +=
        &fit_text("Dissertation method (marker centre = TCP, three-point frame of the positions)", &dissertation, &dw);
    doc["dissertation"] = fit_json(&dissertation, &dw);
    let chosen = match (&least_squares, args.method) {
        (Ok(fit), _) => {
            let lw = hand_eye_warnings(fit);
            text += &fit_text("Least squares AX = XB (Park–Martin over all pairs)", fit, &lw);
            doc["least_squares"] = fit_json(fit, &lw);
            if matches!(args.method, HandEyeMethod::LeastSquares) { fit } else { &dissertation }
        }
        (Err(e), HandEyeMethod::LeastSquares) => {
            return Err(bad_input(format!("{}: least squares: {e}", args.csv.display())));
        }
        (Err(e), HandEyeMethod::Dissertation) => {
            text += &format!("Least squares not possible: {e}\n");
            doc["least_squares"] = json!({"error": e.to_string()});
            &dissertation
        }
    };
    write_toml(
        &args.write,
        "base_from_camera",
        "camera pose in the arm base frame (recell calibrate hand-eye)",
        &chosen.base_from_camera,
    )?;
    out.emit(&doc, || text)
}
