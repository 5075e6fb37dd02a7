//! The cell layer's errors (the cell file's own are [`crate::CellError`]).

use thiserror::Error;

/// Why the robot's executive or the runtime could not be built from a cell.
#[derive(Debug, Error)]
pub enum SetupError {
    /// A cell field that only shows its problem when the robot is built.
    #[error("{field}: {message}")]
    Field {
        /// The field's path, e.g. `robot.arm`.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The cell file's own error.
    #[error(transparent)]
    Cell(#[from] crate::CellError),
    /// The plan has no agent of a kind the cell needs.
    #[error("the plan has no {0} agent")]
    NoAgent(&'static str),
}

impl SetupError {
    /// A field error.
    pub fn field(field: &'static str, message: impl std::fmt::Display) -> Self {
        SetupError::Field { field, message: message.to_string() }
    }
}

/// Why a robot task could not start.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TaskStartError {
    /// The arm is not localised on the pack.
    #[error("not localised")]
    NotLocalised,
    /// The task's zone has no robot target.
    #[error("zone without robot target")]
    NoTarget,
    /// The kinematics or the controller refused the start.
    #[error("{0}")]
    Arm(String),
}

/// Why a localisation attempt gave no pose.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LocaliseError {
    /// The image is not of the camera model's size.
    #[error("the image is {width} x {height} pixels, the camera model {model_width} x {model_height}")]
    ImageSize {
        /// Image width, px.
        width: usize,
        /// Image height, px.
        height: usize,
        /// The model's width, px.
        model_width: usize,
        /// The model's height, px.
        model_height: usize,
    },
    /// Too few markers, or a pose that does not fit.
    #[error("{reason} (ids seen: {ids:?})")]
    Pose {
        /// The pose estimate's reason.
        reason: String,
        /// Marker ids detected.
        ids: Vec<u32>,
    },
    /// No usable image arrived.
    #[error("{0}")]
    NoImage(String),
}

/// Why an operator report was refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ReportError {
    /// The id names no task of the plan.
    #[error("'{0}' is not a task of the plan")]
    UnknownTask(String),
    /// The task is not the one the operator is doing.
    #[error("'{reported}' is not the operator's current task ({current})")]
    NotCurrent {
        /// The reported id.
        reported: String,
        /// The task running.
        current: String,
    },
    /// No operator task is running.
    #[error("'{0}' reported done, but no operator task is running")]
    NoneRunning(String),
    /// The task may not start now (predecessors, zone) or is not the next one.
    #[error("'{reported}' may not start now: {why}")]
    NotStartable {
        /// The reported id.
        reported: String,
        /// Why.
        why: String,
    },
}

/// Why a simulated run failed.
#[derive(Debug, Error)]
pub enum RunError {
    /// Building the robot or the world failed.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// The world's model failed mid-run (a kinematic or sensor error).
    #[error("simulation: {0}")]
    World(String),
    /// Writing the recording failed.
    #[error("recording: {0}")]
    Recording(#[from] recell_io::recording::RecordingError),
}
