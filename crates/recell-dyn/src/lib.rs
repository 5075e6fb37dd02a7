//! Dynamics of a wheeled mobile manipulator (dissertation Chapter 3).
//!
//! - [`params`]: robot files (MiR250, TIAGo base) and identifiable parameters.
//! - [`friction`]: slip ratio, slip angle and the piecewise-linear tyre curves.
//! - [`model`]: the planar base model with casters, normal loads, motors and
//!   cascaded PI loops, Newton–Euler with the arm's wrench.
//! - [`sim`]: inputs over time, the RK4 integrator and its step-error check.
//! - [`runs`]: recorded runs and input files (CSV), with line-numbered errors.
//! - [`calibration`]: odometry frame vs motion-capture frame (section 3.5.2).
//! - [`sensitivity`], [`identify`]: parameter influence and bounded
//!   Levenberg–Marquardt identification from several starts, with validation.
//! - [`uncertainty`]: block-robust intervals and identifiability (Fisher
//!   information, correlations, weak directions).
//! - [`design`]: which run types (and designed excitations) would determine
//!   the parameters the runs leave free.
//! - [`generate`]: synthetic "measured" runs of Tables 3.3–3.4.
//! - [`monitor`]: the digital-twin check of a run against the model.
#![warn(missing_docs)]

pub mod calibration;
pub mod design;
pub mod friction;
pub mod generate;
pub mod identify;
pub mod model;
pub mod monitor;
pub mod params;
pub mod runs;
pub mod sensitivity;
pub mod sim;
pub mod uncertainty;

use thiserror::Error;

pub use model::{ArmLoad, BaseModel, Diagnostics, State};
pub use params::{BaseParams, ParamId};

/// What went wrong in the dynamics crate.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DynError {
    /// A robot file or parameter value is wrong.
    #[error("parameters: {0}")]
    Params(String),
    /// An input (series, trajectory, option) is wrong.
    #[error("input: {0}")]
    Input(String),
    /// A CSV file is malformed at a line.
    #[error("{file}, line {line}: {message}")]
    Csv {
        /// File name as given.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The simulation produced non-finite numbers.
    #[error("simulation diverged at t = {t:.4} s")]
    Diverged {
        /// Time of the first non-finite state.
        t: f64,
    },
    /// Registration of the calibration points failed.
    #[error("calibration: {0}")]
    Calibration(String),
    /// Identification could not proceed.
    #[error("identification: {0}")]
    Identify(String),
}
