//! The cell file (TOML): the workbench and the battery on it, the zones with
//! the stations where the base parks and the spots where the operator stands,
//! the table markers, the robot (base, arm, camera, spheres), the operator,
//! the skeleton cameras, the safety settings, the optional gaze cue, the
//! simulation and the ROS 2 settings.
//!
//! Frames: `world` is the floor frame of the cell (z up, origin under the
//! table centre); the *pack* frame is the battery's (the planner's zone
//! coordinates, x along the pack from its front edge, y across, z up from the
//! tray floor), with axes parallel to the world's and its origin at
//! `workbench.pack_origin_in_world_m`. The marker map is in the pack frame.

mod error;
mod file;
mod frames;
mod load;
mod operator;
mod plan;
mod robot;
mod ros;
mod safety;
mod sim;
mod validate;
mod workbench;

pub use error::CellError;
pub use file::CellFile;
pub use frames::{iso, world_from_base};
pub use load::{Cell, CellZone};
pub use operator::{GazeSection, KinectSection, OperatorSection};
pub use plan::{PlanSection, ReplanSection};
pub use robot::{ArmTaskSection, CameraSection, NavSection, RobotSection};
pub use ros::{ArmDriver, BaseDriver, RosSection};

pub use crate::ros_profiles::{CameraTransport, PoseDriver, SkeletonDriver};
pub use safety::SafetySection;
pub use sim::SimSection;
pub use validate::{MAX_CHAINS, MAX_ITERATIONS, MAX_RECORDED_SAMPLES, MAX_TICKS};
pub use workbench::{WorkbenchSection, ZoneSection};

/// The bundled Chevrolet Bolt 2017 cell.
pub const BUNDLED_CELL: &str = include_str!("../../data/bolt_cell.toml");
/// The bundled cell's marker map: the Bolt pack's markers and objects.
pub const BUNDLED_MARKERS: &str = include_str!("../../data/bolt_table_markers.toml");
const BUNDLED_CAMERA: &str = recell_vision::bundled::REALSENSE_D435_1280X720_TOML;
const BUNDLED_PLAN_CELL: &str = recell_plan::bundled::BOLT_CELL_TOML;

fn bundled() -> String {
    "bundled".into()
}
