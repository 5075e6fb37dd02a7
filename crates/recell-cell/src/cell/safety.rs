//! The safety section: the SSM supervisor, skeleton fusion and the task
//! clock while the arm is repelled.

use recell_arm::SupervisorParams;
use recell_core::skeleton::FusionParams;
use serde::{Deserialize, Serialize};

/// Safety settings.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetySection {
    /// The SSM supervisor (arm and base).
    #[serde(default)]
    pub supervisor: SupervisorParams,
    /// Multi-camera skeleton fusion.
    #[serde(default)]
    pub fusion: FusionParams,
    /// The task clock slows down while the arm is repelled (so the arm resumes where it left).
    #[serde(default = "yes")]
    pub pause_task_when_repelled: bool,
}

fn yes() -> bool {
    true
}

impl Default for SafetySection {
    fn default() -> Self {
        Self {
            supervisor: SupervisorParams::default(),
            fusion: FusionParams::default(),
            pause_task_when_repelled: true,
        }
    }
}
