//! The fully resolved instance as JSON, so that other solvers can run on
//! exactly the same problem (`recell plan --export FILE.json`).
//!
//! ```text
//! {
//!   "format": "recell-plan-instance", "version": 1, "time_unit": "s",
//!   "zones":  [{"id", "position_m": [x, y, z] | null}],
//!   "tools":  ["nutrunner", ...],
//!   "agents": [{"id", "kind": "human"|"robot", "start_zone": <zone index>,
//!               "speed_m_per_s", "tool_change_s"}],
//!   "tasks":  [{"id", "description", "zone": <zone index>,
//!               "predecessors": [<task index>...],
//!               "modes": {"human": {"duration_s", "tool": <tool index>} | null,
//!                         "robot": {...} | null}}],
//!   "travel_time_s": [<agent>][<from zone>][<to zone>]
//! }
//! ```
//!
//! Indices are positions in the arrays (0-based). Times are seconds. The
//! model the numbers mean is in the crate documentation.

use serde::{Deserialize, Serialize};

use crate::model::Instance;

/// A mode in the export.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportMode {
    /// Duration, s.
    pub duration_s: f64,
    /// Index into `tools`.
    pub tool: usize,
}

/// Both kinds' modes of a task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportModes {
    /// Human mode, `null` if humans cannot do it.
    pub human: Option<ExportMode>,
    /// Robot mode, `null` if robots cannot do it.
    pub robot: Option<ExportMode>,
}

/// A task in the export.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportTask {
    /// Id.
    pub id: String,
    /// Free text.
    pub description: String,
    /// Zone index.
    pub zone: usize,
    /// Predecessor task indices.
    pub predecessors: Vec<usize>,
    /// Per-kind modes.
    pub modes: ExportModes,
}

/// A zone in the export.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportZone {
    /// Id.
    pub id: String,
    /// Position, m, if known.
    pub position_m: Option<[f64; 3]>,
}

/// An agent in the export.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportAgent {
    /// Id.
    pub id: String,
    /// "human" or "robot".
    pub kind: String,
    /// Start zone index.
    pub start_zone: usize,
    /// Speed, m/s.
    pub speed_m_per_s: f64,
    /// Tool-change time, s.
    pub tool_change_s: f64,
}

/// The whole exported instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportedInstance {
    /// Always "recell-plan-instance".
    pub format: String,
    /// Format version (1).
    pub version: u32,
    /// Always "s".
    pub time_unit: String,
    /// Zones.
    pub zones: Vec<ExportZone>,
    /// Tool names.
    pub tools: Vec<String>,
    /// Agents.
    pub agents: Vec<ExportAgent>,
    /// Tasks.
    pub tasks: Vec<ExportTask>,
    /// `travel_time_s[agent][from][to]`, s.
    pub travel_time_s: Vec<Vec<Vec<f64>>>,
}

/// The export of `inst`.
pub fn export(inst: &Instance) -> ExportedInstance {
    let nz = inst.zones.len();
    let mode = |m: Option<crate::model::Mode>| m.map(|m| ExportMode { duration_s: m.duration_s, tool: m.tool });
    ExportedInstance {
        format: "recell-plan-instance".into(),
        version: 1,
        time_unit: "s".into(),
        zones: inst.zones.iter().map(|z| ExportZone { id: z.id.clone(), position_m: z.position_m }).collect(),
        tools: inst.tools.clone(),
        agents: inst
            .agents
            .iter()
            .map(|a| ExportAgent {
                id: a.id.clone(),
                kind: a.kind.name().into(),
                start_zone: a.start_zone,
                speed_m_per_s: a.speed_m_per_s,
                tool_change_s: a.tool_change_s,
            })
            .collect(),
        tasks: inst
            .tasks
            .iter()
            .map(|t| ExportTask {
                id: t.id.clone(),
                description: t.description.clone(),
                zone: t.zone,
                predecessors: t.predecessors.clone(),
                modes: ExportModes { human: mode(t.modes[0]), robot: mode(t.modes[1]) },
            })
            .collect(),
        travel_time_s: (0..inst.agents.len())
            .map(|a| (0..nz).map(|i| (0..nz).map(|j| inst.travel_s(a, i, j)).collect()).collect())
            .collect(),
    }
}
