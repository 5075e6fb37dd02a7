//! How to plan a pack's disassembly: the bundled Chevrolet Bolt 2017 task
//! table and cell, the dissertation's random list scheduling against the
//! optimiser, each schedule checked by the independent validator, and the
//! best one printed agent by agent with its travel, tool changes and stops.
//!
//! `cargo run --release -p recell-plan --example plan_pack`

use recell_plan::{bundled, optimize, random, validate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let instance = bundled::bolt();
    let random_best = random::random_search(&instance, 80, 1, &|_| {});
    validate::validate(&instance, &random_best.best).map_err(|v| format!("random schedule: {v:?}"))?;
    let options = optimize::OptimizeOptions { iterations: 20_000, initial_runs: 100, chains: 2, ..Default::default() };
    let optimised = optimize::optimize(&instance, &options);
    validate::validate(&instance, &optimised.best).map_err(|v| format!("optimised schedule: {v:?}"))?;
    println!(
        "{} tasks; best of 80 random schedules {:.0} s, optimised {:.0} s, lower bound {:.0} s",
        instance.tasks.len(),
        random_best.best.makespan_s,
        optimised.best.makespan_s,
        optimised.lower_bound.value_s
    );
    for (agent, sequence) in instance.agents.iter().zip(&optimised.best.agents) {
        println!("\n{} ({} tasks):", agent.id, sequence.tasks.len());
        for t in &sequence.tasks {
            println!(
                "  {:>7.1}–{:>7.1} s  {:<4} travel {:>5.1} s, tool change {:>4.1} s, waiting {:>5.1} s, zone stop {:>5.1} s",
                t.start_s, t.end_s, instance.tasks[t.task].id, t.travel_s, t.tool_change_s, t.wait_s, t.blocked_s
            );
        }
    }
    Ok(())
}
