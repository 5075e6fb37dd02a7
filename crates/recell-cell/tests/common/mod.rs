//! `recell_cell::simulate`'s loop with the runtime options a test chose,
//! for the tests that compare runs measured in different ways.

use recell_cell::cell::Cell;
use recell_cell::replan::PlanReply;
use recell_cell::run::SimOptions;
use recell_cell::runtime::{CellRun, CellRuntime, RuntimeOptions};
use recell_cell::sim_world::SimWorld;
use recell_plan::Schedule;

/// Runs the cell to its end (or `sim.max_time_s`) with `runtime_options`;
/// `observe` sees the runtime after every tick.
pub fn run_cell(
    cell: &Cell,
    schedule: &Schedule,
    options: &SimOptions,
    runtime_options: RuntimeOptions,
    observe: &mut dyn FnMut(&CellRuntime),
) -> CellRun {
    let mut runtime = CellRuntime::new(cell, schedule, runtime_options).unwrap();
    let mut world = SimWorld::new(cell, options).unwrap();
    let max_ticks = (cell.file.sim.max_time_s / world.dt_s()).ceil() as u64;
    let mut reply: Option<PlanReply> = None;
    for _ in 0..=max_ticks {
        world.sense();
        let out = runtime.tick(&world.input(reply.as_ref()));
        observe(&runtime);
        reply = if out.plan_request { runtime.plan_request().map(|r| r.solve()) } else { None };
        world.apply(&out).unwrap();
        if out.done && world.operator_done() {
            break;
        }
    }
    runtime.finish().unwrap()
}
