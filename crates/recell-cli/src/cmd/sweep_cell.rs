//! `recell sweep cell[:FILE]`: Monte Carlo and fault campaigns over the
//! whole cell. `--vary` keys: `operator_work_scale`, `operator_speed_scale`,
//! `skeleton_noise_m`, `skeleton_extra_latency_s` and the fault and
//! behaviour keys of [`recell_cell::sweep::CAMPAIGN_KEYS`]; `--set` keys:
//! `tasks=N` (first N tasks), `gaze=compare` (each draw with and without the
//! gaze cue). Sharded like every sweep.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use recell_campaign::{ResultFile, Row, Shard};
use recell_cell::cell::{Cell, GazeSection};
use recell_cell::plan;
use recell_cell::sweep::{
    CAMPAIGN_KEYS, CellSweep, CellSweepReport, SweepArm, SweepRanges, SweepSample, draw_options, summarise,
};
use recell_io::plot::{ChartSpec, histogram};
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::cell::{cell_error, load_cell};
use super::sweep::SweepArgs;
use crate::output::{Output, bad_input};

/// What a cell sweep's result file says about its sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellSweepDef {
    /// The cell file (None: the bundled cell).
    pub cell: Option<String>,
    /// Only the first N tasks (`--set tasks=N`).
    pub tasks: Option<usize>,
    /// The planner's makespan, s.
    pub planned_makespan_s: f64,
    /// Ranges, draws, seed, gaze.
    pub sweep: CellSweep,
}

/// The cell, ranges and gaze of a cell sweep's arguments.
pub fn parse(
    scenario: &str,
    vary: &[String],
    set: &[String],
    samples: usize,
    seed: u64,
) -> anyhow::Result<(Cell, CellSweepDef)> {
    let file = scenario.strip_prefix("cell:");
    let mut cell = load_cell(file.map(Path::new))?;
    let mut ranges = SweepRanges::default();
    for v in vary {
        let (key, range) = v.split_once('=').ok_or_else(|| bad_input(format!("--vary {v}: expected KEY=LO..HI")))?;
        let (lo, hi) = range.split_once("..").ok_or_else(|| bad_input(format!("--vary {v}: expected KEY=LO..HI")))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| bad_input(format!("--vary {v}: '{s}' is not a number")))
        };
        let r = [parse(lo)?, parse(hi)?];
        if r[0] > r[1] || (r[0] < 0.0 && key != "pose_jump_m") {
            return Err(bad_input(format!("--vary {v}: expected 0 <= LO <= HI")));
        }
        match key {
            "operator_work_scale" => ranges.operator_work_scale = r,
            "operator_speed_scale" => ranges.operator_speed_scale = r,
            "skeleton_noise_m" => ranges.skeleton_noise_m = r,
            "skeleton_extra_latency_s" => ranges.skeleton_extra_latency_s = r,
            k if CAMPAIGN_KEYS.contains(&k) => {
                ranges.campaign.insert(k.into(), r);
            }
            other => {
                return Err(bad_input(format!(
                    "--vary {other}: unknown key (operator_work_scale, operator_speed_scale, skeleton_noise_m, skeleton_extra_latency_s, {})",
                    CAMPAIGN_KEYS.join(", ")
                )));
            }
        }
    }
    if ranges.operator_speed_scale[0] <= 0.0 {
        return Err(bad_input("--vary operator_speed_scale: the walking speed factor must be positive"));
    }
    let mut compare_gaze = false;
    let mut tasks = None;
    for s in set {
        match s.split_once('=') {
            Some(("tasks", n)) => {
                let n: usize = n.parse().map_err(|_| bad_input(format!("--set {s}: expected a task count")))?;
                cell = cell.with_first_tasks(n).map_err(cell_error)?;
                tasks = Some(n);
            }
            Some(("gaze", "compare")) => compare_gaze = true,
            Some(("gaze", "off")) => compare_gaze = false,
            _ => return Err(bad_input(format!("--set {s}: expected tasks=N or gaze=compare|off"))),
        }
    }
    let gaze = compare_gaze.then(|| {
        cell.file.gaze.unwrap_or(GazeSection {
            enabled: true,
            lead_s: 10.0,
            accuracy: 0.8,
            lookahead: 3,
            avoid_radius_m: 0.5,
        })
    });
    let schedule = plan(&cell);
    let def = CellSweepDef {
        cell: file.map(str::to_owned),
        tasks,
        planned_makespan_s: schedule.makespan_s,
        sweep: CellSweep { ranges, draws: samples, seed, gaze },
    };
    Ok((cell, def))
}

