//! The optimiser: simulated annealing on (task order, agent assignment),
//! decoded by the shared builder.
//!
//! A genome is a topological order of the tasks and an agent for each task.
//! Moves keep both valid: *shift* moves one task to another position between
//! its last predecessor and its first successor, *reassign* gives a task to
//! another capable agent, *swap* exchanges the agents of two tasks of
//! different agents. The cost is the makespan plus a small tie-breaker (mean
//! task end, weight 10⁻³) that steers the search across plateaus. Each chain
//! starts from the best of a batch of random list schedules (the random
//! method, seeded from the chain's seed), anneals geometrically from 2 % to
//! 0.02 % of that makespan, and keeps its best genome. Chains run in
//! parallel; the result is the best over chains (ties: lower chain).
//!
//! Determinism: a chain's random stream is fixed by the seed and the chain
//! index, and the iteration count per chain is fixed, so the same seed and
//! budget give the same schedule on any machine. The time limit is a safety
//! cap, checked every 256 iterations; if it stops the search first, the
//! result depends on the machine's speed (the result says so).

use std::time::{Duration, Instant};

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::bound::{LowerBound, lower_bound};
use crate::model::Instance;
use crate::random::{RandomScheduler, run_rng};
use crate::schedule::Schedule;
use crate::sgs::Builder;

/// Budget and seed of the optimiser.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimizeOptions {
    /// Seed of every random stream.
    pub seed: u64,
    /// Independent annealing chains (run in parallel).
    pub chains: usize,
    /// Random list schedules each chain draws for its start.
    pub initial_runs: u64,
    /// Annealing iterations (one decode each) per chain.
    pub iterations: u64,
    /// Stop early when this much wall time has passed.
    pub time_limit: Option<Duration>,
}

impl Default for OptimizeOptions {
    /// 4 chains × (2 000 random starts + 150 000 iterations), 2 s cap.
    fn default() -> Self {
        OptimizeOptions {
            seed: 1,
            chains: 4,
            initial_runs: 2_000,
            iterations: 150_000,
            time_limit: Some(Duration::from_secs(2)),
        }
    }
}

impl OptimizeOptions {
    /// Schedule decodes this budget allows in total.
    pub fn evaluations(&self) -> u64 {
        self.chains.max(1) as u64 * (self.initial_runs.max(1) + self.iterations)
    }
}

/// What the optimiser found.
#[derive(Debug, Clone)]
pub struct OptimizeResult {
    /// The best schedule.
    pub best: Schedule,
    /// Lower bound on any schedule of the instance.
    pub lower_bound: LowerBound,
    /// Schedules decoded (random starts and annealing moves).
    pub evaluations: u64,
    /// Wall time used.
    pub elapsed: Duration,
    /// The time limit cut at least one chain short.
    pub stopped_by_time_limit: bool,
}

impl OptimizeResult {
    /// Relative gap `(makespan − bound) / makespan`.
    pub fn gap(&self) -> f64 {
        if self.best.makespan_s > 0.0 {
            (self.best.makespan_s - self.lower_bound.value_s) / self.best.makespan_s
        } else {
            0.0
        }
    }
}

/// Tie-break weight on the mean task end.
const TIE_BREAK: f64 = 1e-3;

struct Chain<'a> {
    inst: &'a Instance,
    builder: Builder,
    order: Vec<usize>,
    assignment: Vec<usize>,
    position: Vec<usize>,
    /// Per task, the agents that can do it.
    capable: Vec<Vec<usize>>,
}

impl<'a> Chain<'a> {
    fn cost(&mut self) -> (f64, f64) {
        let m = self.builder.decode(self.inst, &self.order, &self.assignment);
        let n = self.inst.tasks.len() as f64;
        (m + TIE_BREAK * self.builder.sum_of_ends_s() / n, m)
    }

    fn reindex(&mut self) {
        for (p, &t) in self.order.iter().enumerate() {
            self.position[t] = p;
        }
    }

    /// Moves the task at `from` to `to`, shifting the tasks between.
    fn shift(&mut self, from: usize, to: usize) {
        if from < to {
            self.order[from..=to].rotate_left(1);
        } else {
            self.order[to..=from].rotate_right(1);
        }
        let (lo, hi) = (from.min(to), from.max(to));
        for p in lo..=hi {
            self.position[self.order[p]] = p;
        }
    }

