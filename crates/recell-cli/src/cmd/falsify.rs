//! `recell falsify`: search the varied parameters (operator behaviours,
//! faults, any scenario key) for the smallest separation with the
//! cross-entropy method ([`recell_campaign::cem`]: a Latin hypercube
//! first batch, bound probes, and a refinement of the best case) instead
//! of sampling them. Each batch runs through the same per-sample engine as the sharded
//! sweeps; `--compare-random N` also runs the first N samples of the sweep
//! with the same seed and reports whether the search did at least as badly
//! for the robot. The worst case is written as a file that replays it.
//! On the cell, `--objective robot-approaching` scores a run by the
//! smallest separation while the robot moved towards the operator instead.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use rayon::prelude::*;
use recell_campaign::cem::{CemOptions, FirstBatch, Search, minimise};
use recell_campaign::sample_seed;
use recell_cell::sweep::{CellSweep, Draw, draw_options, run_draw_with};
use recell_io::plot::{ChartSpec, Series, line_chart};
use recell_sim::sweep::{Prepared, Vary};
use recell_sim::{ScenarioError, Source};
use serde::Serialize;
use serde_json::json;

use super::sim::scenario_error;
use super::sweep::is_arm;
use crate::output::{Output, bad_input};

/// Arguments of `recell falsify`.
#[derive(Debug, Args)]
pub struct FalsifyArgs {
    /// Bundled scenario name or file (base or arm), `cell` or `cell:FILE.toml`.
    pub scenario: String,
    /// A searched key and its range, `key=lo..hi` (repeatable), as for `recell sweep`.
    #[arg(long, value_name = "KEY=LO..HI")]
    pub vary: Vec<String>,
    /// Fixed overrides applied first, repeatable (as for `recell sweep`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Runs of the search in all.
    #[arg(long, default_value_t = 40)]
    pub budget: usize,
    /// Runs per batch (one batch is evaluated in parallel).
    #[arg(long, default_value_t = 10)]
    pub batch: usize,
    /// Fraction of the runs so far that each refit uses.
    #[arg(long, default_value_t = 0.2)]
    pub elite: f64,
    /// Fraction of the budget that refines the best case found (0: the cross-entropy method alone).
    #[arg(long, default_value_t = 0.3)]
    pub refine: f64,
    /// How the first batch covers the box: `uniform` (independent uniform
    /// runs) or `latin-hypercube` (one run in each of `--batch` equal strata
    /// of every parameter's range).
    #[arg(long, value_enum, default_value_t = First::LatinHypercube)]
    pub first_batch: First,
    /// Share of the first batch's runs that are bound probes (the run as
    /// drawn, each parameter snapped to its nearer bound with probability
    /// ½); later batches put a parameter on a bound as often as the elite
    /// has it there (0: no probes).
    #[arg(long, default_value_t = 0.2)]
    pub bound_probes: f64,
    /// Sensor noise of the search's runs: `common` (one noise seed for every run, so the
    /// score is a function of the searched values alone) or `per-run` (each run its own).
    #[arg(long, value_enum, default_value_t = Noise::Common)]
    pub noise: Noise,
    /// What a run scores: `min-separation` (its smallest separation) or, on
    /// the cell, `robot-approaching` (its smallest separation while the
    /// robot closed it faster than the supervisor's approach tolerance).
    #[arg(long, value_enum, default_value_t = Objective::MinSeparation)]
    pub objective: Objective,
    /// Seed of the search (and of the random samples it is compared with).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also run the first N random samples of the sweep with this seed.
    #[arg(long, value_name = "N")]
    pub compare_random: Option<usize>,
    /// The random samples start at this index of the sweep (a baseline split
    /// into parts: `--random-from 50 --compare-random 50` runs samples 50–99).
    #[arg(long, value_name = "K", default_value_t = 0, requires = "compare_random")]
    pub random_from: usize,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Folder for the worst case's replay file, its recording (cell) and the search plot.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// How the first batch covers the box ([`FirstBatch`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum First {
    /// Independent uniform runs.
    Uniform,
    /// A Latin hypercube.
    LatinHypercube,
}

/// How the search's runs draw their sensor noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Noise {
    /// One noise seed for every run (common random numbers).
    Common,
    /// Each run its own noise seed.
    PerRun,
}

