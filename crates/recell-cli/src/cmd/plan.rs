//! `recell plan`: who does which disassembly step, and when (chapter 2).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use recell_io::gantt::{GanttBar, GanttCategory, GanttRow, LabelledPoint, Region, gantt_chart, region_scatter};
use recell_io::plot::{ChartSpec, histogram};
use recell_plan::generate::{SyntheticSpec, synthetic};
use recell_plan::{
    AgentKind, CellSpec, Instance, OptimizeOptions, PlanError, Schedule, TaskSpec, bundled, io, lower_bound, optimize,
    random_search, validate,
};
use serde_json::{Value, json};

use crate::output::{Output, bad_input};

/// Scheduling method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// The dissertation's randomised list scheduling, best of `--runs`.
    Random,
    /// Simulated annealing on orders and assignments (starts from random runs).
    Optimize,
}

/// Arguments of `recell plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// Task table: .csv, .xlsx (or .xls/.ods) or .toml (default: the bundled Chevrolet Bolt 2017 table).
    #[arg(long)]
    pub tasks: Option<PathBuf>,
    /// Cell file (.toml): zones with coordinates and agents (default: the bundled cell).
    #[arg(long)]
    pub cell: Option<PathBuf>,
    /// Use a synthetic pack of this many tasks instead of a task table and cell.
    #[arg(long, conflicts_with_all = ["tasks", "cell"])]
    pub synthetic: Option<usize>,
    /// Number of operators (repeats the cell's first human; with --synthetic, the team size).
    #[arg(long)]
    pub humans: Option<usize>,
    /// Number of robots (repeats the cell's first robot; with --synthetic, the team size).
    #[arg(long)]
    pub robots: Option<usize>,
    /// Scheduling method.
    #[arg(long, value_enum, default_value = "optimize")]
    pub method: Method,
    /// Random list-scheduling runs (the random method, and the histogram for both methods).
    #[arg(long, default_value_t = 10_000)]
    pub runs: u64,
    /// Seed of every random stream.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Optimiser wall-time cap, s.
    #[arg(long, default_value_t = 2.0)]
    pub time_limit: f64,
    /// Optimiser annealing iterations per chain (fixes the result for a seed).
    #[arg(long)]
    pub iterations: Option<u64>,
    /// Write the fully resolved instance as JSON to this file (for other solvers).
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// Folder for the Gantt chart, the makespan histogram and the NA–TAA plot.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// What a planning run produced.
pub struct PlanOutcome {
    /// The instance planned.
    pub instance: Instance,
    /// The chosen schedule.
    pub schedule: Schedule,
    /// JSON document (`recell plan --json`).
    pub json: Value,
    /// Makespans of the random runs.
    pub random_makespans_s: Vec<f64>,
}

/// Every planning-input problem (unreadable file included) is bad input: exit 2.
fn plan_error(e: PlanError) -> anyhow::Error {
    bad_input(e.to_string())
}

/// Copies the first agent of `kind` until there are `count` of that kind.
fn set_team(cell: &mut CellSpec, kind: AgentKind, count: usize) -> anyhow::Result<()> {
    let template = cell
        .agents
        .iter()
        .find(|a| a.kind == kind)
        .cloned()
        .ok_or_else(|| bad_input(format!("--{}s: the cell has no {kind} to copy", kind.name())))?;
    cell.agents.retain(|a| a.kind != kind);
    for k in 0..count {
        let mut a = template.clone();
        if count > 1 {
            a.id = format!("{}{}", template.id, k + 1);
        }
        cell.agents.push(a);
    }
    Ok(())
}

