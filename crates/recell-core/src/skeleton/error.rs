//! Why skeleton data could not be used.

use thiserror::Error;

/// Why skeleton data could not be used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SkeletonError {
    /// No camera delivered a fresh frame.
    #[error("no camera has a frame younger than {max_age_s} s at t = {now_s} s")]
    NoFreshCamera {
        /// Time of the query, s.
        now_s: f64,
        /// Age limit, s.
        max_age_s: f64,
    },
    /// A frame names a camera that is not configured.
    #[error("frame from camera {camera}, but only {cameras} cameras are configured")]
    UnknownCamera {
        /// Camera index in the frame.
        camera: u32,
        /// Number of cameras.
        cameras: usize,
    },
    /// A line of a CSV recording is malformed.
    #[error("line {line}: {message}")]
    Csv {
        /// 1-based line number (the header is line 1).
        line: usize,
        /// What is wrong.
        message: String,
    },
}