/// What the search minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// The run's smallest separation (at most zero with a contact).
    MinSeparation,
    /// The cell's smallest separation over the ticks in which the robot's
    /// own motion closed it faster than the approach tolerance (at most
    /// zero with a contact the robot moved into; infinite when it never
    /// approached).
    RobotApproaching,
}

impl Objective {
    /// What the score is, for people.
    fn label(self) -> &'static str {
        match self {
            Objective::MinSeparation => "min separation",
            Objective::RobotApproaching => "min separation while the robot approached",
        }
    }
}

/// One run's parameters and score.
#[derive(Debug, Clone, Serialize)]
struct Case {
    seed: u64,
    values: Vec<f64>,
    #[serde(serialize_with = "recell_campaign::float::serialize")]
    score_m: f64,
}

/// What is searched: a base or arm scenario, or the cell.
enum Target {
    Base(Box<Prepared>),
    Arm(Box<recell_sim::arm::sweep::ArmPrepared>),
    Cell(Box<recell_cell::cell::Cell>, Box<recell_plan::Schedule>, Box<super::sweep_cell::CellSweepDef>),
}

impl Target {
    fn keys(&self) -> Vec<(String, [f64; 2])> {
        let of = |v: &[Vary]| v.iter().map(|v| (v.key.clone(), [v.lo, v.hi])).collect();
        match self {
            Target::Base(p) => of(p.vary()),
            Target::Arm(p) => of(p.vary()),
            Target::Cell(_, _, def) => {
                let r = &def.sweep.ranges;
                let mut k = vec![
                    ("operator_work_scale".to_string(), r.operator_work_scale),
                    ("operator_speed_scale".to_string(), r.operator_speed_scale),
                    ("skeleton_noise_m".to_string(), r.skeleton_noise_m),
                    ("skeleton_extra_latency_s".to_string(), r.skeleton_extra_latency_s),
                ];
                k.extend(r.campaign.iter().map(|(a, b)| (a.clone(), *b)));
                k
            }
        }
    }

    fn cell_draw(def: &super::sweep_cell::CellSweepDef, seed: u64, values: &[f64]) -> Draw {
        let keys: Vec<&String> = def.sweep.ranges.campaign.keys().collect();
        Draw {
            seed,
            operator_work_scale: values[0],
            operator_speed_scale: values[1],
            skeleton_noise_m: values[2],
            skeleton_extra_latency_s: values[3],
            campaign: keys.iter().zip(&values[4..]).map(|(k, v)| ((*k).clone(), *v)).collect(),
        }
    }

    /// The score of one run by `objective`: its smallest separation (while
    /// the robot approached), and at most zero when it had a contact (the
    /// robot moved into).
    fn score(&self, objective: Objective, seed: u64, values: &[f64]) -> anyhow::Result<f64> {
        Ok(match self {
            Target::Base(p) => p.run_at(seed, values.to_vec()).map_err(scenario_error)?.min_clearance_m,
            Target::Arm(p) => {
                let o = p.run_at(seed, values.to_vec()).map_err(scenario_error)?;
                if o.contact { o.min_separation_m.min(0.0) } else { o.min_separation_m }
            }
            Target::Cell(cell, schedule, def) => {
                let approaching = objective == Objective::RobotApproaching;
                let s = run_draw_with(cell, schedule, &Self::cell_draw(def, seed, values), None, approaching)?;
                cell_score(
                    s.min_separation_robot_approaching_m.filter(|_| approaching),
                    s.contacts_robot_approaching,
                    s.contacts,
                    s.min_separation_m,
                )
            }
        })
    }

    /// The seed and values of random sample `i` of the sweep with `seed`
    /// (what `recell sweep` with that seed draws).
    fn random(&self, seed: u64, i: usize) -> (u64, Vec<f64>) {
        match self {
            Target::Base(p) => p.draw(seed, i),
            Target::Arm(p) => p.draw(seed, i),
            Target::Cell(_, _, def) => {
                let sweep = CellSweep { seed, ..def.sweep.clone() };
                let d = sweep.draw(i);
                let mut v =
                    vec![d.operator_work_scale, d.operator_speed_scale, d.skeleton_noise_m, d.skeleton_extra_latency_s];
                v.extend(d.campaign.values());
                (d.seed, v)
            }
        }
    }
}

