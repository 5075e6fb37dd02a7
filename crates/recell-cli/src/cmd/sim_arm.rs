//! `recell sim franka-…`: the arm scenarios (5.3.3 test b, 5.4.3 tests 1–4,
//! or a scenario file with `kind = "arm"`). `recell sim` routes here.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use recell_body::guard::{JumpGuardConfig, JumpRule};
use recell_io::plot::{ChartSpec, Series, line_chart};
use recell_sim::Source;
use recell_sim::arm::scenario::bundled_source;
use recell_sim::arm::{ArmRun, ArmScenario, RecordedPeople, RecordingFit, RecordingView};
use serde_json::{Value, json};

use super::sim::scenario_error;
use crate::output::{Output, bad_input};

/// The bundled arm scenarios: (name, description).
pub fn list() -> Vec<(String, String)> {
    recell_sim::arm::list()
}

/// A recording's file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RecordingFormat {
    /// `.json` Azure, `.skeleton` NTU, `.csv` recell's (header `time_s,camera,…`) or else Kinect V2 CSV.
    Auto,
    /// NTU RGB+D `.skeleton` (no timestamps: 30 Hz).
    Ntu,
    /// Kinect V2 CSV, columns named by `--mapping`.
    KinectCsv,
    /// The Azure Kinect Body Tracking offline processor's JSON.
    AzureJson,
    /// recell's own skeleton CSV (one body).
    RecellCsv,
}

/// The implausible-jump rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum JumpRuleArg {
    /// Hold the last plausible position for at most one frame.
    Hold,
    /// Stop the arm.
    Stop,
}

/// Who sees a replayed recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RecordingViewArg {
    /// The recording is the people's motion; the scenario's cameras observe it and the runtime fuses them.
    Cameras,
    /// The recording's own frames are what the arm sees (one tracker, camera 0's latency).
    RecordingAlone,
}

/// Parses `x,y,z,roll,pitch,yaw_deg` into `world_from_camera`.
fn parse_world_from_camera(text: &str) -> anyhow::Result<Isometry3<f64>> {
    let v: Vec<f64> = text
        .split(',')
        .map(|f| f.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .filter(|v: &Vec<f64>| v.len() == 6)
        .ok_or_else(|| {
            bad_input(format!("--world-from-camera `{text}`: six finite numbers x,y,z,roll,pitch,yaw_deg expected"))
        })?;
    let [r, p, y] = [v[3], v[4], v[5]].map(f64::to_radians);
    Ok(Isometry3::from_parts(Translation3::new(v[0], v[1], v[2]), UnitQuaternion::from_euler_angles(r, p, y)))
}

/// Reads the recording `args` names, in the format given or detected.
fn read_recording(args: &super::sim::SimArgs, path: &Path) -> anyhow::Result<RecordedPeople> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {name}"))?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let format = match args.format {
        RecordingFormat::Auto => match ext.as_str() {
            "json" => RecordingFormat::AzureJson,
            "skeleton" => RecordingFormat::Ntu,
            "csv" if text.trim_start().starts_with("time_s,camera") => RecordingFormat::RecellCsv,
            "csv" => RecordingFormat::KinectCsv,
            _ => return Err(bad_input(format!("{name}: cannot tell the format from `.{ext}`; give --format"))),
        },
        f => f,
    };
    let recording = match format {
        RecordingFormat::Ntu => recell_body::read_ntu(&text, &name, recell_body::NTU_FRAME_RATE_HZ),
        RecordingFormat::AzureJson => recell_body::azure_json::read_azure_json(&text, &name),
        RecordingFormat::KinectCsv => {
            let mapping_path = args
                .mapping
                .as_ref()
                .ok_or_else(|| bad_input(format!("{name}: a Kinect V2 CSV needs --mapping FILE")))?;
            let mapping_name = mapping_path.display().to_string();
            let mapping_text =
                std::fs::read_to_string(mapping_path).with_context(|| format!("reading {mapping_name}"))?;
            recell_body::kinect_csv::CsvMapping::parse(&mapping_text, &mapping_name)
                .and_then(|m| recell_body::kinect_csv::read_csv(&text, &name, &m))
        }
        RecordingFormat::RecellCsv => {
            let frames = recell_core::skeleton::read_csv(&text).map_err(|e| bad_input(format!("{name}: {e}")))?;
            if let Some(f) = frames.iter().find(|f| f.camera != 0) {
                return Err(bad_input(format!(
                    "{name}: a frame at {} s is from camera {}; a replayed recording comes from one camera (0)",
                    f.time_s, f.camera
                )));
            }
            let bodies = frames
                .iter()
                .enumerate()
                .map(|(frame_index, skeleton)| recell_body::TrackedBody {
                    body_id: 0,
                    frame_index,
                    skeleton: *skeleton,
                })
                .collect();
            Ok(recell_body::BodyRecording { frames: frames.len(), bodies })
        }
        RecordingFormat::Auto => return Err(bad_input(format!("{name}: cannot tell the format; give --format"))),
    }
    .map_err(|e| bad_input(e.to_string()))?;
    if recording.bodies.is_empty() {
        return Err(bad_input(format!("{name}: no body in the recording")));
    }
    let world_from_camera = match &args.world_from_camera {
        Some(t) => parse_world_from_camera(t)?,
        None => Isometry3::identity(),
    };
    let rule = match args.jump_rule {
        JumpRuleArg::Hold => JumpRule::HoldOneFrame,
        JumpRuleArg::Stop => JumpRule::Stop,
    };
    Ok(RecordedPeople {
        recording,
        world_from_camera,
        fit: if args.loop_recording { RecordingFit::Loop } else { RecordingFit::Trim },
        guard: JumpGuardConfig { rule, ..JumpGuardConfig::default() },
        bone_window_s: BONE_WINDOW_S,
        view: match args.recording_view {
            RecordingViewArg::Cameras => RecordingView::Cameras,
            RecordingViewArg::RecordingAlone => RecordingView::RecordingAlone,
        },
    })
}

