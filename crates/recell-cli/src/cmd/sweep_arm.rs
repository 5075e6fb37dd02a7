//! `recell sweep franka-…`: sweeps and fault campaigns of an arm scenario
//! (operator behaviours and faults as varied keys; see
//! [`recell_sim::arm::sweep`]), sharded like every sweep.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use recell_campaign::{ResultFile, Row, Shard};
use recell_sim::Source;
use recell_sim::arm::sweep::{ArmPrepared, ArmSweepReport};
use recell_sim::sweep::Vary;
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::sim::scenario_error;
use super::sweep::SweepArgs;
use crate::output::Output;

/// What an arm sweep's result file says about its sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmSweepDef {
    /// The scenario as given.
    pub scenario: String,
    /// The scenario's own name.
    pub scenario_name: String,
    /// Fixed overrides.
    pub set: Vec<String>,
    /// Varied keys.
    pub vary: Vec<Vary>,
    /// The sweep's seed.
    pub seed: u64,
}

/// The arm scenario `name` (bundled or a file).
pub fn arm_source(name: &str) -> anyhow::Result<Source> {
    match recell_sim::arm::scenario::bundled_source(name) {
        Some(s) => Ok(s),
        None => Source::find(name).map_err(scenario_error),
    }
}

/// Runs an arm sweep.
pub fn run(args: &SweepArgs, shard: Shard, out: &Output) -> anyhow::Result<()> {
    let source = arm_source(&args.scenario)?;
    let vary: Vec<Vary> =
        args.vary.iter().map(|v| Vary::parse(v).map_err(scenario_error)).collect::<anyhow::Result<_>>()?;
    let prepared = ArmPrepared::new(&source, &args.set, &vary).map_err(scenario_error)?;
    if let Some(i) = args.case_of {
        let (seed, values) = prepared.draw(args.seed, super::sweep::sample_index(args, i)?);
        let scenario = prepared.scenario_at(&values).map_err(scenario_error)?;
        return super::sweep::write_scenario_case(args, i, seed, &scenario, out);
    }
    let range = shard.samples(args.samples);
    let bar = super::progress::Ticker::new(range.len() as u64, "arm runs", 1);
    let started = Instant::now();
    let outcomes = prepared.run_samples(args.seed, range.clone(), &|| bar.tick()).map_err(scenario_error)?;
    bar.finish();
    let secs = started.elapsed().as_secs_f64();
    if let Some(path) = &args.result {
        let def = ArmSweepDef {
            scenario: args.scenario.clone(),
            scenario_name: prepared.scenario.clone(),
            set: args.set.clone(),
            vary,
            seed: args.seed,
        };
        let rows = range.zip(&outcomes).map(|(index, o)| Row { index, outcome: o.clone() }).collect();
        ResultFile::new("arm", serde_json::to_value(&def)?, args.samples, shard, rows)
            .write(path)
            .map_err(anyhow::Error::new)?;
    }
    emit(&prepared.summarise(outcomes), Some(secs), shard, args.out.as_deref(), out)
}

/// Prints an arm campaign's summary and writes its files.
pub fn emit(
    r: &ArmSweepReport,
    secs: Option<f64>,
    shard: Shard,
    dir: Option<&Path>,
    out: &Output,
) -> anyhow::Result<()> {
    let mut doc = serde_json::to_value(r)?;
    doc["shard"] = json!(shard.to_string());
    if let Some(s) = secs {
        doc["wall_s"] = json!(s);
    }
    if let Some(dir) = dir {
        let seps: Vec<f64> = r.outcomes.iter().map(|o| o.min_separation_m).collect();
        let mut files = super::campaign_plots::separation(dir, &r.scenario, &seps)?;
        let csv = dir.join(format!("{}_campaign.csv", r.scenario));
        let mut text = String::from("seed");
        for v in &r.vary {
            let _ = write!(text, ",{}", v.key);
        }
        text += ",contact,min_separation_m,protective_stops,stop_causes,completed,cycle_time_s\n";
        for o in &r.outcomes {
            let _ = write!(text, "{}", o.seed);
            for x in &o.values {
                let _ = write!(text, ",{x}");
            }
            let causes: Vec<&str> = o.stops.iter().map(|s| s.cause.as_str()).collect();
            let _ = writeln!(
                text,
                ",{},{},{},{},{},{}",
                o.contact,
                o.min_separation_m,
                o.stops.len(),
                causes.join(";"),
                o.completed,
                o.cycle_time_s
            );
        }
        std::fs::write(&csv, text).with_context(|| format!("writing {}", csv.display()))?;
        files.push(csv.display().to_string());
        doc["files"] = json!(files);
    }
    if let Some(map) = doc.as_object_mut() {
        map.remove("outcomes");
    }
    out.emit(&doc, || {
        let c = &r.contact;
        let q = r.min_separation_quantiles_m;
        let of = if shard == Shard::WHOLE { String::new() } else { format!(" (shard {shard})") };
        let causes: Vec<String> = r.stops_by_cause.iter().map(|(k, n)| format!("{k} {n}")).collect();
        format!(
            "{}: {} runs{of}{}\n  contact in {} runs: rate {:.4}, 95 % CI {:.4}–{:.4} (Clopper–Pearson), one-sided 95 % bound {:.2e}\n  min separation [m]: min {:.3}, 5 % {:.3}, median {:.3}, max {:.3}\n  protective stops {} ({:.1} per hour of cell time; {}), incomplete cycles {}, cycle time median {:.2} s, max {:.2} s\n",
            r.scenario,
            r.samples,
            secs.map_or(String::new(), |s| format!(" in {s:.1} s")),
            c.events,
            c.rate,
            c.interval[0],
            c.interval[1],
            c.upper_bound,
            q[0],
            q[1],
            q[3],
            q[6],
            r.protective_stops,
            r.stops_per_hour,
            if causes.is_empty() { "none".into() } else { causes.join(", ") },
            r.incomplete,
            r.cycle_time_quantiles_s[3],
            r.cycle_time_quantiles_s[6],
        )
    })
}
