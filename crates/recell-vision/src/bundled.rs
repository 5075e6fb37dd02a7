//! The camera and marker-map files recell ships, for the demo, the bundled
//! cell and tests, so that no other crate reads this crate's files.

/// Intel RealSense D435 colour camera at 1280×720: intrinsics and
/// distortion (`CameraModel::from_toml_str`).
pub const REALSENSE_D435_1280X720_TOML: &str = include_str!("../data/realsense_d435_1280x720.toml");

/// The markers and objects of the dissertation's table, in the pack frame
/// (`MarkerMap::from_toml_str`).
pub const TABLE_MARKERS_TOML: &str = include_str!("../data/table_markers.toml");
