//! CPU time of one whole-cell cycle in sweep mode (no report, no recording,
//! no samples kept): `cargo run --release -p recell-cell --example
//! cell_sweep_speed -- [RUNS] [TASKS]`. Prints the cell time simulated per
//! second of CPU (the real-time factor per core) and the CPU time per
//! control tick, for each run and the median.

use std::time::Instant;

use recell_cell::cell::Cell;
use recell_cell::run::{SimOptions, plan, simulate};

/// CPU time of this thread, s (Linux: `/proc/thread-self/schedstat`).
fn thread_cpu_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|n| n.parse::<f64>().ok()))
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let runs: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(3);
    let tasks: Option<usize> = args.next().and_then(|a| a.parse().ok());
    let mut cell = Cell::bundled().expect("the bundled cell");
    if let Some(n) = tasks {
        cell = cell.with_first_tasks(n).expect("tasks");
    }
    let schedule = plan(&cell);
    let mut factors = Vec::new();
    for seed in 0..runs as u64 {
        let options = SimOptions { seed: Some(seed), keep_samples: false, ..SimOptions::default() };
        let (cpu0, wall0) = (thread_cpu_s(), Instant::now());
        let run = simulate(&cell, &schedule, &options, None).expect("run");
        let (cpu, wall) = (thread_cpu_s() - cpu0, wall0.elapsed().as_secs_f64());
        let ticks = run.metrics.sim_time_s * cell.file.robot.task.rate_hz;
        let factor = run.metrics.sim_time_s / cpu;
        println!(
            "seed {seed}: {:.0} s of cell time in {cpu:.2} s CPU ({wall:.2} s wall): {factor:.0}x real time per core, {:.2} us per tick",
            run.metrics.sim_time_s,
            cpu / ticks * 1e6
        );
        factors.push(factor);
    }
    factors.sort_by(f64::total_cmp);
    println!("median {:.0}x real time per core over {runs} runs", factors[factors.len() / 2]);
}
