//! Demo leg: the FR3 unscrews a bolt while the operator reaches across its
//! workspace (experiment test 4 of 5.4.3, ρ = 0.40), under the safety
//! supervisor; plots of the TCP path and of the distances per link group.

use std::path::Path;

use serde_json::json;

use super::Leg;
use crate::cmd::sim_arm::{run_named, summary};
use crate::output::Output;

pub fn run(dir: &Path, out: &Output) -> anyhow::Result<Leg> {
    out.status("demo: FR3 and operator (franka-exp-4)");
    let quiet = Output::new(true);
    let doc = run_named("franka-exp-4", &[], 1, Some(dir), &quiet)?;
    let mut text = String::from("Arm and operator — ");
    text += &summary(&doc);
    Ok(Leg { name: "arm", json: json!(doc), summary: text })
}
