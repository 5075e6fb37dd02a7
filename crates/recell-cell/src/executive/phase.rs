//! The robot's phases within a task.

use serde::{Deserialize, Serialize};

/// Where the robot is in its task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "phase")]
pub enum RobotPhase {
    /// Choosing the next task.
    Select,
    /// Driving to the task's station.
    Drive {
        /// Task index.
        task: usize,
    },
    /// Changing tools.
    ToolChange {
        /// Task index.
        task: usize,
        /// Until, s.
        until_s: f64,
    },
    /// Looking at the markers.
    Localise {
        /// Task index.
        task: usize,
        /// Attempts so far.
        attempts: u32,
        /// Next attempt at, s.
        next_s: f64,
    },
    /// Waiting for predecessors or for the operator to leave the zone.
    WaitZone {
        /// Task index.
        task: usize,
    },
    /// The arm's cycle.
    Arm {
        /// Task index.
        task: usize,
    },
    /// No tasks left.
    Done,
}
