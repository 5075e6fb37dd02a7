//! One module per subcommand.

pub mod calibrate;
pub mod calibrate_camera;
pub mod campaign_plots;
pub mod cell;
pub mod demo;
pub mod dynamics;
pub mod falsify;
pub mod field;
pub mod gaze;
pub mod kin;
pub mod live;
pub mod locate;
pub mod markers;
pub mod plan;
pub mod progress;
#[cfg(feature = "ros")]
pub mod ros;
#[cfg(feature = "ros")]
pub mod ros_world;
pub mod sim;
pub mod sim_arm;
pub mod sweep;
pub mod sweep_arm;
pub mod sweep_cell;
pub mod sweep_merge;
pub mod vision_io;
