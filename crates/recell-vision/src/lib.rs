//! Vision for the recell cell: OpenCV-compatible ArUco dictionaries, a marker
//! detector written from scratch (adaptive threshold, contours, quadrilateral
//! candidates, perspective removal, bit sampling, dictionary lookup with
//! rotation and error correction, sub-pixel corners), a pinhole camera with
//! Brown–Conrady distortion, planar square pose (IPPE with both candidates,
//! then Levenberg–Marquardt refinement), multi-marker pose against a marker
//! map, the localisation chain of the dissertation (eq. 5.2–5.4, 5.29), the
//! cell's calibrations, and a synthetic renderer for tests and simulation.
//!
//! Pixel convention (OpenCV's): the centre of the top-left pixel is (0, 0),
//! x to the right, y down. Marker corners are reported in OpenCV's order: the
//! printed marker's top-left, top-right, bottom-right, bottom-left. A marker's
//! frame has its origin at the marker centre, x to the printed right, y to the
//! printed top, z out of the printed face (towards the viewer).
#![warn(missing_docs)]

pub mod board;
pub mod bundled;
pub mod calibration;
pub mod camera;
pub mod chain;
pub mod charuco;
pub mod detect;
pub mod dictionary;
pub mod error;
pub mod gray;
pub mod homography;
pub mod intrinsics;
pub mod map;
pub mod noise;
pub mod opencv_params;
pub mod opencv_yaml;
pub mod pose;
pub mod render;
pub mod threshold;

mod contour;
mod refine;

pub use camera::CameraModel;
pub use detect::{Detection, Detector, DetectorParams};
pub use dictionary::{Dictionary, DictionaryName};
pub use error::VisionError;
pub use gray::GrayImage;
pub use map::MarkerMap;
pub use pose::{MarkerPose, PoseCandidate};
