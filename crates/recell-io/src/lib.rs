//! Outputs of recell: SVG plots for people, MCAP recordings (Foxglove
//! schemas) for viewers and for rebuilding reports, and self-contained HTML
//! run reports.
#![warn(missing_docs)]

pub mod contour;
pub mod foxglove;
pub mod gantt;
mod mcap_sink;
pub mod plot;
pub mod recording;
pub mod report;
pub mod rosbag;
pub mod table;
