//! Errors of the vision routines.

use thiserror::Error;

/// Why a vision computation or a vision file could not be used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum VisionError {
    /// A dictionary name that is not one of OpenCV's predefined ones.
    #[error("unknown dictionary '{0}' (expected e.g. 6x6_100, 4x4_50, 7x7_1000, aruco_original)")]
    UnknownDictionary(String),
    /// A marker id outside the dictionary.
    #[error("marker id {id} is not in {dictionary} (ids 0..{count})")]
    IdOutOfRange {
        /// The requested id.
        id: u32,
        /// The dictionary's name.
        dictionary: String,
        /// Number of markers in the dictionary.
        count: usize,
    },
    /// A camera, map or calibration file field has an impossible value.
    #[error("invalid {field}: {reason}")]
    InvalidField {
        /// The field's name, as written in the file.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A file could not be parsed.
    #[error("cannot parse {what}: {reason}")]
    Parse {
        /// What was being parsed.
        what: &'static str,
        /// The parser's message (with line and column).
        reason: String,
    },
    /// A field of an OpenCV file (dictionary, detector parameters) is missing,
    /// malformed or impossible; `field` is empty for a syntax error.
    #[error("{}{reason}", location(.line, .field))]
    FileField {
        /// The 1-based line (0 when the field is missing altogether).
        line: usize,
        /// The field's name as written in the file.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// An image buffer does not match its declared size.
    #[error("image buffer of {got} bytes does not match {width}x{height}")]
    ImageSize {
        /// Declared width in pixels.
        width: usize,
        /// Declared height in pixels.
        height: usize,
        /// Actual buffer length.
        got: usize,
    },
    /// A geometric computation had no meaningful answer.
    #[error("degenerate geometry: {0}")]
    Degenerate(String),
    /// Not enough data for the method.
    #[error("need at least {needed} {what}, got {got}")]
    TooFew {
        /// What is counted.
        what: &'static str,
        /// Minimum number.
        needed: usize,
        /// Number supplied.
        got: usize,
    },
}

/// "line 7: marker_3: ", "marker_3: " (missing field) or "line 7: " (syntax).
fn location(line: &usize, field: &str) -> String {
    match (*line, field.is_empty()) {
        (0, true) => String::new(),
        (0, false) => format!("{field}: "),
        (l, true) => format!("line {l}: "),
        (l, false) => format!("line {l}: {field}: "),
    }
}

impl From<recell_core::GeometryError> for VisionError {
    fn from(e: recell_core::GeometryError) -> Self {
        VisionError::Degenerate(e.to_string())
    }
}
