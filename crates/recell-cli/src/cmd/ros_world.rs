//! `recell ros-world`: the simulated cell (robot drivers, sensors, marker
//! camera, operator) on ROS 2, for `recell ros --use-sim-time` to control in
//! lockstep (`recell-ros`'s `world_driver`). This module only parses the
//! arguments and prints.

use std::path::PathBuf;

use clap::Args;
use recell_cell::SimOptions;
use recell_ros::cell_driver::DriverError;
use recell_ros::world_driver::run_world;

use super::cell::load_cell;
use crate::output::{Output, bad_input};

/// Arguments of `recell ros-world`.
#[derive(Debug, Args)]
pub struct RosWorldArgs {
    /// The cell file (default: the bundled Chevrolet Bolt cell).
    #[arg(long)]
    pub cell: Option<PathBuf>,
    /// Only the first N tasks of the plan.
    #[arg(long)]
    pub tasks: Option<usize>,
    /// Seed of the sensors' noise (default: the cell's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Simulate until this time, s.
    #[arg(long)]
    pub until: f64,
}

/// Runs `recell ros-world`.
pub fn run(args: RosWorldArgs, out: &Output) -> anyhow::Result<()> {
    let mut cell = load_cell(args.cell.as_deref())?;
    if let Some(n) = args.tasks {
        cell = cell.with_first_tasks(n).map_err(super::cell::cell_error)?;
    }
    if !(args.until.is_finite() && args.until > 0.0 && args.until <= cell.file.sim.max_time_s) {
        return Err(bad_input(format!(
            "--until: expected a time in (0, {}] s (the cell's sim.max_time_s), got {}",
            cell.file.sim.max_time_s, args.until
        )));
    }
    let options = SimOptions { seed: args.seed, ..SimOptions::default() };
    out.status(&format!("ros-world: simulating {} until {:.1} s over ROS 2", cell.file.name, args.until));
    let report = run_world(&cell, &options, args.until).map_err(|e| match e {
        DriverError::Config { .. } | DriverError::Setup(_) => bad_input(e.to_string()),
        other => anyhow::Error::new(other),
    })?;
    out.emit(&report, || {
        format!(
            "ros-world: {} ticks, {:.1} s simulated in {:.1} s, {} images; operator {}\n",
            report.ticks,
            report.sim_time_s,
            report.wall_time_s,
            report.images,
            if report.operator_done { "done" } else { "not done" }
        )
    })
}
