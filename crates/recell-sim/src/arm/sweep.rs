//! Sweeps and fault campaigns of an arm scenario: operator behaviours and
//! faults drawn per sample (any dotted key of the scenario, e.g.
//! `operator.start_s` or `others.0.start_s`, and the campaign keys below),
//! each sample a full run; per run contact, every protective stop with its
//! cause, the smallest separation and the cycle time.
//!
//! Campaign keys, applied to the loaded scenario (the world's side; the
//! controller and supervisor are untouched):
//! - `fault.dropout_at_s`, `fault.dropout_s`: no camera delivers a frame in
//!   `[at, at + length)` (a skeleton dropout);
//! - `fault.latency_s`: extra latency of every camera's skeleton stream, s.

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use recell_arm::Verdict;
use recell_campaign::stats::{Histogram, RateBounds, clopper_pearson};
use serde::{Deserialize, Serialize};

use super::run::{ArmRunError, run};
use super::scenario::ArmScenario;
use crate::scenario::{ScenarioError, Source};
use crate::sweep::{Vary, quantiles7, sample_scenario_tree};

/// The campaign keys of arm sweeps (see the module's documentation).
pub const CAMPAIGN_KEYS: [&str; 3] = ["fault.dropout_at_s", "fault.dropout_s", "fault.latency_s"];

/// One protective stop: when and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopRecord {
    /// When the stop began, s.
    pub t_s: f64,
    /// The supervisor's reason (`separation`, `stale_operator`, …).
    pub cause: String,
}

/// The outcome of one arm sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmOutcome {
    /// Seed of the run's noise.
    pub seed: u64,
    /// Drawn values, in the order of the varied keys.
    pub values: Vec<f64>,
    /// Whether a robot sphere touched a person.
    pub contact: bool,
    /// Smallest true robot–person separation, m (∞: nobody in view).
    #[serde(with = "recell_campaign::float")]
    pub min_separation_m: f64,
    /// Every protective stop.
    pub stops: Vec<StopRecord>,
    /// Whether the task cycle completed.
    pub completed: bool,
    /// Cycle time (the run's length when it did not complete), s.
    pub cycle_time_s: f64,
}

/// The summary of an arm sweep or campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmSweepReport {
    /// Scenario name.
    pub scenario: String,
    /// Runs.
    pub samples: usize,
    /// Varied keys.
    pub vary: Vec<Vary>,
    /// Runs with a contact, with Clopper–Pearson bounds at 95 %.
    pub contact: RateBounds,
    /// Smallest separation per run: min, 5, 25, 50, 75, 95 %, max, m.
    pub min_separation_quantiles_m: [f64; 7],
    /// Its histogram (20 bins).
    pub min_separation_histogram: Histogram,
    /// Protective stops in all.
    pub protective_stops: usize,
    /// Stops by cause.
    pub stops_by_cause: std::collections::BTreeMap<String, usize>,
    /// Run time in all (the cycles' times), h.
    pub run_time_h: f64,
    /// Protective stops per hour of cell time.
    pub stops_per_hour: f64,
    /// Runs whose cycle did not complete.
    pub incomplete: usize,
    /// Cycle time quantiles (as the separation's), s.
    pub cycle_time_quantiles_s: [f64; 7],
    /// Every run.
    pub outcomes: Vec<ArmOutcome>,
}

/// An arm sweep ready to run.
#[derive(Debug, Clone)]
pub struct ArmPrepared {
    tree: toml::Table,
    /// Dotted keys, then campaign keys, in the order given.
    vary: Vec<Vary>,
    source_name: String,
    dir: Option<PathBuf>,
    /// The scenario's name.
    pub scenario: String,
}

impl ArmPrepared {
    /// Applies `overrides` and checks the varied keys once (at their lower bounds).
    pub fn new(source: &Source, overrides: &[String], vary: &[Vary]) -> Result<Self, ScenarioError> {
        let tree = source.tree(overrides)?;
        let p = Self {
            tree,
            vary: vary.to_vec(),
            source_name: source.name.clone(),
            dir: source.dir.clone(),
            scenario: String::new(),
        };
        let first: Vec<f64> = vary.iter().map(|v| v.lo).collect();
        let checked = p.scenario_at(&first)?;
        Ok(Self { scenario: checked.name, ..p })
    }

    /// The varied keys.
    pub fn vary(&self) -> &[Vary] {
        &self.vary
    }

    /// The folder of the scenario's file (for the files it names), if it came from one.
    pub fn dir(&self) -> Option<&std::path::Path> {
        self.dir.as_deref()
    }

