//! Errors of the geometry routines.

use thiserror::Error;

/// Why a geometric computation could not give a meaningful answer.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeometryError {
    /// An input coordinate or radius was NaN or infinite.
    #[error("non-finite input: {0}")]
    NonFinite(&'static str),
    /// A radius was negative.
    #[error("negative radius {radius} for {what}")]
    NegativeRadius {
        /// The shape whose radius is wrong.
        what: &'static str,
        /// The offending value in metres.
        radius: f64,
    },
    /// Points that should span a frame coincide or lie on one line.
    #[error("degenerate point set: {0}")]
    Degenerate(String),
    /// Two point lists that must correspond have different lengths.
    #[error("point lists differ in length: {0} vs {1}")]
    LengthMismatch(usize, usize),
    /// Too few points for the method.
    #[error("need at least {needed} points, got {got}")]
    TooFewPoints {
        /// Minimum number of points.
        needed: usize,
        /// Number supplied.
        got: usize,
    },
}