/// The bone envelope's window for replayed recordings, s.
const BONE_WINDOW_S: f64 = 1.0;

/// Runs the arm scenario named by `args`.
pub fn run(args: &super::sim::SimArgs, out: &Output) -> anyhow::Result<()> {
    let name = args.scenario.as_deref().ok_or_else(|| bad_input("name a scenario or a scenario file (see --list)"))?;
    let recorded = args.operator_recording.as_deref().map(|p| read_recording(args, p)).transpose()?;
    let doc = run_named_with(name, &args.set, args.seed, args.out.as_deref(), out, recorded.as_ref())?;
    let text = summary(&doc);
    out.emit(&doc, || text)
}

/// Loads, runs and (with `out_dir`) writes the plots and CSV of one arm
/// scenario; returns the JSON document (the run's metrics plus `files`).
pub fn run_named(
    name_or_file: &str,
    overrides: &[String],
    seed: u64,
    out_dir: Option<&Path>,
    out: &Output,
) -> anyhow::Result<Value> {
    run_named_with(name_or_file, overrides, seed, out_dir, out, None)
}

/// [`run_named`] with a recording as the people.
fn run_named_with(
    name_or_file: &str,
    overrides: &[String],
    seed: u64,
    out_dir: Option<&Path>,
    out: &Output,
    recorded: Option<&RecordedPeople>,
) -> anyhow::Result<Value> {
    let source = match bundled_source(name_or_file) {
        Some(s) => s,
        None => Source::find(name_or_file).map_err(scenario_error)?,
    };
    let scenario = ArmScenario::load(&source, overrides).map_err(scenario_error)?;
    out.status(&format!("sim: {} — {}", scenario.name, scenario.description));
    let dir = source.dir.as_deref();
    let result = match recorded {
        Some(r) => recell_sim::arm::run_recorded(&scenario, seed, dir, r),
        None => recell_sim::arm::run(&scenario, seed, dir),
    };
    let run = result.map_err(|e| match e {
        recell_sim::arm::ArmRunError::Setup(m) => bad_input(format!("{}: {m}", source.name)),
        other => anyhow::Error::new(other),
    })?;
    let mut doc = serde_json::to_value(&run.metrics)?;
    let files = match out_dir {
        Some(dir) => write_outputs(dir, &run)?,
        None => Vec::new(),
    };
    doc["files"] = json!(files);
    doc["seed"] = json!(seed);
    doc["decisions_recorded"] = json!(run.decisions.len());
    Ok(doc)
}

