//! The cell file as written: its sections.

use serde::{Deserialize, Serialize};

use super::plan::default_plan;
use super::{
    GazeSection, KinectSection, OperatorSection, PlanSection, ReplanSection, RobotSection, RosSection, SafetySection,
    SimSection, WorkbenchSection, ZoneSection, bundled,
};

/// The cell file as written.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellFile {
    /// Name of the cell.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The plan.
    #[serde(default = "default_plan")]
    pub plan: PlanSection,
    /// The workbench.
    pub workbench: WorkbenchSection,
    /// Zones placed in the cell.
    #[serde(rename = "zone")]
    pub zones: Vec<ZoneSection>,
    /// The table's marker map (`bundled` or a path), in the pack frame.
    #[serde(default = "bundled")]
    pub markers: String,
    /// The robot.
    pub robot: RobotSection,
    /// The operator.
    pub operator: OperatorSection,
    /// Skeleton cameras.
    #[serde(rename = "kinect")]
    pub kinects: Vec<KinectSection>,
    /// Safety.
    #[serde(default)]
    pub safety: SafetySection,
    /// Optional gaze cue.
    #[serde(default)]
    pub gaze: Option<GazeSection>,
    /// Simulation.
    #[serde(default)]
    pub sim: SimSection,
    /// ROS 2.
    #[serde(default)]
    pub ros: RosSection,
    /// Re-planning while the cell runs.
    #[serde(default)]
    pub replan: ReplanSection,
}
