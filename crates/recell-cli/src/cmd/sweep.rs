//! `recell sweep`: Monte Carlo runs of one scenario with parameters drawn
//! uniformly from ranges, in parallel. Base scenarios (person start, speed,
//! heading, sensor noise and latency, or any other key) are handled here;
//! arm scenarios and fault campaigns in [`super::sweep_arm`], the whole
//! cell in [`super::sweep_cell`]. `--shard K/N` runs one block of the
//! samples and `--result FILE` writes them as a mergeable result file;
//! `recell sweep merge FILES…` prints the summary of the whole sweep.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use recell_campaign::{ResultFile, Row, Shard};
use recell_io::plot::{ChartSpec, histogram};
use recell_sim::Source;
use recell_sim::sweep::{Prepared, SampleOutcome, SweepReport, Vary};
use serde::{Deserialize, Serialize};
use serde_json::json;

use super::sim::scenario_error;
use crate::output::{Output, bad_input};

/// Arguments of `recell sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Bundled scenario name or scenario TOML file (base or arm), `cell` or
    /// `cell:FILE.toml` for the whole cell, or `merge` to merge result files.
    pub scenario: String,
    /// With `merge`: the result files of the shards.
    pub files: Vec<PathBuf>,
    /// A varied key and its range, `key=lo..hi` (repeatable), e.g.
    /// `--vary people.0.walk.speed_m_s=0.4..1.2 --vary sensors.people.latency_s=0..0.2`.
    #[arg(long, value_name = "KEY=LO..HI")]
    pub vary: Vec<String>,
    /// Fixed overrides applied first (as for `recell sim`), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Number of runs.
    #[arg(long, default_value_t = 1000)]
    pub samples: usize,
    /// Seed of the sweep (sample i is a function of it and i alone).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run only shard K of N (1 <= K <= N): a contiguous block of the samples.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Write the shard's result file (JSON rows + header) for `recell sweep merge`.
    #[arg(long, value_name = "FILE")]
    pub result: Option<PathBuf>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// With `merge`: summarise the shards there are of a sweep not yet
    /// complete (the summary says how many samples are missing).
    #[arg(long)]
    pub partial: bool,
    /// Folder for the plots (SVG) and the samples (CSV).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Instead of running the sweep, write the file that replays its
    /// sample I into `--out` (default: the current folder): a scenario TOML
    /// for `recell sim`, or for the whole cell a case file for
    /// `recell demo --cell-only --case`.
    #[arg(long, value_name = "I")]
    pub case_of: Option<usize>,
}

/// What a base sweep's result file says about its sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaseSweepDef {
    /// The scenario as given (bundled name or file).
    pub scenario: String,
    /// The scenario's own name.
    pub scenario_name: String,
    /// Whether its supervisor is on.
    pub supervisor_enabled: bool,
    /// Fixed overrides.
    pub set: Vec<String>,
    /// Varied keys.
    pub vary: Vec<Vary>,
    /// The sweep's seed.
    pub seed: u64,
}

/// The shard of the arguments (the whole sweep without `--shard`).
pub fn shard_of(args: &SweepArgs) -> anyhow::Result<Shard> {
    match &args.shard {
        Some(s) => Shard::parse(s).map_err(|e| bad_input(format!("--shard {e}"))),
        None => Ok(Shard::WHOLE),
    }
}

