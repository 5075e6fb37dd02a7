//! Gaze-driven arm control (dissertation sections 4.1 and 4.3).
//!
//! - [`openface`]: the CSV OpenFace 2.0's FeatureExtraction and
//!   FaceLandmarkVidMulti write, from a finished file, standard input, or a
//!   file still being written.
//! - [`blink`]: blink samples removed (AU45, or the gaze's own excursion).
//! - [`calibrate`]: the per-person calibration from fixations on known points.
//! - [`target`]: from a sample to the gaze point on the work plane in the
//!   robot base frame (gaze ray and camera calibration, or the angle mapping).
//! - [`filter`]: moving mean and One Euro filter on the timestamped stream.
//! - [`saccade`]: the saccade-reset filter (a growing mean restarted at
//!   each detected saccade).
//! - [`fixation`]: the arm follows fixations (I-DT), not samples.
//! - [`controller`]: the gaze-following UR5 controller (`step` allocates nothing).
//! - [`sim`]: a simulated UR5; [`synth`]: a synthetic operator writing
//!   OpenFace-format rows; [`eval`]: the experiment loop and its metrics.
#![warn(missing_docs)]

pub mod blink;
pub mod calibrate;
pub mod controller;
pub mod error;
pub mod eval;
pub mod filter;
pub mod fixation;
pub mod openface;
pub mod saccade;
pub mod sim;
pub mod synth;
pub mod target;

pub use blink::{BlinkConfig, BlinkCounts, BlinkGate, BlinkSource};
pub use calibrate::{CalibrationPoint, EyeOffsets, GazeCalibration, calibrate};
pub use controller::{FollowerConfig, FollowerOutput, GazeFollower, GazeInput, Mode};
pub use error::GazeError;
pub use filter::{FilterSpec, GazeFilter, MovingMean, OneEuro, OneEuroParams};
pub use fixation::{FixationConfig, FixationHold};
pub use openface::{
    ColumnSet, Columns, FaceChoice, GazeSample, HeadPose, ReadResult, ReaderConfig, SkipCounts, TailReader, read_all,
};
pub use saccade::{SaccadeCounts, SaccadeEvent, SaccadeReset, SaccadeResetParams};
pub use sim::SimUr5;
pub use target::{AngleMapping, GazeRayMapping, GazeTarget, LinearAngleMapping, SetupGeometry};