    /// Seed and values of sample `i` (seed `seed + i`, as base sweeps).
    pub fn draw(&self, seed: u64, i: usize) -> (u64, Vec<f64>) {
        let s = seed.wrapping_add(i as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(s ^ 0x5eed_5eed);
        let values = self.vary.iter().map(|v| if v.hi > v.lo { rng.random_range(v.lo..=v.hi) } else { v.lo }).collect();
        (s, values)
    }

    /// The scenario with the varied keys at `values`.
    pub fn scenario_at(&self, values: &[f64]) -> Result<ArmScenario, ScenarioError> {
        let (dotted, campaign): (Vec<_>, Vec<_>) =
            self.vary.iter().zip(values).partition(|(v, _)| !CAMPAIGN_KEYS.contains(&v.key.as_str()));
        let keys: Vec<Vary> = dotted.iter().map(|(v, _)| (*v).clone()).collect();
        let xs: Vec<f64> = dotted.iter().map(|(_, x)| **x).collect();
        let tree = sample_scenario_tree(&self.tree, &keys, &xs)?;
        let mut s = ArmScenario::from_tree(tree, &self.source_name)?;
        let get = |k: &str| campaign.iter().find(|(v, _)| v.key == k).map(|(_, x)| **x);
        if let Some(len) = get("fault.dropout_s").filter(|l| *l > 0.0) {
            let at = get("fault.dropout_at_s").unwrap_or(0.0);
            s.dropouts.push([at, at + len]);
        }
        if let Some(extra) = get("fault.latency_s") {
            for c in &mut s.camera {
                c.sensor.latency_s += extra.max(0.0);
            }
        }
        s.validate(&self.source_name)?;
        Ok(s)
    }

    /// Runs one sample.
    pub fn run_at(&self, seed: u64, values: Vec<f64>) -> Result<ArmOutcome, ScenarioError> {
        let s = self.scenario_at(&values)?;
        let r = run(&s, seed, self.dir.as_deref()).map_err(|e: ArmRunError| ScenarioError::Invalid {
            source_name: self.source_name.clone(),
            field: "run".into(),
            message: e.to_string(),
        })?;
        let dt = 1.0 / s.rate_hz;
        let mut stops = Vec::new();
        let mut last_stop_s = f64::NEG_INFINITY;
        for d in &r.decisions {
            if d.verdict == Verdict::ProtectiveStop {
                if d.time_s - last_stop_s > 1.5 * dt {
                    let cause = serde_json::to_value(d.reason).ok().and_then(|v| v.as_str().map(str::to_owned));
                    stops.push(StopRecord { t_s: d.time_s, cause: cause.unwrap_or_else(|| "unknown".into()) });
                }
                last_stop_s = d.time_s;
            }
        }
        let m = r.metrics;
        Ok(ArmOutcome {
            seed,
            values,
            contact: m.contact,
            min_separation_m: m.min_distance_m,
            stops,
            completed: m.task_completed,
            cycle_time_s: m.task_time_s,
        })
    }

    /// Runs samples `range` in parallel, in index order.
    pub fn run_samples(
        &self,
        seed: u64,
        range: std::ops::Range<usize>,
        on_done: &(dyn Fn() + Sync),
    ) -> Result<Vec<ArmOutcome>, ScenarioError> {
        range
            .into_par_iter()
            .map(|i| {
                let (s, values) = self.draw(seed, i);
                let o = self.run_at(s, values);
                on_done();
                o
            })
            .collect()
    }

    /// The summary of the outcomes (index order).
    pub fn summarise(&self, outcomes: Vec<ArmOutcome>) -> ArmSweepReport {
        summarise(&self.scenario, &self.vary, outcomes)
    }
}

/// The summary of an arm sweep's outcomes: a function of the rows alone.
pub fn summarise(scenario: &str, vary: &[Vary], outcomes: Vec<ArmOutcome>) -> ArmSweepReport {
    let n = outcomes.len();
    let contacts = outcomes.iter().filter(|o| o.contact).count();
    let seps: Vec<f64> = outcomes.iter().map(|o| o.min_separation_m).collect();
    let times: Vec<f64> = outcomes.iter().map(|o| o.cycle_time_s).collect();
    let mut by_cause = std::collections::BTreeMap::new();
    for s in outcomes.iter().flat_map(|o| &o.stops) {
        *by_cause.entry(s.cause.clone()).or_insert(0) += 1;
    }
    let stops: usize = by_cause.values().sum();
    let hours = times.iter().sum::<f64>() / 3600.0;
    ArmSweepReport {
        scenario: scenario.into(),
        samples: n,
        vary: vary.to_vec(),
        contact: clopper_pearson(contacts, n, 0.95),
        min_separation_quantiles_m: quantiles7(&seps),
        min_separation_histogram: Histogram::of(&seps, 20),
        protective_stops: stops,
        stops_by_cause: by_cause,
        run_time_h: hours,
        stops_per_hour: if hours > 0.0 { stops as f64 / hours } else { 0.0 },
        incomplete: outcomes.iter().filter(|o| !o.completed).count(),
        cycle_time_quantiles_s: quantiles7(&times),
        outcomes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn campaign_keys_reach_the_scenario_and_bad_keys_are_named() {
        let src = crate::arm::scenario::bundled_source("franka-exp-4").unwrap();
        let vary = vec![
            Vary::parse("operator.start_s=3..5").unwrap(),
            Vary::parse("fault.dropout_at_s=6..7").unwrap(),
            Vary::parse("fault.dropout_s=0.5..1").unwrap(),
            Vary::parse("fault.latency_s=0.1..0.1").unwrap(),
        ];
        let p = ArmPrepared::new(&src, &[], &vary).unwrap();
        let (_, values) = p.draw(4, 2);
        let s = p.scenario_at(&values).unwrap();
        assert_eq!(s.dropouts.len(), 1);
        assert!((s.dropouts[0][1] - s.dropouts[0][0] - values[2]).abs() < 1e-12);
        let base = ArmScenario::bundled("franka-exp-4").unwrap();
        assert!((s.camera[0].sensor.latency_s - base.camera[0].sensor.latency_s - 0.1).abs() < 1e-12);
        let e = ArmPrepared::new(&src, &[], &[Vary::parse("operator.nonsense=0..1").unwrap()]).unwrap_err();
        assert!(e.to_string().contains("nonsense"), "{e}");
    }
}