/// Runs a cell sweep (or one shard of it).
pub fn run(args: &SweepArgs, shard: Shard, out: &Output) -> anyhow::Result<()> {
    let (cell, def) = parse(&args.scenario, &args.vary, &args.set, args.samples, args.seed)?;
    if let Some(i) = args.case_of {
        return write_case(args, &def, i, out);
    }
    let schedule = plan(&cell);
    let range = shard.samples(def.sweep.runs());
    let bar = super::progress::Ticker::new(range.len() as u64, "cell runs", 1);
    let started = Instant::now();
    let rows = def.sweep.run_range(&cell, &schedule, range.clone(), &|| bar.tick())?;
    bar.finish();
    let secs = started.elapsed().as_secs_f64();
    if let Some(path) = &args.result {
        let file_rows = range.zip(&rows).map(|(index, o)| Row { index, outcome: o.clone() }).collect();
        ResultFile::new("cell", serde_json::to_value(&def)?, def.sweep.runs(), shard, file_rows)
            .write(path)
            .map_err(anyhow::Error::new)?;
    }
    let report = summarise(def.planned_makespan_s, &def.sweep, rows);
    emit(&report, Some(secs), shard, args.out.as_deref(), out)
}

/// Writes the case file that replays run `i` of the sweep (draw `i /
/// per_draw`, with the gaze cue on odd `i` when compared).
fn write_case(args: &SweepArgs, def: &CellSweepDef, i: usize, out: &Output) -> anyhow::Result<()> {
    let runs = def.sweep.runs();
    if i >= runs {
        return Err(bad_input(format!("--case-of {i}: the sweep has runs 0 to {}", runs - 1)));
    }
    let per = def.sweep.per_draw();
    let gaze = if i % per == 1 { def.sweep.gaze.map(|g| GazeSection { enabled: true, ..g }) } else { None };
    let options = draw_options(&def.sweep.draw(i / per), gaze);
    let path = super::sweep::case_path(args, &format!("cell_sample-{i}.json"))?;
    let replay = format!("recell demo --cell-only --case {}", path.display());
    let case = json!({
        "about": format!("run {i} of `recell sweep {}` (seed {}); replay: {replay}", args.scenario, args.seed),
        "cell": def.cell,
        "tasks": def.tasks,
        "options": options,
    });
    std::fs::write(&path, serde_json::to_string_pretty(&case)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let doc = json!({"sample": i, "seed": options.seed, "file": path.display().to_string(), "replay": replay});
    out.emit(&doc, || format!("run {i}: {}\n  replay: {replay}\n", path.display()))
}

/// Prints a cell sweep's summary and writes its files.
pub fn emit(
    report: &CellSweepReport,
    secs: Option<f64>,
    shard: Shard,
    dir: Option<&Path>,
    out: &Output,
) -> anyhow::Result<()> {
    let mut doc = serde_json::to_value(report)?;
    doc["shard"] = json!(shard.to_string());
    if let Some(s) = secs {
        doc["wall_s"] = json!(s);
    }
    if let Some(d) = dir {
        doc["files"] = json!(write_files(report, d)?);
    }
    out.emit(&doc, || text(report, shard))
}

fn write_files(report: &CellSweepReport, dir: &Path) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let csv = dir.join("cell_sweep.csv");
    let keys: Vec<&String> = report.ranges.campaign.keys().collect();
    let mut text = String::from(
        "seed,operator_work_scale,operator_speed_scale,skeleton_noise_m,skeleton_extra_latency_s,gaze,contacts,contacts_robot_approaching,protective_stops,stop_time_s,min_separation_m,executed_makespan_s,completed,gaze_reorders,stop_causes",
    );
    for k in &keys {
        let _ = write!(text, ",{k}");
    }
    text.push('\n');
    for s in &report.samples {
        let causes: Vec<String> = s.stops.iter().map(|st| format!("{}:{}", st.part, st.cause)).collect();
        let _ = write!(
            text,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},\"{}\"",
            s.seed,
            s.operator_work_scale,
            s.operator_speed_scale,
            s.skeleton_noise_m,
            s.skeleton_extra_latency_s,
            s.gaze,
            s.contacts,
            s.contacts_robot_approaching,
            s.protective_stops,
            s.stop_time_s,
            s.min_separation_m,
            s.executed_makespan_s,
            s.completed,
            s.gaze_reorders,
            causes.join(";").replace('"', "'")
        );
        for k in &keys {
            let _ = write!(text, ",{}", s.campaign.get(*k).map_or(String::new(), |v| v.to_string()));
        }
        text.push('\n');
    }
    std::fs::write(&csv, text).with_context(|| format!("writing {}", csv.display()))?;
    let mut files = vec![csv.display().to_string()];
    for (name, f) in [
        ("makespan", (|s: &recell_cell::sweep::SweepSample| s.executed_makespan_s) as fn(&_) -> f64),
        ("stops", |s| s.protective_stops as f64),
        ("separation", |s| s.min_separation_m),
    ] {
        let path = dir.join(format!("cell_sweep_{name}.svg"));
        let values: Vec<f64> = report.samples.iter().filter(|s| !s.gaze).map(f).collect();
        let title = format!("Whole-cell sweep: {name} (gaze cue off)");
        histogram(&path, &ChartSpec::new(&title, name, "runs"), &values, 20)
            .with_context(|| format!("writing {}", path.display()))?;
        files.push(path.display().to_string());
    }
    let seps: Vec<f64> = report.samples.iter().filter(|s| !s.gaze).map(|s| s.min_separation_m).collect();
    files.extend(super::campaign_plots::separation(dir, "cell", &seps)?);
    for (key, range, value) in varied_keys(report) {
        let points: Vec<(f64, f64)> =
            report.samples.iter().filter(|s| !s.gaze).filter_map(|s| Some((value(s)?, s.min_separation_m))).collect();
        files.push(super::campaign_plots::separation_by(dir, "cell", &key, range, &points)?);
    }
    Ok(files)
}

