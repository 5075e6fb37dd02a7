//! One module per subcommand.

pub mod demo;
pub mod dynamics;
pub mod gaze;
pub mod kin;
pub mod plan;
pub mod sim_arm;
pub mod calibrate;
pub mod locate;
pub mod markers;
pub mod vision_io;
pub mod field;
pub mod sim;
pub mod sweep;