/// A cell run's score: the smallest separation while the robot approached
/// when measured (`approaching`; at most zero with a contact the robot moved
/// into), else the smallest separation (at most zero with any contact).
fn cell_score(approaching: Option<f64>, contacts_robot_approaching: usize, contacts: usize, min_m: f64) -> f64 {
    match approaching {
        Some(a) if contacts_robot_approaching > 0 => a.min(0.0),
        Some(a) => a,
        None if contacts > 0 => min_m.min(0.0),
        None => min_m,
    }
}

/// A score in the JSON document: a number, or `"inf"` for a run that never
/// approached ([`recell_campaign::float`]).
fn number(x: f64) -> serde_json::Value {
    recell_campaign::float::serialize(&x, serde_json::value::Serializer).unwrap_or(serde_json::Value::Null)
}

/// Runs `recell falsify`.
pub fn run(args: FalsifyArgs, out: &Output) -> anyhow::Result<()> {
    if args.budget == 0 || args.batch == 0 {
        return Err(bad_input("--budget and --batch: expected at least 1"));
    }
    if !(args.elite > 0.0 && args.elite <= 1.0) {
        return Err(bad_input("--elite: expected a fraction in (0, 1]"));
    }
    if !(0.0..=1.0).contains(&args.refine) {
        return Err(bad_input("--refine: expected a fraction in [0, 1]"));
    }
    if !(0.0..=1.0).contains(&args.bound_probes) {
        return Err(bad_input("--bound-probes: expected a fraction in [0, 1]"));
    }

    let is_cell = args.scenario == "cell" || args.scenario.starts_with("cell:");
    if args.objective == Objective::RobotApproaching && !is_cell {
        return Err(bad_input(format!(
            "--objective robot-approaching: only for the cell (`cell` or `cell:FILE.toml`), not '{}'",
            args.scenario
        )));
    }
    super::sweep::set_threads(args.threads)?;
    let vary =
        || -> anyhow::Result<Vec<Vary>> { args.vary.iter().map(|v| Vary::parse(v).map_err(scenario_error)).collect() };
    let target = if is_cell {
        let (cell, def) = super::sweep_cell::parse(&args.scenario, &args.vary, &args.set, 0, args.seed)?;
        let schedule = recell_cell::plan(&cell);
        Target::Cell(Box::new(cell), Box::new(schedule), Box::new(def))
    } else if is_arm(&args.scenario) {
        let source = super::sweep_arm::arm_source(&args.scenario)?;
        Target::Arm(Box::new(
            recell_sim::arm::sweep::ArmPrepared::new(&source, &args.set, &vary()?).map_err(scenario_error)?,
        ))
    } else {
        let source = Source::find(&args.scenario).map_err(scenario_error)?;
        Target::Base(Box::new(Prepared::new(&source, &args.set, &vary()?).map_err(scenario_error)?))
    };
    let keys = target.keys();
    if keys.iter().all(|(_, r)| r[1] <= r[0]) {
        return Err(bad_input("nothing to search: give --vary KEY=LO..HI with LO < HI"));
    }
    let bounds: Vec<[f64; 2]> = keys.iter().map(|(_, r)| *r).collect();
    let options = CemOptions {
        budget: args.budget,
        batch: args.batch,
        elite_fraction: args.elite,
        seed: args.seed,
        refine_fraction: args.refine,
        first_batch: match args.first_batch {
            First::Uniform => FirstBatch::Uniform,
            First::LatinHypercube => FirstBatch::LatinHypercube,
        },
        bound_probes: args.bound_probes,
        ..CemOptions::default()
    };
    let total = args.budget + args.compare_random.unwrap_or(0);
    let bar = super::progress::Ticker::new(total as u64, "runs", 1);
    let started = Instant::now();
    // The search's noise seeds, derived like a sweep sample's: one for every
    // run (common random numbers), or one per run.
    let search_seed = |b: usize, k: usize| {
        let run = match args.noise {
            Noise::Common => 0,
            Noise::PerRun => (b * args.batch + k) as u64,
        };
        sample_seed(args.seed ^ 0xfa15_1f1e, run)
    };
    let search: Search = minimise(&bounds, &options, |b, points| {
        points
            .par_iter()
            .enumerate()
            .map(|(k, p)| {
                let s = target.score(args.objective, search_seed(b, k), p);
                bar.tick();
                s
            })
            .collect::<anyhow::Result<Vec<f64>>>()
    })?;
    let random: Vec<Case> = (args.random_from..args.random_from + args.compare_random.unwrap_or(0))
        .into_par_iter()
        .map(|i| {
            let (seed, values) = target.random(args.seed, i);
            let score_m = target.score(args.objective, seed, &values)?;
            bar.tick();
            Ok(Case { seed, values, score_m })
        })
        .collect::<anyhow::Result<_>>()?;
    bar.finish();
    let secs = started.elapsed().as_secs_f64();
    let w = search.worst_case();
    let worst = Case {
        seed: search_seed(w.batch, search.best - search.evaluated.iter().position(|e| e.batch == w.batch).unwrap_or(0)),
        values: w.point.clone(),
        score_m: w.score,
    };
    let random_worst = random.iter().min_by(|a, b| a.score_m.total_cmp(&b.score_m));
    let mut doc = json!({
        "scenario": args.scenario,
        "keys": keys.iter().map(|(k, r)| json!({"key": k, "lo": r[0], "hi": r[1]})).collect::<Vec<_>>(),
        "budget": args.budget,
        "batch": args.batch,
        "seed": args.seed,
        "refine": args.refine,
        "first_batch": args.first_batch,
        "bound_probes": args.bound_probes,
        "noise": args.noise,
        "objective": args.objective,
        "worst": worst,
        "contact": worst.score_m <= 0.0,
        "batch_best_m": (0..search.means.len()).map(|b| number(search.evaluated.iter().filter(|e| e.batch == b).map(|e| e.score).fold(f64::INFINITY, f64::min))).collect::<Vec<_>>(),
        "runs": search.evaluated.iter().map(|e| json!({"batch": e.batch, "refine": e.refine, "values": e.point, "score_m": number(e.score)})).collect::<Vec<_>>(),
        "wall_s": secs,
    });
    if let Some(rw) = random_worst {
        let index = args.random_from + random.iter().position(|c| std::ptr::eq(c, rw)).unwrap_or(0);
        doc["random"] = json!({"runs": random.len(), "from": args.random_from, "worst": rw, "worst_index": index});
        doc["search_at_least_as_bad"] = json!(worst.score_m <= rw.score_m);
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let (mut files, replayed) = write_worst(&target, &args, &worst, dir, out)?;
        if let Some(r) = replayed {
            // The recorded replay's score, by the same rule as the search's.
            doc["worst_replayed_m"] = number(r);
        }
        files.push(plot_search(dir, &args.scenario, args.objective, &search, &random)?);
        doc["files"] = json!(files);
    }
    out.emit(&doc, || {
        let mut t = format!(
            "{}: cross-entropy search, {} runs in batches of {} ({:.1} s)\n  worst case: {} {:.4} m{} at ",
            args.scenario,
            args.budget,
            args.batch,
            secs,
            args.objective.label(),
            worst.score_m,
            if worst.score_m <= 0.0 { " (contact)" } else { "" }
        );
        let at: Vec<String> = keys.iter().zip(&worst.values).map(|((k, _), v)| format!("{k}={v:.4}")).collect();
        t += &format!("{} (seed {})\n", at.join(", "), worst.seed);
        if let Some(rw) = random_worst {
            t += &format!(
                "  random sampling, {} runs: worst {:.4} m; the search found {} with {:.0} % of the runs\n",
                random.len(),
                rw.score_m,
                if worst.score_m <= rw.score_m { "a case at least as bad" } else { "a milder worst case" },
                100.0 * args.budget as f64 / random.len() as f64
            );
        }
        if let Some(files) = doc.get("files").and_then(|f| f.as_array()) {
            for f in files {
                t += &format!("  wrote {}\n", f.as_str().unwrap_or_default());
            }
        }
        t
    })
}

