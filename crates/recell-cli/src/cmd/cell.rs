//! The whole cell from the command line: the simulated run behind `recell
//! demo` and `recell replay` (a report from a recording alone); the
//! whole-cell sweep is in [`super::sweep_cell`].

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use recell_cell::cell::{Cell, CellError};
use recell_cell::log::{CellLog, CellMetrics, RecordingForm};
use recell_cell::run::simulate_observed;
use recell_cell::{CellOutput, CellRuntime, Faults, SimOptions, plan};
use recell_io::plot::{ChartSpec, Series};
use serde_json::{Value, json};

use crate::output::{Output, bad_input};

/// A cell-file error as bad input (exit 2) unless the file could not be read.
pub fn cell_error(e: CellError) -> anyhow::Error {
    match e {
        CellError::Io { .. } => anyhow::Error::new(e),
        other => bad_input(other.to_string()),
    }
}

/// The bundled cell or a cell file.
pub fn load_cell(path: Option<&Path>) -> anyhow::Result<Cell> {
    match path {
        None => Cell::bundled().map_err(cell_error),
        Some(p) => Cell::load(p).map_err(cell_error),
    }
}

/// The form of a recording (`--record-format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum RecordFormat {
    /// ROS 2 as rosbag2 writes it: a bag directory (or one `.mcap` file),
    /// CDR messages with `ros2msg` schemas; `ros2 bag play`, Foxglove and
    /// the Python readers open it.
    #[default]
    Ros2,
    /// Foxglove schemas and JSON channels in one MCAP file.
    Foxglove,
}

impl RecordFormat {
    /// The recorder's form.
    pub fn form(self) -> RecordingForm {
        match self {
            RecordFormat::Ros2 => RecordingForm::Ros2,
            RecordFormat::Foxglove => RecordingForm::FoxgloveJson,
        }
    }
}

/// What a simulated cell run wrote.
pub struct CellRunFiles {
    /// The metrics.
    pub metrics: CellMetrics,
    /// The HTML report.
    pub report: PathBuf,
    /// The recording: the bag directory `run` (ROS 2) or `run.mcap` (Foxglove JSON).
    pub recording: PathBuf,
    /// Plots (SVG).
    pub plots: Vec<PathBuf>,
}

/// Plans and simulates a cell, writes the recording (the bag directory
/// `run`, or `run.mcap` in the Foxglove form), `report.html` and the plots
/// into `dir`. A bag an earlier run left in `dir/run` is replaced.
pub fn run_cell(
    cell: &Cell,
    options: &SimOptions,
    format: RecordFormat,
    dir: &Path,
    out: &Output,
) -> anyhow::Result<CellRunFiles> {
    run_cell_observed(cell, options, format, dir, out, &mut |_, _| {})
}

/// [`run_cell`], with `observer` called after every tick (the live view).
pub fn run_cell_observed(
    cell: &Cell,
    options: &SimOptions,
    format: RecordFormat,
    dir: &Path,
    out: &Output,
    observer: &mut dyn FnMut(&mut CellRuntime, &CellOutput),
) -> anyhow::Result<CellRunFiles> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    out.status("cell: planning the disassembly");
    let schedule = plan(cell);
    out.status(&format!(
        "cell: simulating the plan ({:.0} s of cell time, {} tasks)",
        schedule.makespan_s,
        cell.instance.tasks.len()
    ));
    let recording = match format {
        RecordFormat::Ros2 => {
            let bag = dir.join("run");
            for old in ["metadata.yaml", "run_0.mcap"] {
                let file = bag.join(old);
                if file.exists() {
                    std::fs::remove_file(&file).with_context(|| format!("removing the earlier {}", file.display()))?;
                }
            }
            bag
        }
        RecordFormat::Foxglove => dir.join("run.mcap"),
    };
    let run = simulate_observed(cell, &schedule, options, Some((&recording, format.form())), observer)
        .with_context(|| format!("simulating the cell (recording {})", recording.display()))?;
    let report = dir.join("report.html");
    recell_io::report::write_html(&report, &run.log.report())
        .with_context(|| format!("writing {}", report.display()))?;
    let plots = write_plots(&run.log, dir)?;
    Ok(CellRunFiles { metrics: run.metrics, report, recording, plots })
}