/// The human summary of a run's JSON.
pub fn summary(doc: &Value) -> String {
    let f = |k: &str| doc[k].as_f64().unwrap_or(f64::NAN);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} (rho = {:.2} m, supervisor {})",
        doc["scenario"].as_str().unwrap_or("?"),
        f("rho_m"),
        if doc["supervisor_enabled"].as_bool() == Some(true) { "on" } else { "off" }
    );
    let _ = writeln!(
        s,
        "  min distance robot–operator {:.3} m ({}), repulsion from {} m, max {:.3} m/s",
        f("min_distance_m"),
        if doc["contact"].as_bool() == Some(true) { "CONTACT" } else { "no contact" },
        doc["avoidance_onset_distance_m"].as_f64().map_or("—".into(), |v| format!("{v:.3}")),
        f("max_repulsion_m_s")
    );
    let _ = writeln!(
        s,
        "  task {} in {:.2} s (nominal {:.2} s), max deviation {:.3} m, protective stops {}",
        if doc["task_completed"].as_bool() == Some(true) { "completed" } else { "NOT completed" },
        f("task_time_s"),
        f("nominal_task_time_s"),
        f("max_deviation_m"),
        doc["protective_stops"]
    );
    let _ = writeln!(
        s,
        "  contacts: {} robot approaching, {} person moving in, {} sensor artefact",
        doc["contacts_robot_approaching"], doc["contacts_person_moving_in"], doc["contacts_sensor_artefact"]
    );
    for c in doc["contacts"].as_array().into_iter().flatten() {
        let g = |k: &str| c[k].as_f64().unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "    {:.3}–{:.3} s, person {}, {}: depth {:.3} m, robot towards the person at {:+.3} m/s (max {:+.3})",
            g("start_s"),
            g("end_s"),
            c["person"],
            c["kind"].as_str().unwrap_or("?"),
            g("min_distance_m"),
            g("robot_speed_towards_m_s"),
            g("max_robot_speed_towards_m_s")
        );
    }
    if let Some(r) = doc.get("recording").filter(|r| !r.is_null()) {
        let _ = writeln!(
            s,
            "  recording ({}): {} other people, jump rule held {} joints in {} flagged frames, stopped the arm {} ticks",
            r["fit"].as_str().unwrap_or("?"),
            r["other_people"],
            r["held_joints"],
            r["flagged_frames"],
            r["jump_stop_ticks"]
        );
    }
    if let Some(files) = doc["files"].as_array() {
        for file in files {
            let _ = writeln!(s, "  wrote {}", file.as_str().unwrap_or(""));
        }
    }
    s
}

