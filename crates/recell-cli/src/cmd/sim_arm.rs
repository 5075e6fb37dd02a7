//! `recell sim franka-…`: the arm scenarios (5.3.3 test b, 5.4.3 tests 1–4,
//! or a scenario file with `kind = "arm"`). `recell sim` routes here.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use recell_io::plot::{ChartSpec, Series, line_chart};
use recell_sim::Source;
use recell_sim::arm::scenario::bundled_source;
use recell_sim::arm::{ArmRun, ArmScenario};
use serde_json::{Value, json};

use super::sim::scenario_error;
use crate::output::{Output, bad_input};

/// The bundled arm scenarios: (name, description).
pub fn list() -> Vec<(String, String)> {
    recell_sim::arm::list()
}

/// Runs the arm scenario named by `args`.
pub fn run(args: &super::sim::SimArgs, out: &Output) -> anyhow::Result<()> {
    let name = args.scenario.as_deref().ok_or_else(|| bad_input("name a scenario or a scenario file (see --list)"))?;
    let doc = run_named(name, &args.set, args.seed, args.out.as_deref(), out)?;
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
    let source = match bundled_source(name_or_file) {
        Some(s) => s,
        None => Source::find(name_or_file).map_err(scenario_error)?,
    };
    let scenario = ArmScenario::load(&source, overrides).map_err(scenario_error)?;
    out.status(&format!("sim: {} — {}", scenario.name, scenario.description));
    let run = recell_sim::arm::run(&scenario, seed, source.dir.as_deref()).map_err(|e| match e {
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
    Ok(files)
}
