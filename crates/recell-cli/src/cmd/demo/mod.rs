//! `recell demo`: the bundled demonstration. Each leg shows one part of the
//! cell, prints a short summary and writes its plots under the output folder.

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
    let legs: Vec<Leg> = vec![
        kin::run(&args.out, out)?,
        base::run(&args.out, out)?,
        arm::run(&args.out, out)?,
        gaze::run(&args.out, out)?,
        vision::run(&args.out, out)?,
        dynamics::run(&args.out, out)?,
        plan::run(&args.out, out)?,
    ];
    let mut doc = Map::new();
    doc.insert("out_dir".into(), Value::String(args.out.display().to_string()));
    let mut text = String::new();
    for leg in legs {
        text += &leg.summary;
        doc.insert(leg.name.into(), leg.json);
    }
    text += &format!("Plots and files are in {}/\n", args.out.display());
    out.emit(&Value::Object(doc), || text)
}
