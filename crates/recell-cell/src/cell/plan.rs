//! The plan's sections: where the plan comes from, and re-planning while
//! the cell runs.

use serde::{Deserialize, Serialize};

use super::bundled;

/// Where the plan comes from.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanSection {
    /// Task table (`bundled` or a path to .csv/.xlsx/.toml).
    #[serde(default = "bundled")]
    pub tasks: String,
    /// The planner's cell (zones in the pack frame, agents): `bundled` or a path.
    #[serde(default = "bundled")]
    pub cell: String,
    /// Seed of the optimiser.
    #[serde(default = "one")]
    pub seed: u64,
    /// Annealing iterations per chain.
    #[serde(default = "default_iterations")]
    pub iterations: u64,
    /// Annealing chains.
    #[serde(default = "default_chains")]
    pub chains: usize,
}

fn one() -> u64 {
    1
}
fn default_iterations() -> u64 {
    60_000
}
fn default_chains() -> usize {
    2
}

/// Re-planning while the cell runs: when execution drifts from the plan
/// (the operator's pace, a robot task that fails, markers lost for good),
/// the remaining tasks are planned again from the cell's current state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplanSection {
    /// Re-plan at all (only with an operator interface: without one the
    /// operator's progress is not observed).
    pub enabled: bool,
    /// The operator's pace (executed over planned duration, mean over the
    /// finished tasks) may differ from the one planned by this fraction.
    pub pace_margin: f64,
    /// Operator tasks finished before the pace is judged.
    pub min_observed_tasks: usize,
    /// Failed localisation attempts after which a zone's markers count as
    /// lost for good and the task goes to the operator.
    pub localisation_attempts: u32,
    /// Shortest time between two requests, s.
    pub min_interval_s: f64,
    /// Random list schedules that start the optimiser.
    pub initial_runs: u64,
    /// Optimiser iterations (a fixed budget, so the plan is the same on every machine).
    pub iterations: u64,
    /// The optimiser's seed.
    pub seed: u64,
}

impl Default for ReplanSection {
    fn default() -> Self {
        Self {
            enabled: true,
            pace_margin: 0.15,
            min_observed_tasks: 2,
            localisation_attempts: 20,
            min_interval_s: 30.0,
            initial_runs: 200,
            iterations: 20_000,
            seed: 7,
        }
    }
}

pub(super) fn default_plan() -> PlanSection {
    PlanSection {
        tasks: bundled(),
        cell: bundled(),
        seed: 1,
        iterations: default_iterations(),
        chains: default_chains(),
    }
}
