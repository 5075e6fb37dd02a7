//! Errors of the arm crate.

use recell_core::GeometryError;
use recell_kin::KinError;
use thiserror::Error;

/// What went wrong building or running the arm's safety layer.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ArmError {
    /// A sphere model or parameter set is inconsistent.
    #[error("configuration: {0}")]
    Config(String),
    /// A TOML sphere file could not be parsed.
    #[error("sphere file: {0}")]
    Toml(String),
    /// Kinematics failed (wrong joint count, non-finite joint).
    #[error(transparent)]
    Kin(#[from] KinError),
    /// A distance query got invalid input.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
}