/// Loads the instance the arguments describe; errors name the file, row and field.
pub fn load_instance(args: &PlanArgs) -> anyhow::Result<Instance> {
    for (flag, n) in [("--humans", args.humans), ("--robots", args.robots)] {
        if let Some(n) = n {
            recell_core::limits::check_count(flag, n as u64, 0, 1000, None).map_err(|e| bad_input(e.to_string()))?;
        }
    }
    let mut origins = recell_plan::Origins::default();
    let (tasks, mut cell): (Vec<TaskSpec>, CellSpec) = if let Some(n) = args.synthetic {
        recell_core::limits::check_count("--synthetic", n as u64, 1, recell_plan::model::MAX_ITEMS as u64, None)
            .map_err(|e| bad_input(e.to_string()))?;
        synthetic(&SyntheticSpec::new(n, args.humans.unwrap_or(2), args.robots.unwrap_or(2), args.seed))
    } else {
        let tasks = match &args.tasks {
            Some(p) => {
                let table = io::load_task_table(p).map_err(plan_error)?;
                origins.tasks_file = table.source;
                origins.task_rows = table.rows;
                table.tasks
            }
            None => bundled::bolt_tasks(),
        };
        let cell = match &args.cell {
            Some(p) => {
                let text = io::read_text(p).map_err(plan_error)?;
                let source = p.display().to_string();
                io::cell_origins(&mut origins, &source, &text);
                io::cell_from_toml_str(&source, &text).map_err(plan_error)?
            }
            None => bundled::bolt_cell(),
        };
        (tasks, cell)
    };
    if args.synthetic.is_none() {
        if let Some(h) = args.humans {
            set_team(&mut cell, AgentKind::Human, h)?;
        }
        if let Some(r) = args.robots {
            set_team(&mut cell, AgentKind::Robot, r)?;
        }
        // Copied agents have no line of their own.
        if args.humans.is_some() || args.robots.is_some() {
            origins.agent_rows.clear();
        }
    }
    Instance::new_located(&tasks, &cell, &origins).map_err(plan_error)
}