/// The separation and clearance plots as SVG files.
fn write_plots(log: &CellLog, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let r = log.report();
    let mut files = Vec::new();
    for (i, p) in r.plots.iter().enumerate() {
        let name =
            ["separation", "arm_base_separation", "table_clearance", "repulsion"].get(i).copied().unwrap_or("plot");
        let path = dir.join(format!("cell_{name}.svg"));
        let series: Vec<Series> = p
            .series
            .iter()
            .map(|(label, pts)| Series::line(label.clone(), pts.iter().map(|q| (q[0], q[1])).collect()))
            .collect();
        let y_label = format!("[{}]", p.unit);
        let spec = ChartSpec { size: (1400, 500), ..ChartSpec::new(&p.title, "time [s]", &y_label) };
        recell_io::plot::line_chart(&path, &spec, &series).with_context(|| format!("writing {}", path.display()))?;
        files.push(path);
    }
    let gantt = dir.join("cell_gantt.svg");
    write_gantt(log, &gantt)?;
    files.push(gantt);
    Ok(files)
}

fn write_gantt(log: &CellLog, path: &Path) -> anyhow::Result<()> {
    use recell_io::gantt::{GanttBar, GanttCategory, GanttRow, gantt_chart};
    let categories = vec![
        GanttCategory { name: "human".into(), color: (204, 121, 167) },
        GanttCategory { name: "robot".into(), color: (0, 114, 178) },
    ];
    let mut rows: Vec<GanttRow> = Vec::new();
    for (label, tasks) in [("planned", &log.planned), ("executed", &log.executed)] {
        for (k, agent) in ["human", "robot"].iter().enumerate() {
            rows.push(GanttRow {
                name: format!("{agent} ({label})"),
                bars: tasks
                    .iter()
                    .filter(|t| t.agent == *agent)
                    .map(|t| GanttBar { start: t.start_s, end: t.end_s, category: k, label: t.task.clone() })
                    .collect(),
            });
        }
    }
    let spec = ChartSpec {
        size: (1400, 220 + 70 * rows.len() as u32),
        ..ChartSpec::new("Planned vs executed", "time [s]", "")
    };
    gantt_chart(path, &spec, &categories, &rows).with_context(|| format!("writing {}", path.display()))
}

/// The JSON of a cell run.
pub fn run_json(files: &CellRunFiles) -> Value {
    let m = &files.metrics;
    json!({
        "planned_makespan_s": m.planned_makespan_s,
        "executed_makespan_s": m.executed_makespan_s,
        "completed": m.completed,
        "tasks_done": m.tasks_done,
        "tasks_total": m.tasks_total,
        "contacts": m.contacts,
        "protective_stops": m.protective_stops,
        "stop_time_s": m.stop_time_s,
        "min_separation_m": m.min_separation_m,
        "near_misses": m.near_misses,
        "localisations": m.localisations,
        "max_target_error_mm": m.max_target_error_mm,
        "max_odometry_error_mm": m.max_odometry_error_mm,
        "min_table_clearance_m": m.min_table_clearance_m,
        "report": files.report.display().to_string(),
        "recording": files.recording.display().to_string(),
        "plots": files.plots.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "metrics": m,
    })
}

/// The summary lines of a cell run.
pub fn run_text(files: &CellRunFiles) -> String {
    let m = &files.metrics;
    let gap = 100.0 * (m.executed_makespan_s - m.planned_makespan_s) / m.planned_makespan_s.max(1e-9);
    format!(
        "Cell — {}: {} of {} tasks done{}\n  \
         cycle time planned {:.0} s, executed {:.0} s ({gap:+.1} %)\n  \
         contacts {}, protective stops {} ({:.1} s stopped), minimum separation {:.3} m, near misses {}\n  \
         {} localisations from the table markers: arm target error ≤ {:.1} mm (base pose alone: ≤ {:.1} mm)\n  \
         report {}\n  recording {}\n",
        m.cell,
        m.tasks_done,
        m.tasks_total,
        if m.completed { "" } else { " (INCOMPLETE)" },
        m.planned_makespan_s,
        m.executed_makespan_s,
        m.contacts,
        m.protective_stops,
        m.stop_time_s,
        m.min_separation_m,
        m.near_misses,
        m.localisations,
        m.max_target_error_mm,
        m.max_odometry_error_mm,
        files.report.display(),
        files.recording.display(),
    )
}

