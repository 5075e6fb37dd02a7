//! The dissertation's method (section 2.3): randomised list scheduling,
//! repeated with many seeds, the best schedule kept.
//!
//! One run: while tasks remain, pick uniformly at random one of the eligible
//! tasks (all predecessors already scheduled) and give it to the capable agent
//! that would finish it first (ties: the lower agent index); the builder puts
//! it at its earliest feasible time. Run `i` of seed `s` draws from the ChaCha8
//! stream `i` of key `s`, so results do not depend on the number of threads.

use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::model::Instance;
use crate::schedule::Schedule;
use crate::sgs::Builder;

/// Reusable buffers of random runs (no allocation per run after the first).
#[derive(Debug, Clone)]
pub struct RandomScheduler {
    builder: Builder,
    remaining_preds: Vec<usize>,
    eligible: Vec<usize>,
}

impl RandomScheduler {
    /// Buffers for `inst`.
    pub fn new(inst: &Instance) -> Self {
        RandomScheduler {
            builder: Builder::new(inst),
            remaining_preds: vec![0; inst.tasks.len()],
            eligible: Vec::with_capacity(inst.tasks.len()),
        }
    }

    /// One randomised list-scheduling run; returns its makespan. The schedule
    /// stays in [`builder`](Self::builder).
    pub fn run(&mut self, inst: &Instance, rng: &mut impl Rng) -> f64 {
        self.builder.reset(inst);
        self.eligible.clear();
        for (i, t) in inst.tasks.iter().enumerate() {
            self.remaining_preds[i] = t.predecessors.len();
            if t.predecessors.is_empty() {
                self.eligible.push(i);
            }
        }
        while !self.eligible.is_empty() {
            let k = rng.random_range(0..self.eligible.len());
            let task = self.eligible.swap_remove(k);
            let mut best: Option<(usize, crate::sgs::Placement)> = None;
            for a in 0..inst.agents.len() {
                if inst.mode(task, a).is_none() {
                    continue;
                }
                let p = self.builder.place(inst, task, a);
                if best.is_none_or(|(_, b)| p.end_s < b.end_s) {
                    best = Some((a, p));
                }
            }
            let (agent, placement) = best.expect("validated instance: some agent can do every task");
            self.builder.commit(inst, task, agent, placement);
            for &s in inst.successors(task) {
                self.remaining_preds[s] -= 1;
                if self.remaining_preds[s] == 0 {
                    self.eligible.push(s);
                }
            }
        }
        self.builder.makespan_s()
    }

    /// The builder holding the last run's schedule.
    pub fn builder(&self) -> &Builder {
        &self.builder
    }
}

/// The random number generator of run `run` under `seed`.
pub fn run_rng(seed: u64, run: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(run);
    rng
}

/// Result of many random runs.
#[derive(Debug, Clone)]
pub struct RandomResult {
    /// The best schedule (lowest makespan, first run on ties).
    pub best: Schedule,
    /// Index of the run that produced it.
    pub best_run: u64,
    /// The makespan of every run, in run order (fig. 2.6).
    pub makespans_s: Vec<f64>,
    /// Commit order and assignment of the best run (a start for searches).
    pub best_genome: (Vec<usize>, Vec<usize>),
}

/// Runs `runs` randomised list schedules with `seed`, in parallel, calling
/// `progress(done)` after each batch. Deterministic for a given seed.
pub fn random_search(inst: &Instance, runs: u64, seed: u64, progress: &(dyn Fn(u64) + Sync)) -> RandomResult {
    const BATCH: u64 = 4096;
    let runs = runs.max(1);
    let mut makespans_s = vec![0.0; runs as usize];
    let done = std::sync::atomic::AtomicU64::new(0);
    makespans_s.par_chunks_mut(BATCH as usize).enumerate().for_each_init(
        || RandomScheduler::new(inst),
        |sched, (chunk, out)| {
            for (k, m) in out.iter_mut().enumerate() {
                let run = chunk as u64 * BATCH + k as u64;
                *m = sched.run(inst, &mut run_rng(seed, run));
            }
            let d = done.fetch_add(out.len() as u64, std::sync::atomic::Ordering::Relaxed) + out.len() as u64;
            progress(d);
        },
    );
    let best_run = makespans_s.iter().enumerate().fold(0, |b, (i, &m)| if m < makespans_s[b] { i } else { b }) as u64;
    let mut sched = RandomScheduler::new(inst);
    sched.run(inst, &mut run_rng(seed, best_run));
    RandomResult {
        best: sched.builder().schedule(inst),
        best_run,
        makespans_s,
        best_genome: sched.builder().genome(inst.tasks.len()),
    }
}