fn progress_bar(len: u64, out_is_json: bool, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    if out_is_json || !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({eta})") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

/// Plans `inst`: random runs, then the chosen method; validates the result.
pub fn plan(inst: Instance, args: &PlanArgs, json_mode: bool) -> anyhow::Result<PlanOutcome> {
    recell_core::limits::DURATION_S.check("--time-limit", args.time_limit).map_err(|e| bad_input(e.to_string()))?;
    // Every run's makespan is kept for the histogram: 10⁷ runs are 80 MB.
    let runs = recell_core::limits::check_count("--runs", args.runs.max(1), 1, 10_000_000, None)
        .map_err(|e| bad_input(e.to_string()))?;
    let bar = progress_bar(runs, json_mode, "random list scheduling");
    let rnd = random_search(&inst, runs, args.seed, &|d| bar.set_position(d));
    bar.finish_and_clear();
    let bound = lower_bound(&inst);
    let mean = rnd.makespans_s.iter().sum::<f64>() / rnd.makespans_s.len() as f64;
    let worst = rnd.makespans_s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let random_json = json!({
        "runs": runs,
        "best_s": rnd.best.makespan_s,
        "mean_s": mean,
        "worst_s": worst,
        "best_run": rnd.best_run,
    });
    let (schedule, method, optimizer_json) = match args.method {
        Method::Random => (rnd.best.clone(), "random", Value::Null),
        Method::Optimize => {
            let mut opts = OptimizeOptions {
                seed: args.seed,
                time_limit: Some(Duration::from_secs_f64(args.time_limit)),
                ..OptimizeOptions::default()
            };
            if let Some(it) = args.iterations {
                opts.iterations = it;
            }
            let spinner = progress_bar(0, json_mode, "optimising");
            spinner.enable_steady_tick(Duration::from_millis(200));
            let res = optimize(&inst, &opts);
            spinner.finish_and_clear();
            // Never report worse than the random runs already made.
            let best = if rnd.best.makespan_s < res.best.makespan_s { rnd.best.clone() } else { res.best.clone() };
            let j = json!({
                "evaluations": res.evaluations,
                "elapsed_s": res.elapsed.as_secs_f64(),
                "stopped_by_time_limit": res.stopped_by_time_limit,
                "chains": opts.chains,
                "iterations_per_chain": opts.iterations,
            });
            (best, "optimize", j)
        }
    };
    if let Err(violations) = validate(&inst, &schedule) {
        let lines: Vec<String> = violations.iter().map(|v| v.to_string()).collect();
        anyhow::bail!("internal error: the schedule breaks the model: {}", lines.join("; "));
    }
    let mut json = serde_json::to_value(schedule.report(&inst, method, bound.value_s))?;
    let gap = if schedule.makespan_s > 0.0 { (schedule.makespan_s - bound.value_s) / schedule.makespan_s } else { 0.0 };
    if let Value::Object(m) = &mut json {
        m.insert("gap_to_bound".into(), json!(gap));
        m.insert("lower_bound".into(), serde_json::to_value(bound)?);
        m.insert("random".into(), random_json);
        if !optimizer_json.is_null() {
            m.insert("optimizer".into(), optimizer_json);
        }
        m.insert("tasks".into(), json!(inst.tasks.len()));
    }
    Ok(PlanOutcome { instance: inst, schedule, json, random_makespans_s: rnd.makespans_s })
}

/// Human summary of a schedule: makespan, bound, per agent the task list.
pub fn summary(o: &PlanOutcome) -> String {
    let inst = &o.instance;
    let j = &o.json;
    let mut s = format!(
        "Plan ({}, {} tasks, {} agents): makespan {:.1} s, lower bound {:.1} s (gap {:.1} %); random best of {} runs {:.1} s\n",
        j["method"].as_str().unwrap_or(""),
        inst.tasks.len(),
        inst.agents.len(),
        o.schedule.makespan_s,
        j["lower_bound_s"].as_f64().unwrap_or(0.0),
        100.0 * j["gap_to_bound"].as_f64().unwrap_or(0.0),
        j["random"]["runs"],
        j["random"]["best_s"].as_f64().unwrap_or(0.0),
    );
    for (a, seq) in o.schedule.agents.iter().enumerate() {
        let t = o.schedule.totals(a);
        let ids: Vec<&str> = seq.tasks.iter().map(|x| inst.tasks[x.task].id.as_str()).collect();
        s += &format!(
            "  {:<10} ({}) busy {:.0} s, travel {:.0} s, tool change {:.0} s, stopped {:.0} s, idle {:.0} s\n",
            inst.agents[a].id, inst.agents[a].kind, t.busy_s, t.travel_s, t.tool_change_s, t.blocked_s, t.idle_s
        );
        let list =
            if ids.len() > 60 { format!("{} … ({} tasks)", ids[..60].join(" "), ids.len()) } else { ids.join(" ") };
        s += &format!("             {list}\n");
    }
    s
}

/// Writes the Gantt chart (fig. 2.7): per agent, work in zones shared with the
/// other kind (red), work in unshared zones (green), zone stops (white), travel
/// and tool changes (grey).
pub fn write_gantt(inst: &Instance, schedule: &Schedule, path: &Path, title: &str) -> anyhow::Result<()> {
    let mut used_by = vec![[false; 2]; inst.zones.len()];
    for (a, seq) in schedule.agents.iter().enumerate() {
        for t in &seq.tasks {
            used_by[inst.tasks[t.task].zone][inst.agents[a].kind.index()] = true;
        }
    }
    let categories = vec![
        GanttCategory { name: "work, zone shared by human and robot".into(), color: (213, 50, 40) },
        GanttCategory { name: "work, zone not shared".into(), color: (60, 170, 90) },
        GanttCategory { name: "stopped (zone occupied)".into(), color: (255, 255, 255) },
        GanttCategory { name: "travel and tool change".into(), color: (170, 170, 170) },
    ];
    let rows: Vec<GanttRow> = schedule
        .agents
        .iter()
        .enumerate()
        .map(|(a, seq)| {
            let mut bars = Vec::new();
            let mut prev_end = 0.0;
            for t in &seq.tasks {
                let setup = t.travel_s + t.tool_change_s;
                if setup > 0.0 {
                    bars.push(GanttBar { start: prev_end, end: prev_end + setup, category: 3, label: String::new() });
                }
                if t.blocked_s > 0.0 {
                    bars.push(GanttBar {
                        start: t.start_s - t.blocked_s,
                        end: t.start_s,
                        category: 2,
                        label: String::new(),
                    });
                }
                let shared = used_by[inst.tasks[t.task].zone] == [true, true];
                bars.push(GanttBar {
                    start: t.start_s,
                    end: t.end_s,
                    category: if shared { 0 } else { 1 },
                    label: inst.tasks[t.task].id.clone(),
                });
                prev_end = t.end_s;
            }
            GanttRow { name: inst.agents[a].id.clone(), bars }
        })
        .collect();
    let spec = ChartSpec { size: (1400, 220 + 70 * rows.len() as u32), ..ChartSpec::new(title, "time [s]", "") };
    gantt_chart(path, &spec, &categories, &rows).with_context(|| format!("writing {}", path.display()))
}

/// Writes the Gantt chart, the makespan histogram of the random runs
/// (fig. 2.6) and, when the tasks carry NA and TAA, the NA–TAA plot
/// (fig. 2.5). Returns the paths written.
pub fn write_plots(o: &PlanOutcome, dir: &Path, prefix: &str) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = Vec::new();
    let gantt = dir.join(format!("{prefix}gantt.svg"));
    let title = format!("Disassembly schedule, makespan {:.0} s", o.schedule.makespan_s);
    write_gantt(&o.instance, &o.schedule, &gantt, &title)?;
    written.push(gantt.display().to_string());
    let hist = dir.join(format!("{prefix}makespan_histogram.svg"));
    let title = format!("Makespans of {} random list schedules", o.random_makespans_s.len());
    histogram(&hist, &ChartSpec::new(&title, "makespan [s]", "runs"), &o.random_makespans_s, 40)
        .with_context(|| format!("writing {}", hist.display()))?;
    written.push(hist.display().to_string());
    let points: Vec<LabelledPoint> = o
        .instance
        .tasks
        .iter()
        .filter_map(|t| Some(LabelledPoint { x: t.taa?, y: t.na?, label: t.id.clone() }))
        .collect();
    if !points.is_empty() {
        let scatter = dir.join(format!("{prefix}na_taa.svg"));
        let region = Region { x: (0.0, 100.0), y: (0.0, 100.0), name: "automate: NA > 0 and TAA > 0".into() };
        region_scatter(
            &scatter,
            &ChartSpec::new("Necessity (NA) and technical ability (TAA) to automate", "TAA", "NA"),
            (-100.0, 100.0),
            (-100.0, 100.0),
            &region,
            &points,
        )
        .with_context(|| format!("writing {}", scatter.display()))?;
        written.push(scatter.display().to_string());
    }
    Ok(written)
}

/// Runs `recell plan`.
pub fn run(args: PlanArgs, out: &Output, json_mode: bool) -> anyhow::Result<()> {
    let inst = load_instance(&args)?;
    if let Some(path) = &args.export {
        let doc = serde_json::to_string_pretty(&recell_plan::export::export(&inst))?;
        std::fs::write(path, doc).with_context(|| format!("writing {}", path.display()))?;
        out.status(&format!("instance written to {}", path.display()));
    }
    let mut outcome = plan(inst, &args, json_mode)?;
    if let Some(dir) = &args.out {
        let plots = write_plots(&outcome, dir, "plan_")?;
        if let Value::Object(m) = &mut outcome.json {
            m.insert("plots".into(), json!(plots));
        }
    }
    let text = summary(&outcome);
    out.emit(&outcome.json, || text)
}
