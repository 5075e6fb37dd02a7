//! One module per subcommand.

pub mod calibrate;
pub mod calibrate_camera;
pub mod cell;
pub mod demo;
pub mod dynamics;
pub mod field;
pub mod gaze;
pub mod kin;
pub mod locate;
pub mod markers;
pub mod plan;
#[cfg(feature = "ros")]
pub mod ros;
#[cfg(feature = "ros")]
pub mod ros_world;
pub mod sim;
pub mod sim_arm;
pub mod sweep;
pub mod vision_io;