/// Arguments of `recell replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording: a bag directory (`run` of a cell run) or an MCAP
    /// file, ROS 2 or Foxglove JSON.
    pub recording: PathBuf,
    /// Folder for the rebuilt report and plots.
    #[arg(long)]
    pub out: PathBuf,
}

/// `recell replay`: the report and plots from a recording alone.
pub fn replay(args: ReplayArgs, out: &Output) -> anyhow::Result<()> {
    let log = match CellLog::from_recording(&args.recording) {
        Ok(l) => l,
        Err(recell_cell::log::ReplayError::Recording(recell_io::recording::RecordingError::Io { path, source })) => {
            return Err(anyhow::anyhow!("{path}: {source}"));
        }
        Err(e) => return Err(bad_input(e.to_string())),
    };
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let report = args.out.join("report.html");
    recell_io::report::write_html(&report, &log.report()).with_context(|| format!("writing {}", report.display()))?;
    let plots = write_plots(&log, &args.out)?;
    let doc = json!({
        "recording": args.recording.display().to_string(),
        "report": report.display().to_string(),
        "plots": plots.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "samples": log.samples.len(),
        "events": log.events.len(),
        "tasks": log.executed.len(),
        "complete": log.metrics.is_some(),
        "truncated": log.truncated,
        "metrics": log.metrics,
    });
    out.emit(&doc, || {
        format!(
            "Replayed {}: {} samples, {} events, {} tasks{}{}\n  report {}\n",
            args.recording.display(),
            log.samples.len(),
            log.events.len(),
            log.executed.len(),
            if log.metrics.is_some() { "" } else { " (the run did not finish: no metrics)" },
            log.truncated.as_ref().map_or(String::new(), |c| format!("; the file is cut short ({c})")),
            report.display()
        )
    })
}

/// Parses `--fault` specs into [`Faults`]: `skeleton-dropout=FROM..TO`,
/// `skeleton-latency=S`, `marker-loss=FROM..TO`, `pose-jump=T,DX,DY,DURATION`,
/// `cmd-unread=FROM..TO` (times in s, offsets in m).
pub fn parse_faults(specs: &[String]) -> anyhow::Result<Faults> {
    let mut f = Faults::default();
    for spec in specs {
        let (key, value) =
            spec.split_once('=').ok_or_else(|| bad_input(format!("--fault {spec}: expected KIND=VALUE")))?;
        let num = |s: &str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| bad_input(format!("--fault {spec}: '{s}' is not a number")))
        };
        let window = |v: &str| -> anyhow::Result<[f64; 2]> {
            let (a, b) = v.split_once("..").ok_or_else(|| bad_input(format!("--fault {spec}: expected FROM..TO")))?;
            let w = [num(a)?, num(b)?];
            if w[0] > w[1] {
                return Err(bad_input(format!("--fault {spec}: FROM is after TO")));
            }
            Ok(w)
        };
        match key {
            "skeleton-dropout" => f.skeleton_dropouts.push(window(value)?),
            "skeleton-latency" => f.skeleton_extra_latency_s = num(value)?.max(0.0),
            "marker-loss" => f.marker_loss.push(window(value)?),
            "cmd-unread" => f.base_commands_unread.push(window(value)?),
            "pose-jump" => {
                let v: Vec<f64> = value.split(',').map(num).collect::<anyhow::Result<_>>()?;
                let [t_s, dx_m, dy_m, duration_s] = v[..] else {
                    return Err(bad_input(format!("--fault {spec}: expected pose-jump=T,DX,DY,DURATION")));
                };
                f.pose_jumps.push(recell_cell::PoseJump { t_s, dx_m, dy_m, duration_s });
            }
            other => {
                return Err(bad_input(format!(
                    "--fault {other}: unknown (skeleton-dropout, skeleton-latency, marker-loss, pose-jump, cmd-unread)"
                )));
            }
        }
    }
    Ok(f)
}