/// Sets the size of the worker pool once.
pub fn set_threads(threads: Option<usize>) -> anyhow::Result<()> {
    if let Some(n) = threads {
        if n == 0 {
            return Err(bad_input("--threads: expected at least 1"));
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("starting the worker threads")?;
    }
    Ok(())
}

/// Whether a scenario name or file is an arm scenario.
pub fn is_arm(name: &str) -> bool {
    recell_sim::arm::scenario::bundled_source(name).is_some()
        || (Path::new(name).is_file() && Source::find(name).is_ok_and(|s| s.kind() == "arm"))
}

/// Runs `recell sweep`.
pub fn run(args: SweepArgs, out: &Output) -> anyhow::Result<()> {
    if args.scenario == "merge" {
        return super::sweep_merge::run(&args, out);
    }
    if !args.files.is_empty() {
        return Err(bad_input(format!(
            "unexpected argument `{}`: only `recell sweep merge` takes files",
            args.files[0].display()
        )));
    }
    if args.samples == 0 {
        return Err(bad_input("--samples: expected at least 1"));
    }
    let shard = shard_of(&args)?;
    set_threads(args.threads)?;
    if args.scenario == "cell" || args.scenario.starts_with("cell:") {
        return super::sweep_cell::run(&args, shard, out);
    }
    if is_arm(&args.scenario) {
        return super::sweep_arm::run(&args, shard, out);
    }
    let source = Source::find(&args.scenario).map_err(scenario_error)?;
    if source.kind() != "base" {
        return Err(bad_input(format!("{}: sweeps take base, arm or cell scenarios", source.name)));
    }
    let vary: Vec<Vary> =
        args.vary.iter().map(|v| Vary::parse(v).map_err(scenario_error)).collect::<anyhow::Result<_>>()?;
    let prepared = Prepared::new(&source, &args.set, &vary).map_err(scenario_error)?;
    if let Some(i) = args.case_of {
        let (seed, values) = prepared.draw(args.seed, sample_index(&args, i)?);
        let scenario = prepared.scenario_at(&values).map_err(scenario_error)?;
        return write_scenario_case(&args, i, seed, &scenario, out);
    }
    let range = shard.samples(args.samples);
    let bar = super::progress::Ticker::new(range.len() as u64, "runs", 64);
    let started = Instant::now();
    let outcomes = prepared.run_samples(args.seed, range.clone(), &|| bar.tick()).map_err(scenario_error)?;
    bar.finish();
    let secs = started.elapsed().as_secs_f64();
    if let Some(path) = &args.result {
        let def = BaseSweepDef {
            scenario: args.scenario.clone(),
            scenario_name: prepared.scenario.clone(),
            supervisor_enabled: prepared.supervisor_enabled,
            set: args.set.clone(),
            vary: vary.clone(),
            seed: args.seed,
        };
        let rows = range.clone().zip(&outcomes).map(|(index, o)| Row { index, outcome: o.clone() }).collect();
        ResultFile::new("base", serde_json::to_value(&def)?, args.samples, shard, rows)
            .write(path)
            .map_err(anyhow::Error::new)?;
    }
    let report = prepared.summarise(outcomes);
    emit_base(&report, Some(secs), shard, args.out.as_deref(), args.result.as_deref(), out)
}

/// Checks that sample `i` is one of the sweep's.
pub fn sample_index(args: &SweepArgs, i: usize) -> anyhow::Result<usize> {
    if i >= args.samples {
        return Err(bad_input(format!("--case-of {i}: the sweep has samples 0 to {}", args.samples - 1)));
    }
    Ok(i)
}

/// The file `--case-of` writes: `NAME` in `--out` (or the current folder).
pub fn case_path(args: &SweepArgs, name: &str) -> anyhow::Result<PathBuf> {
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("."));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir.join(name))
}

/// Writes sample `i`'s scenario (base or arm) as a TOML file with the
/// command that replays it.
pub fn write_scenario_case<S: Serialize>(
    args: &SweepArgs,
    i: usize,
    seed: u64,
    scenario: &S,
    out: &Output,
) -> anyhow::Result<()> {
    let stem = args.scenario.rsplit('/').next().unwrap_or("scenario").trim_end_matches(".toml").replace(':', "_");
    let path = case_path(args, &format!("{stem}_sample-{i}.toml"))?;
    let replay = format!("recell sim {} --seed {seed}", path.display());
    let body = toml::to_string(scenario).map_err(|e| anyhow::anyhow!("writing sample {i}'s scenario: {e}"))?;
    let text =
        format!("# Sample {i} of `recell sweep {}` (seed {}).\n# Replay: {replay}\n{body}", args.scenario, args.seed);
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    let doc = json!({"sample": i, "seed": seed, "file": path.display().to_string(), "replay": replay});
    out.emit(&doc, || format!("sample {i}: {}\n  replay: {replay}\n", path.display()))
}

