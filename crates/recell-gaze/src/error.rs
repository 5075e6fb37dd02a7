//! Errors of the gaze crate.

use thiserror::Error;

/// What can go wrong reading OpenFace output or configuring the gaze chain.
#[derive(Debug, Error)]
pub enum GazeError {
    /// The header lacks a column the reader needs.
    #[error("line {line}: OpenFace header has no column `{column}` (is this a FeatureExtraction CSV?)")]
    MissingColumn {
        /// 1-based line of the header in the source.
        line: u64,
        /// Name of the missing column.
        column: &'static str,
    },
    /// The source ended (or holds only blank lines) before a header.
    #[error("no OpenFace header found")]
    NoHeader,
    /// Reading the source failed.
    #[error("reading {source_name}: {error}")]
    Io {
        /// File name or `stdin`.
        source_name: String,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A filter specification could not be parsed.
    #[error("filter `{spec}`: {reason}")]
    BadFilter {
        /// The text given.
        spec: String,
        /// What was expected.
        reason: String,
    },
    /// A configuration value is out of range.
    #[error("configuration `{field}`: {reason}")]
    BadConfig {
        /// Field name.
        field: &'static str,
        /// What was expected.
        reason: String,
    },
    /// Kinematics failed (should not happen with a valid configuration).
    #[error(transparent)]
    Kin(#[from] recell_kin::KinError),
}