    /// A random move; returns how to undo it.
    fn random_move(&mut self, rng: &mut ChaCha8Rng) -> Undo {
        let n = self.order.len();
        let choice = rng.random_range(0..10);
        if choice < 5 || n < 2 {
            // Shift within the precedence window.
            let t = rng.random_range(0..n);
            let from = self.position[t];
            let lo = self.inst.tasks[t].predecessors.iter().map(|&p| self.position[p] + 1).max().unwrap_or(0);
            let hi = self.inst.successors(t).iter().map(|&s| self.position[s]).min().unwrap_or(n).saturating_sub(1);
            if hi <= lo {
                return Undo::None;
            }
            let to = rng.random_range(lo..=hi);
            if to == from {
                return Undo::None;
            }
            self.shift(from, to);
            Undo::Shift { from: to, to: from }
        } else if choice < 8 {
            let t = rng.random_range(0..n);
            let options = &self.capable[t];
            if options.len() < 2 {
                return Undo::None;
            }
            let old = self.assignment[t];
            let mut new = options[rng.random_range(0..options.len() - 1)];
            if new == old {
                new = options[options.len() - 1];
            }
            self.assignment[t] = new;
            Undo::Assign { task: t, agent: old }
        } else {
            let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
            let (aa, ab) = (self.assignment[a], self.assignment[b]);
            if aa == ab || !self.capable[a].contains(&ab) || !self.capable[b].contains(&aa) {
                return Undo::None;
            }
            self.assignment[a] = ab;
            self.assignment[b] = aa;
            Undo::Swap { a, b }
        }
    }

    fn undo(&mut self, u: Undo) {
        match u {
            Undo::None => {}
            Undo::Shift { from, to } => self.shift(from, to),
            Undo::Assign { task, agent } => self.assignment[task] = agent,
            Undo::Swap { a, b } => self.assignment.swap(a, b),
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Undo {
    None,
    Shift { from: usize, to: usize },
    Assign { task: usize, agent: usize },
    Swap { a: usize, b: usize },
}

struct ChainResult {
    makespan_s: f64,
    cost: f64,
    genome: (Vec<usize>, Vec<usize>),
    evaluations: u64,
    cut: bool,
}

fn run_chain(inst: &Instance, opts: &OptimizeOptions, chain: usize, started: Instant) -> ChainResult {
    // Chain c's streams: random starts use streams from 2^40·(c+1); annealing 2^62 + c.
    let start_base = (chain as u64 + 1) << 40;
    let mut rs = RandomScheduler::new(inst);
    let mut best_run = (f64::INFINITY, 0u64);
    let mut evaluations = 0;
    for k in 0..opts.initial_runs.max(1) {
        let m = rs.run(inst, &mut run_rng(opts.seed, start_base + k));
        evaluations += 1;
        if m < best_run.0 {
            best_run = (m, k);
        }
    }
    rs.run(inst, &mut run_rng(opts.seed, start_base + best_run.1));
    let (order, assignment) = rs.builder().genome(inst.tasks.len());
    let capable = (0..inst.tasks.len())
        .map(|t| (0..inst.agents.len()).filter(|&a| inst.mode(t, a).is_some()).collect())
        .collect();
    let mut c = Chain { inst, builder: Builder::new(inst), position: vec![0; order.len()], order, assignment, capable };
    c.reindex();
    let (mut cost, mut makespan) = c.cost();
    let mut best = (cost, makespan, c.order.clone(), c.assignment.clone());
    let mut rng = run_rng(opts.seed, (1 << 62) + chain as u64);
    let t0 = 0.02 * makespan.max(1e-9);
    let t1 = 0.0002 * makespan.max(1e-9);
    let iterations = opts.iterations;
    let mut cut = false;
    for it in 0..iterations {
        if it % 256 == 0 && opts.time_limit.is_some_and(|lim| started.elapsed() >= lim) {
            cut = true;
            break;
        }
        let temperature = t0 * (t1 / t0).powf(it as f64 / iterations as f64);
        let undo = c.random_move(&mut rng);
        if matches!(undo, Undo::None) {
            continue;
        }
        let (new_cost, new_makespan) = c.cost();
        evaluations += 1;
        let delta = new_cost - cost;
        if delta <= 0.0 || rng.random::<f64>() < (-delta / temperature).exp() {
            cost = new_cost;
            makespan = new_makespan;
            if (makespan, cost) < (best.1, best.0) {
                best = (cost, makespan, c.order.clone(), c.assignment.clone());
            }
        } else {
            c.undo(undo);
        }
    }
    ChainResult { makespan_s: best.1, cost: best.0, genome: (best.2, best.3), evaluations, cut }
}

/// Optimises the schedule of `inst` within the budget of `opts`.
pub fn optimize(inst: &Instance, opts: &OptimizeOptions) -> OptimizeResult {
    let started = Instant::now();
    let chains = opts.chains.max(1);
    let results: Vec<ChainResult> = (0..chains).into_par_iter().map(|c| run_chain(inst, opts, c, started)).collect();
    let best = results
        .iter()
        .reduce(|a, b| if (b.makespan_s, b.cost) < (a.makespan_s, a.cost) { b } else { a })
        .expect("at least one chain");
    let mut builder = Builder::new(inst);
    builder.decode(inst, &best.genome.0, &best.genome.1);
    OptimizeResult {
        best: builder.schedule(inst),
        lower_bound: lower_bound(inst),
        evaluations: results.iter().map(|r| r.evaluations).sum(),
        elapsed: started.elapsed(),
        stopped_by_time_limit: results.iter().any(|r| r.cut),
    }
}