/// Prints a base sweep's summary (with its timing when it ran here) and
/// writes its files.
pub fn emit_base(
    report: &SweepReport,
    secs: Option<f64>,
    shard: Shard,
    dir: Option<&Path>,
    result: Option<&Path>,
    out: &Output,
) -> anyhow::Result<()> {
    let mut doc = serde_json::to_value(report)?;
    if let Some(secs) = secs {
        doc["runs_per_s"] = json!(report.samples as f64 / secs);
        doc["wall_s"] = json!(secs);
    }
    doc["shard"] = json!(shard.to_string());
    if let Some(r) = result {
        doc["result"] = json!(r.display().to_string());
    }
    if let Some(dir) = dir {
        doc["files"] = json!(write_base_files(report, dir)?);
    }
    if let Some(map) = doc.as_object_mut() {
        // The per-run list is in the CSV and the result file; keep the JSON document short.
        map.remove("outcomes");
    }
    out.emit(&doc, || {
        let q = report.clearance_quantiles_m;
        let [lo, hi] = report.collision_rate_ci95;
        let timing = secs.map_or(String::new(), |s| format!(" in {s:.2} s ({:.0} runs/s)", report.samples as f64 / s));
        let of = if shard == Shard::WHOLE { String::new() } else { format!(" (shard {shard})") };
        format!(
            "{}: {} runs{of}{timing}\n  collision rate {:.4} (95 % CI {:.4}–{:.4}), goal reached in {:.1} %\n  min clearance quantiles [m]: min {:.3}, 5 % {:.3}, 25 % {:.3}, median {:.3}, 75 % {:.3}, 95 % {:.3}, max {:.3}\n",
            report.scenario, report.samples, report.collision_rate, lo, hi,
            100.0 * report.reached_rate, q[0], q[1], q[2], q[3], q[4], q[5], q[6]
        ) + &{
            let st = &report.protective_stops;
            let [alo, ahi] = report.approach_contact_rate_ci95;
            let tq = report.time_to_goal_quantiles_s;
            format!(
                "  base drove into something in {:.4} of the runs (95 % CI {:.4}–{:.4}); supervisor {}: {:.2} protective stops per run, max {}, runs with a stop {:.1} %\n  time to goal [s]: median {:.1}, 95 % {:.1}, max {:.1}\n",
                report.approach_contact_rate, alo, ahi, if st.supervisor_enabled { "on" } else { "off" },
                st.mean, st.max, 100.0 * st.runs_with_stops_rate, tq[3], tq[5], tq[6]
            )
        }
    })
}

fn write_base_files(report: &SweepReport, dir: &Path) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let svg = dir.join(format!("{}_sweep_clearance.svg", report.scenario));
    let values: Vec<f64> = report.outcomes.iter().map(|o| o.min_clearance_m).collect();
    histogram(
        &svg,
        &ChartSpec::new(
            &format!("{}: minimum clearance over {} runs", report.scenario, report.samples),
            "min clearance [m] (< 0: contact)",
            "runs",
        ),
        &values,
        40,
    )?;
    let csv = dir.join(format!("{}_sweep.csv", report.scenario));
    let mut text = String::from("seed");
    for v in &report.vary {
        let _ = write!(text, ",{}", v.key);
    }
    text += ",min_clearance_m,collided,reached_goal,time_to_goal_s,protective_stops,contact_while_approaching\n";
    for o in &report.outcomes {
        write_base_row(&mut text, o);
    }
    std::fs::write(&csv, text).with_context(|| format!("writing {}", csv.display()))?;
    Ok(vec![svg.display().to_string(), csv.display().to_string()])
}

fn write_base_row(text: &mut String, o: &SampleOutcome) {
    let _ = write!(text, "{}", o.seed);
    for x in &o.values {
        let _ = write!(text, ",{x}");
    }
    let time = o.time_to_goal_s.map_or(String::new(), |t| t.to_string());
    let _ = writeln!(
        text,
        ",{},{},{},{},{},{}",
        o.min_clearance_m, o.collided, o.reached_goal, time, o.protective_stops, o.contact_while_approaching
    );
}
