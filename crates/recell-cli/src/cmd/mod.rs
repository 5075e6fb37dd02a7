//! One module per subcommand.

pub mod demo;
pub mod gaze;
pub mod kin;
pub mod plan;