/// Writes the file that replays the worst case (and, for the cell, runs it
/// with its recording and report, and gives the recorded run's score).
fn write_worst(
    target: &Target,
    args: &FalsifyArgs,
    worst: &Case,
    dir: &Path,
    out: &Output,
) -> anyhow::Result<(Vec<String>, Option<f64>)> {
    let stem = args.scenario.rsplit('/').next().unwrap_or("scenario").trim_end_matches(".toml").replace(':', "_");
    let header = |file: &Path| {
        format!(
            "# The worst case `recell falsify {}` found (seed {}): {} {:.4} m.\n# Replay: recell sim {} --seed {}\n",
            args.scenario,
            args.seed,
            args.objective.label(),
            worst.score_m,
            file.display(),
            worst.seed
        )
    };
    let toml_err = |e: toml::ser::Error| anyhow::anyhow!("writing the worst case: {e}");
    match target {
        Target::Base(p) => {
            let s = p.scenario_at(&worst.values).map_err(scenario_error)?;
            let path = dir.join(format!("{stem}_worst.toml"));
            let text = header(&path) + &toml::to_string(&s).map_err(toml_err)?;
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            // The run again, with its samples kept, as an MCAP recording.
            let run = recell_sim::world::World::new(s.clone(), p.dir())
                .map_err(scenario_error)?
                .run(recell_sim::world::RunOptions { seed: worst.seed, record: true });
            let mcap = dir.join(format!("{stem}_worst.mcap"));
            super::sim_mcap::write_base(&mcap, &s, &run)?;
            let files = vec![path.display().to_string(), mcap.display().to_string()];
            Ok((files, Some(run.metrics.min_clearance_m)))
        }
        Target::Arm(p) => {
            let s = p.scenario_at(&worst.values).map_err(|e: ScenarioError| scenario_error(e))?;
            let path = dir.join(format!("{stem}_worst.toml"));
            let text = header(&path) + &toml::to_string(&s).map_err(toml_err)?;
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
            // The run again, with its trace, as an MCAP recording.
            let run = recell_sim::arm::run(&s, worst.seed, p.dir())
                .map_err(|e| anyhow::anyhow!("replaying the worst case: {e}"))?;
            let mcap = dir.join(format!("{stem}_worst.mcap"));
            super::sim_mcap::write_arm(&mcap, &run)?;
            let m = &run.metrics;
            let score = if m.contact { m.min_distance_m.min(0.0) } else { m.min_distance_m };
            Ok((vec![path.display().to_string(), mcap.display().to_string()], Some(score)))
        }
        Target::Cell(cell, _, def) => {
            let options = recell_cell::SimOptions {
                approach_metric: args.objective == Objective::RobotApproaching,
                ..draw_options(&Target::cell_draw(def, worst.seed, &worst.values), None)
            };
            let case = json!({
                "about": format!("the worst case `recell falsify {}` found: {} {:.4} m; replay: recell demo --cell-only --case FILE", args.scenario, args.objective.label(), worst.score_m),
                "cell": def.cell,
                "tasks": def.tasks,
                "options": options,
            });
            let path = dir.join("cell_worst.json");
            std::fs::write(&path, serde_json::to_string_pretty(&case)?)
                .with_context(|| format!("writing {}", path.display()))?;
            let run_dir = dir.join("cell_worst");
            let files = super::cell::run_cell(cell, &options, super::cell::RecordFormat::default(), &run_dir, out)?;
            let m = &files.metrics;
            let score = cell_score(
                m.min_separation_robot_approaching_m,
                m.contacts_robot_approaching,
                m.contacts,
                m.min_separation_m,
            );
            Ok((vec![path.display().to_string(), files.recording.display().to_string()], Some(score)))
        }
    }
}