/// Reads one varied key's value from a run.
type KeyReader = Box<dyn Fn(&SweepSample) -> Option<f64>>;

/// Each varied key of a cell sweep (its range wider than a point), its
/// range and how to read it from a run.
fn varied_keys(report: &CellSweepReport) -> Vec<(String, [f64; 2], KeyReader)> {
    let r = &report.ranges;
    let mut keys: Vec<(String, [f64; 2], KeyReader)> = vec![
        ("operator_work_scale".into(), r.operator_work_scale, Box::new(|s| Some(s.operator_work_scale))),
        ("operator_speed_scale".into(), r.operator_speed_scale, Box::new(|s| Some(s.operator_speed_scale))),
        ("skeleton_noise_m".into(), r.skeleton_noise_m, Box::new(|s| Some(s.skeleton_noise_m))),
        ("skeleton_extra_latency_s".into(), r.skeleton_extra_latency_s, Box::new(|s| Some(s.skeleton_extra_latency_s))),
    ];
    for (k, range) in &r.campaign {
        let key = k.clone();
        keys.push((k.clone(), *range, Box::new(move |s| s.campaign.get(&key).copied())));
    }
    keys.retain(|(_, range, _)| range[1] > range[0]);
    keys
}

fn text(r: &CellSweepReport, shard: Shard) -> String {
    let arm = |a: &SweepArm| {
        let causes: Vec<String> = a.stops_by_cause.iter().map(|(k, n)| format!("{k} {n}")).collect();
        format!(
            "  gaze cue {}: {} runs, contact in {} (rate {:.4}, 95 % CI {:.4}–{:.4} Clopper–Pearson, one-sided 95 % bound {:.2e}); \
             the robot moving into the operator in {} (one-sided 95 % bound {:.2e}), \
             protective stops median {:.0} (p95 {:.0}), {:.1} per hour of cell time ({}), \
             stopped median {:.1} s, min separation min {:.3} m, p05 {:.3} m, cycle time median {:.0} s (p95 {:.0} s){}\n",
            if a.gaze { "on " } else { "off" },
            a.runs,
            a.runs_with_contact,
            a.contact.rate,
            a.contact.interval[0],
            a.contact.interval[1],
            a.contact.upper_bound,
            a.robot_approaching_contact.events,
            a.robot_approaching_contact.upper_bound,
            a.protective_stops.p50,
            a.protective_stops.p95,
            a.stops_per_hour,
            if causes.is_empty() { "none".into() } else { causes.join(", ") },
            a.stop_time_s.p50,
            a.min_separation_m.min,
            a.min_separation_m.p05,
            a.executed_makespan_s.p50,
            a.executed_makespan_s.p95,
            if a.incomplete > 0 { format!(", {} incomplete", a.incomplete) } else { String::new() }
        )
    };
    let of = if shard == Shard::WHOLE { String::new() } else { format!(", shard {shard}") };
    let mut s = format!("Whole-cell sweep (planned cycle time {:.0} s{of})\n", r.planned_makespan_s);
    s += &arm(&r.without_gaze);
    if let Some(g) = &r.with_gaze {
        s += &arm(g);
    }
    s
}
