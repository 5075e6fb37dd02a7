//! `recell demo`: the bundled demonstration. First the whole cell: the
//! Chevrolet Bolt plan executed in the simulator (base, localisation, arm
//! with repulsion and SSM, the operator doing the human tasks), with its
//! report, recording and plots. Then one leg per part of the cell, each with
//! a short summary and its plots under the output folder.

mod arm;
mod base;
mod dynamics;
mod gaze;
mod kin;
mod plan;
mod vision;

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use serde_json::{Map, Value};

use crate::output::Output;

/// Arguments of `recell demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Folder for the plots and files the demo writes.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// A cell file instead of the bundled Chevrolet Bolt cell.
    #[arg(long)]
    pub cell: Option<PathBuf>,
    /// Seed of the simulation's noise (default: the cell file's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Inject a fault (repeatable): `skeleton-dropout=FROM..TO`,
    /// `skeleton-latency=S`, `marker-loss=FROM..TO`, `pose-jump=T,DX,DY,DURATION`,
    /// `cmd-unread=FROM..TO`.
    #[arg(long, value_name = "KIND=VALUE")]
    pub fault: Vec<String>,
    /// Only the whole cell, not the legs of the parts.
    #[arg(long)]
    pub cell_only: bool,
    /// The recording's form: `ros2` (a rosbag2 bag directory `run`) or
    /// `foxglove` (Foxglove JSON in `run.mcap`).
    #[arg(long, value_enum, default_value_t)]
    pub record_format: super::cell::RecordFormat,
    /// A case file of `recell falsify` (`cell_worst.json`: the run's
    /// options, faults and behaviours, and the tasks): replays that run.
    #[arg(long)]
    pub case: Option<PathBuf>,
    /// The live view of the whole-cell run (`--live [ADDR]`).
    #[command(flatten)]
    pub live: super::live::LiveArgs,
    /// With --live, run the simulation at this multiple of real time so
    /// that a viewer can follow (scenes go out every 0.1 s of wall time).
    #[arg(long, default_value_t = 1.0, requires = "live")]
    pub live_rate: f64,
    /// With --live, hold the run until a viewer subscribes to
    /// /recell/events (at most 10 minutes), so that it sees the run from
    /// its start.
    #[arg(long, requires = "live")]
    pub live_wait: bool,
}

/// The longest `--live-wait` waits for a viewer, s.
const LIVE_WAIT_S: f64 = 600.0;

/// A whole-cell case file: the options of one run and the part of the plan it ran.
#[derive(Debug, serde::Deserialize)]
struct CaseFile {
    /// The cell file (None: the bundled cell or `--cell`).
    cell: Option<PathBuf>,
    /// Only the first N tasks.
    tasks: Option<usize>,
    /// The run's options.
    options: recell_cell::SimOptions,
}

/// What one leg of the demo produced.
pub struct Leg {
    /// Key of the leg in the JSON document.
    pub name: &'static str,
    /// Machine-readable results.
    pub json: Value,
    /// Lines for people.
    pub summary: String,
}

/// Runs every leg in order and prints their summaries (or one JSON document).
pub fn run(args: DemoArgs, out: &Output) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let case: Option<CaseFile> = match &args.case {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            Some(
                serde_json::from_str(&text)
                    .map_err(|e| crate::output::bad_input(format!("{}: {e}", path.display())))?,
            )
        }
        None => None,
    };
    let cell_file = args.cell.as_deref().or(case.as_ref().and_then(|c| c.cell.as_deref()));
    let mut cell = super::cell::load_cell(cell_file)?;
    let options = match case {
        Some(c) => {
            if let Some(n) = c.tasks {
                cell = cell.with_first_tasks(n).map_err(super::cell::cell_error)?;
            }
            let mut o = c.options;
            o.keep_samples = true;
            o.seed = args.seed.or(o.seed);
            o
        }
        None => recell_cell::SimOptions {
            seed: args.seed,
            faults: super::cell::parse_faults(&args.fault)?,
            ..recell_cell::SimOptions::default()
        },
    };
    let mut pacer = recell_live::Pacer::new(args.live_rate).map_err(super::live::live_error)?;
    let mut live = super::live::start(&args.live, &cell, recell_live::SCENE_PERIOD_S * args.live_rate)?;
    if let Some(view) = &live
        && args.live_wait
    {
        eprintln!("live: waiting for a viewer to subscribe to {} on {}", recell_live::topics::EVENTS, view.url());
        if !view.wait_for_viewer(LIVE_WAIT_S) {
            return Err(anyhow::anyhow!("--live-wait: no viewer subscribed within {LIVE_WAIT_S} s"));
        }
    }
    let files =
        super::cell::run_cell_observed(&cell, &options, args.record_format, &args.out, out, &mut |runtime, tick| {
            if let Some(view) = live.as_mut() {
                pacer.wait(runtime.metrics().sim_time_s);
                let events = runtime.take_new_events().to_vec();
                view.observe(runtime, tick, &events);
            }
        })?;
    let live_json = live.map(super::live::LiveView::finish).transpose()?;
    let mut doc = match super::cell::run_json(&files) {
        Value::Object(m) => m,
        _ => Map::new(),
    };
    if let Some(j) = live_json {
        doc.insert("live".into(), j);
    }
    doc.insert("out_dir".into(), Value::String(args.out.display().to_string()));
    let mut text = super::cell::run_text(&files);
    let legs: Vec<Leg> = if args.cell_only {
        Vec::new()
    } else {
        vec![
            kin::run(&args.out, out)?,
            base::run(&args.out, out)?,
            arm::run(&args.out, out)?,
            gaze::run(&args.out, out)?,
            vision::run(&args.out, out)?,
            dynamics::run(&args.out, out)?,
            plan::run(&args.out, out)?,
        ]
    };
    let mut leg_doc = Map::new();
    for leg in legs {
        text += &leg.summary;
        leg_doc.insert(leg.name.into(), leg.json);
    }
    doc.insert("legs".into(), Value::Object(leg_doc));
    text += &format!("Plots and files are in {}/\n", args.out.display());
    out.emit(&Value::Object(doc), || text)
}
