//! The whole recell cell: the cell file ([`cell`]); the runtime that runs it
//! whoever drives it ([`runtime`]), around the executive that runs the
//! planner's schedule on the robot ([`executive`]), the localisation from
//! marker images ([`localise`]) and re-planning ([`replan`]); the simulated
//! world ([`sim_world`], with the simulated operator of [`operator`]) and
//! the in-process simulation driver with faults ([`run`]); whole-cell
//! sweeps ([`sweep`]); and the log that becomes an MCAP recording and an
//! HTML report ([`log`]); the cell's state as the ROS 2 messages ROS tools
//! show ([`ros_outputs`]). The types they share are in [`types`], the errors
//! in [`error`].

#![warn(missing_docs)]

pub mod cell;
pub mod error;
pub mod executive;
pub mod localise;
pub mod log;
pub mod operator;
pub mod replan;
pub mod ros_outputs;
pub mod ros_profiles;
pub mod run;
pub mod runtime;
mod separation;
pub mod sim_world;
pub mod sweep;
pub mod types;

pub use cell::{Cell, CellError, CellFile};
pub use error::{LocaliseError, ReportError, RunError, SetupError, TaskStartError};
pub use executive::{Dispatcher, HumanByPlan, HumanByReports, Perception, RobotAgent, RobotCommand, RobotPhase};
pub use log::CellLog;
pub use run::{Behaviours, Faults, Intrusion, PoseJump, SimOptions, SuddenReach, plan, simulate};
pub use runtime::{CellInput, CellOutput, CellRun, CellRuntime, OperatorInterface, OperatorReport, RuntimeOptions};
pub use types::{CellMetrics, CellSample, Event, EventKind, Localisation};
