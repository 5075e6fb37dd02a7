//! Why a cell file could not be used.

use thiserror::Error;

/// Why a cell file could not be used.
#[derive(Debug, Error)]
pub enum CellError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML does not match the cell schema (toml's message names the key and line).
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// What is wrong, with the line.
        message: String,
    },
    /// A field has an impossible value.
    #[error("{file}: {field}: {message}")]
    Field {
        /// The file.
        file: String,
        /// The field's path, e.g. `zone[3].robot_station`.
        field: String,
        /// What is wrong.
        message: String,
    },
}
