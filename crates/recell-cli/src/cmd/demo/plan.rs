//! Demo leg: the disassembly plan of the Chevrolet Bolt 2017 pack for one
//! operator and one robot (chapter 2): the random method's best of 20 000
//! runs, the optimiser's schedule, each agent's task list and the Gantt chart.

use std::path::Path;

use serde_json::json;

use super::Leg;
use crate::cmd::plan::{Method, PlanArgs, plan, write_plots};
use crate::output::Output;

pub fn run(dir: &Path, out: &Output) -> anyhow::Result<Leg> {
    out.status("demo: disassembly plan of the Chevrolet Bolt 2017 pack (operator + robot)");
    let args = PlanArgs {
        tasks: None,
        cell: None,
        synthetic: None,
        humans: None,
        robots: None,
        method: Method::Optimize,
        runs: 20_000,
        seed: 1,
        time_limit: 5.0,
        // A fixed budget, so the demo's plan is the same on every machine.
        iterations: Some(100_000),
        export: None,
        out: None,
    };
    let inst = crate::cmd::plan::load_instance(&args)?;
    let outcome = plan(inst, &args, true)?;
    let plots = write_plots(&outcome, dir, "plan_")?;
    let inst = &outcome.instance;
    let j = &outcome.json;
    let mut summary = format!(
        "Disassembly plan — Chevrolet Bolt 2017, {} steps, operator + robot:\n  random list scheduling, best of {} runs: {:.0} s; optimiser: {:.0} s; lower bound {:.0} s\n",
        inst.tasks.len(),
        j["random"]["runs"],
        j["random"]["best_s"].as_f64().unwrap_or(0.0),
        outcome.schedule.makespan_s,
        j["lower_bound_s"].as_f64().unwrap_or(0.0),
    );
    let mut lists = Vec::new();
    for (a, seq) in outcome.schedule.agents.iter().enumerate() {
        let t = outcome.schedule.totals(a);
        summary += &format!(
            "  {} ({}): {} tasks, busy {:.0} s, stopped {:.0} s, idle {:.0} s\n",
            inst.agents[a].id,
            inst.agents[a].kind,
            seq.tasks.len(),
            t.busy_s,
            t.blocked_s,
            t.idle_s
        );
        let items: Vec<String> =
            seq.tasks.iter().map(|x| format!("{} {:.0}–{:.0}", inst.tasks[x.task].id, x.start_s, x.end_s)).collect();
        for chunk in items.chunks(8) {
            summary += &format!("    {}\n", chunk.join(", "));
        }
        lists.push(json!({
            "agent": inst.agents[a].id,
            "kind": inst.agents[a].kind.name(),
            "tasks": seq.tasks.iter().map(|x| json!({
                "task": inst.tasks[x.task].id,
                "description": inst.tasks[x.task].description,
                "start_s": x.start_s,
                "end_s": x.end_s,
            })).collect::<Vec<_>>(),
        }));
    }
    Ok(Leg {
        name: "plan",
        json: json!({
            "makespan_s": outcome.schedule.makespan_s,
            "lower_bound_s": j["lower_bound_s"],
            "random_best_s": j["random"]["best_s"],
            "random_runs": j["random"]["runs"],
            "task_lists": lists,
            "plots": plots,
        }),
        summary,
    })
}