/// Writes the trace and decision CSVs and the SVG plots; returns the paths.
pub fn write_outputs(dir: &Path, run: &ArmRun) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let name = &run.metrics.scenario;
    let groups = run.metrics.group_min_distance_m.len();
    let mut files = Vec::new();

    // Trace CSV.
    let mut csv = String::from("t_s,tcp_x_m,tcp_y_m,tcp_z_m,ref_x_m,ref_y_m,ref_z_m,min_distance_m,phase,verdict");
    for g in 1..=groups {
        let _ = write!(csv, ",d_group{g}_m,v_rep_group{g}_m_s");
    }
    csv.push('\n');
    for s in &run.samples {
        let _ = write!(
            csv,
            "{:.3},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:?},{:?}",
            s.t_s,
            s.tcp_m[0],
            s.tcp_m[1],
            s.tcp_m[2],
            s.reference_m[0],
            s.reference_m[1],
            s.reference_m[2],
            s.min_distance_m,
            s.phase,
            s.verdict
        );
        for g in 0..groups {
            let _ = write!(csv, ",{:.5},{:.5}", s.group_distance_m[g], s.group_repulsion_m_s[g]);
        }
        csv.push('\n');
    }
    let path = dir.join(format!("{name}_trace.csv"));
    std::fs::write(&path, csv).with_context(|| format!("writing {}", path.display()))?;
    files.push(path.display().to_string());

    // Every supervisor decision that was not a plain pass, with its terms.
    let mut csv = String::from(
        "t_s,verdict,reason,operator_age_s,separation_m,group,approach_m_s,allowed_m_s,scale,human_speed_m_s,S_h_m,S_r_m,S_s_m,C_m,Z_d_m,Z_r_m,S_p_m\n",
    );
    for d in &run.decisions {
        let t = &d.terms;
        let _ = writeln!(
            csv,
            "{:.3},{:?},{:?},{:.4},{:.4},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}",
            d.time_s,
            d.verdict,
            d.reason,
            d.operator_age_s,
            d.separation_m,
            d.group + 1,
            d.approach_speed_m_s,
            d.allowed_speed_m_s,
            d.scale,
            t.human_speed_m_s,
            t.human_m,
            t.robot_reaction_m,
            t.robot_stopping_m,
            t.intrusion_m,
            t.sensing_uncertainty_m,
            t.robot_uncertainty_m,
            t.protective_m
        );
    }
    let path = dir.join(format!("{name}_decisions.csv"));
    std::fs::write(&path, csv).with_context(|| format!("writing {}", path.display()))?;
    files.push(path.display().to_string());

    // Fig. 5.42: TCP path (side view x–z and top view x–y) with the points
    // where the repulsion acted, annotated by distance and speed in the trace.
    let repelled =
        |s: &recell_sim::arm::ArmSample| s.group_repulsion_m_s.iter().fold(0.0f64, |a, b| a.max(*b)) > 0.01 * 0.5;
    for (suffix, title, (i, j), labels) in [
        ("path_xz", "TCP path, side view (fig. 5.42)", (0, 2), ("x [m]", "z [m]")),
        ("path_xy", "TCP path, top view", (0, 1), ("x [m]", "y [m]")),
    ] {
        let tcp: Vec<(f64, f64)> = run.samples.iter().map(|s| (s.tcp_m[i], s.tcp_m[j])).collect();
        let reference: Vec<(f64, f64)> = run.samples.iter().map(|s| (s.reference_m[i], s.reference_m[j])).collect();
        let hit: Vec<(f64, f64)> =
            run.samples.iter().filter(|s| repelled(s)).map(|s| (s.tcp_m[i], s.tcp_m[j])).collect();
        let path = dir.join(format!("{name}_{suffix}.svg"));
        let t = format!("{name}: {title}");
        line_chart(
            &path,
            &ChartSpec::new(&t, labels.0, labels.1).equal(),
            &[Series::line("reference", reference), Series::line("TCP", tcp), Series::scatter("repulsion > 1 %", hit)],
        )?;
        files.push(path.display().to_string());
    }
    let time_series = |f: &dyn Fn(&recell_sim::arm::ArmSample, usize) -> f64| -> Vec<Series> {
        (0..groups)
            .map(|g| Series::line(format!("group {}", g + 1), run.samples.iter().map(|s| (s.t_s, f(s, g))).collect()))
            .collect()
    };
    let path = dir.join(format!("{name}_distance.svg"));
    let t = format!("{name}: robot–operator distance per link group");
    let mut series = time_series(&|s, g| s.group_distance_m[g]);
    series.push(Series::line("rho", run.samples.iter().map(|s| (s.t_s, run.metrics.rho_m)).collect()));
    line_chart(&path, &ChartSpec::new(&t, "t [s]", "distance [m]"), &series)?;
    files.push(path.display().to_string());
    let path = dir.join(format!("{name}_repulsion.svg"));
    let t = format!("{name}: repulsive speed per link group (eq. 5.12)");
    line_chart(&path, &ChartSpec::new(&t, "t [s]", "v_rep [m/s]"), &time_series(&|s, g| s.group_repulsion_m_s[g]))?;
    files.push(path.display().to_string());
    let path = dir.join(format!("{name}.mcap"));
    super::sim_mcap::write_arm(&path, run)?;
    files.push(path.display().to_string());
    Ok(files)
}