/// The search's scores run by run, with the best so far, beside random sampling's.
fn plot_search(
    dir: &Path,
    name: &str,
    objective: Objective,
    search: &Search,
    random: &[Case],
) -> anyhow::Result<String> {
    let stem = name.rsplit('/').next().unwrap_or("scenario").trim_end_matches(".toml").replace(':', "_");
    let path = dir.join(format!("{stem}_falsify.svg"));
    let mut best = f64::INFINITY;
    let runs: Vec<(f64, f64)> = search.evaluated.iter().enumerate().map(|(i, e)| ((i + 1) as f64, e.score)).collect();
    let best_line: Vec<(f64, f64)> = search
        .evaluated
        .iter()
        .enumerate()
        .map(|(i, e)| {
            best = best.min(e.score);
            ((i + 1) as f64, best)
        })
        .collect();
    let mut series = vec![Series::scatter("search runs", runs), Series::line("search: worst so far", best_line)];
    if !random.is_empty() {
        let mut b = f64::INFINITY;
        let line: Vec<(f64, f64)> = random
            .iter()
            .enumerate()
            .map(|(i, c)| {
                b = b.min(c.score_m);
                ((i + 1) as f64, b)
            })
            .collect();
        series.push(Series::line("random sampling: worst so far", line));
    }
    let title = match objective {
        Objective::MinSeparation => format!("{name}: smallest separation found"),
        Objective::RobotApproaching => format!("{name}: smallest separation while the robot approached"),
    };
    line_chart(&path, &ChartSpec::new(&title, "runs", &format!("{} [m]", objective.label())), &series)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path.display().to_string())
}
