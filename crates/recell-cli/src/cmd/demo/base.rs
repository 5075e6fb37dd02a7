//! Demo leg: the TIAGo base drives from its dock around the workbench to the
//! arm's working pose while the operator walks to their place at the table
//! (the bundled `cell-a-base` scenario with a walking operator).

use std::path::Path;

use recell_sim::{RunOptions, World};
use serde_json::json;

use super::Leg;
use crate::cmd::sim::{load, scenario_error, write_outputs};
use crate::output::Output;

/// The operator walks in from the south-east to their place at the table,
/// across the base's way, starting 2 s into the run.
const WALKING_OPERATOR: &str =
    "people.0.walk={ kind = \"waypoints\", points = [[0.8, -2.6], [-0.2, -0.9]], speed_m_s = 0.2, start_time_s = 2.0 }";

pub fn run(dir: &Path, out: &Output) -> anyhow::Result<Leg> {
    out.status("demo: TIAGo base from the dock to the workbench past a walking operator");
    let (source, scenario) = load("cell-a-base", &[WALKING_OPERATOR.to_string()])?;
    let world = World::new(scenario.clone(), source.dir.as_deref()).map_err(scenario_error)?;
    let r = world.run(RunOptions { seed: 0, record: true });
    let files = write_outputs(dir, &scenario, &r, "base_cell_a")?;
    let m = &r.metrics;
    let op = m.approaches.iter().find(|a| a.name == "operator");
    let table = m.approaches.iter().find(|a| a.name == "workbench");
    let summary = format!(
        "Base — TIAGo dock to workbench ({} around the table), past the walking operator:\n  {} in {:.1} s, path {:.2} m; closest to the operator {:.3} m (footprints touch at {:.2} m), to the table {:.3} m from its edge (base radius {:.2} m)\n",
        match m.sense {
            Some(recell_nav::Sense::CounterClockwise) => "counter-clockwise",
            Some(recell_nav::Sense::Clockwise) => "clockwise",
            None => "no sense chosen",
        },
        if m.reached_goal { "goal pose reached" } else { "goal pose NOT reached" },
        m.time_to_goal_s.unwrap_or(m.duration_s),
        m.path_length_m,
        op.map_or(f64::NAN, |a| a.min_distance_m),
        op.map_or(f64::NAN, |a| a.safety_distance_m),
        table.map_or(f64::NAN, |a| a.min_distance_m),
        m.safety_radius_m,
    );
    Ok(Leg { name: "base", json: json!({"metrics": m, "files": files}), summary })
}
