//! `recell sweep merge FILES…`: the summary of a sweep from its shards'
//! result files, exactly the one a single run of the whole sweep prints.

use recell_campaign::result::Header;
use recell_campaign::{ResultFile, Shard, merge_partial};
use recell_sim::arm::sweep::ArmOutcome;
use recell_sim::sweep::SampleOutcome;
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::sweep::{BaseSweepDef, SweepArgs};
use super::sweep_arm::ArmSweepDef;
use super::sweep_cell::CellSweepDef;
use crate::output::{Output, bad_input};

/// Reads and merges the files as rows of `R`, with the sweep's definition
/// (with `--partial`, a sweep's samples may be missing: they are counted).
fn merged<R: Serialize + DeserializeOwned, D: DeserializeOwned>(args: &SweepArgs) -> anyhow::Result<(D, Vec<R>)> {
    let mut files = Vec::new();
    for path in &args.files {
        let f = ResultFile::<R>::read(path).map_err(|e| bad_input(e.to_string()))?;
        files.push((path.display().to_string(), f));
    }
    let (whole, missing) = if args.partial {
        merge_partial(files).map_err(|e| bad_input(e.to_string()))?
    } else {
        (recell_campaign::merge(files).map_err(|e| bad_input(e.to_string()))?, 0)
    };
    if missing > 0 {
        eprintln!(
            "partial merge: {missing} of {} samples are in no file yet; the summary covers the rest",
            whole.samples
        );
    }
    let def: D = serde_json::from_value(whole.sweep)
        .map_err(|e| bad_input(format!("{}: the sweep's definition does not read: {e}", args.files[0].display())))?;
    Ok((def, whole.rows.into_iter().map(|r| r.outcome).collect()))
}

/// Runs `recell sweep merge`.
pub fn run(args: &SweepArgs, out: &Output) -> anyhow::Result<()> {
    let first = args.files.first().ok_or_else(|| bad_input("recell sweep merge: give the shards' result files"))?;
    let kind = Header::read(first).map_err(|e| bad_input(e.to_string()))?.kind;
    let dir = args.out.as_deref();
    match kind.as_str() {
        "base" => {
            let (def, rows): (BaseSweepDef, Vec<SampleOutcome>) = merged(args)?;
            let report = recell_sim::sweep::summarise(&def.scenario_name, def.supervisor_enabled, &def.vary, rows);
            super::sweep::emit_base(&report, None, Shard::WHOLE, dir, None, out)
        }
        "arm" => {
            let (def, rows): (ArmSweepDef, Vec<ArmOutcome>) = merged(args)?;
            let report = recell_sim::arm::sweep::summarise(&def.scenario_name, &def.vary, rows);
            super::sweep_arm::emit(&report, None, Shard::WHOLE, dir, out)
        }
        "cell" => {
            let (def, rows): (CellSweepDef, Vec<recell_cell::sweep::SweepSample>) = merged(args)?;
            let report = recell_cell::sweep::summarise(def.planned_makespan_s, &def.sweep, rows);
            super::sweep_cell::emit(&report, None, Shard::WHOLE, dir, out)
        }
        other => Err(bad_input(format!("{}: unknown sweep kind `{other}`", first.display()))),
    }
}
