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
    let cell = super::cell::load_cell(args.cell.as_deref())?;
    let options = recell_cell::SimOptions {
        seed: args.seed,
        faults: super::cell::parse_faults(&args.fault)?,
        ..recell_cell::SimOptions::default()
    };
    let files = super::cell::run_cell(&cell, &options, args.record_format, &args.out, out)?;
    let mut doc = match super::cell::run_json(&files) {
        Value::Object(m) => m,
        _ => Map::new(),
    };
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
