//! `recell ros --cell cell.toml`: the cell runtime on real robots over ROS 2
//! (DDS through RustDDS; no ROS installation), through the ROS driver of
//! `recell-ros` (`cell_driver`). This module only parses the arguments and
//! prints.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::Context;
use clap::Args;
use recell_cell::plan;
use recell_ros::cell_driver::{DriverError, run_cell};
use recell_ros::stop_on_signals;
use serde_json::json;

use super::cell::load_cell;
use crate::output::{Output, bad_input};

/// Arguments of `recell ros`.
#[derive(Debug, Args)]
pub struct RosArgs {
    /// The cell file (default: the bundled Chevrolet Bolt cell).
    #[arg(long)]
    pub cell: Option<PathBuf>,
    /// Stop after this many seconds of wall time (default: until SIGINT/SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Record the run: a rosbag2 bag directory, or one MCAP file when the
    /// name ends in `.mcap`.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// The recording's form: `ros2` (rosbag2) or `foxglove` (Foxglove JSON in one MCAP file).
    #[arg(long, value_enum, default_value_t)]
    pub record_format: super::cell::RecordFormat,
    /// Only the first N tasks of the plan.
    #[arg(long)]
    pub tasks: Option<usize>,
    /// Follow a simulator's `/clock` (overrides the cell's `ros.use_sim_time`).
    #[arg(long)]
    pub use_sim_time: bool,
    /// The live view (`--live [ADDR]`).
    #[command(flatten)]
    pub live: super::live::LiveArgs,
}

/// Runs `recell ros`.
pub fn run(args: RosArgs, out: &Output) -> anyhow::Result<()> {
    let mut cell = load_cell(args.cell.as_deref())?;
    if let Some(n) = args.tasks {
        cell = cell.with_first_tasks(n).map_err(super::cell::cell_error)?;
    }
    if args.use_sim_time {
        cell.file.ros.use_sim_time = true;
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(bad_input(format!("--duration: expected a positive number of seconds, got {d}")));
    }
    out.status(&format!("ros: joining domain {} on {:?}", cell.file.ros.domain_id, cell.file.ros.interfaces));
    let stop = stop_on_signals().context("installing the signal handlers")?;
    if let Some(d) = args.duration {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_secs_f64(d));
            stop.store(true, Ordering::Relaxed);
        });
    }
    let mut live = super::live::start(&args.live, &cell, recell_live::SCENE_PERIOD_S)?;
    let schedule = plan(&cell);
    let recording = args.record.as_deref().map(|p| (p, args.record_format.form()));
    let report = run_cell(&cell, &schedule, recording, &stop, |runtime, tick| {
        let events = runtime.take_new_events().to_vec();
        for e in &events {
            eprintln!("ros: {:9.3} s {} {} {}", e.t_s, e.name(), e.task.as_deref().unwrap_or(""), e.kind);
        }
        if let Some(view) = live.as_mut() {
            view.observe(runtime, tick, &events);
        }
    })
    .map_err(|e| match e {
        DriverError::Config { .. } | DriverError::Setup(_) => bad_input(e.to_string()),
        other => anyhow::Error::new(other).context("the ROS 2 control loop"),
    })?;
    let live = live.map(super::live::LiveView::finish).transpose()?;
    let m = &report.metrics;
    let doc = json!({
        "published": report.stats.published,
        "stale_stops": m.stale_ticks,
        "controller_stops": report.stats.controller_stops,
        "rejected": report.stats.rejected,
        "driver_stops": report.stats.driver_stops,
        "tick_max_s": report.stats.tick_max_s,
        "tick_mean_s": report.stats.tick_mean_s,
        "overruns": report.stats.overruns,
        "driver_stop": report.driver_stop,
        "protective_stops": m.protective_stops,
        "tasks_done": m.tasks_done,
        "localisations": m.localisations,
        "localisation_failures": m.localisation_failures,
        "operator_reports_refused": m.refused_reports,
        "replans": m.replans,
        "phase": report.phase,
        "duration_s": report.wall_time_s,
        "cell_time_s": m.sim_time_s,
        "metrics": m,
        "recording": args.record.as_ref().map(|p| p.display().to_string()),
        "live": live,
    });
    out.emit(&doc, || {
        format!(
            "ros: {:.1} s, {} commands published ({} ticks held for stale input), ticks {:.2} ms mean, {:.2} ms longest ({} over the period), {} messages rejected, {} tasks done; {}\n",
            report.wall_time_s,
            report.stats.published,
            m.stale_ticks,
            report.stats.tick_mean_s * 1e3,
            report.stats.tick_max_s * 1e3,
            report.stats.overruns,
            report.stats.rejected,
            m.tasks_done,
            report.status
        )
    })
}
