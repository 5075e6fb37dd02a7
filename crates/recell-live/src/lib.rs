//! The cell's live view: what the cell is doing, served while it runs, so
//! that Foxglove shows the scene (the robot's spheres, the operator's
//! capsules, the SSM protective distance, the frames), plots (separation,
//! speeds, protective distance) and the events.
//!
//! The runtime stays free of I/O. The driver (the simulator loop or the ROS
//! 2 control loop) hands the runtime's state after a tick to a [`LiveFeed`]:
//! at the live period it builds a [`Snapshot`] (the same ROS messages the
//! ROS driver publishes and the recorder writes, from
//! [`recell_cell::ros_outputs`], and the plot values) and offers it to a
//! bounded channel with `try_send`, which drops the snapshot when the
//! channel is full (events are kept for the next one). The server thread
//! ([`server::LiveServer`], with the `live` feature) encodes and publishes
//! with Foxglove's SDK. So a slow or absent viewer never slows the control
//! tick. In the simulator, [`Pacer`] holds the run to a multiple of real
//! time so that a viewer can follow.
//!
//! The server listens on loopback only, unless the caller allows another
//! address ([`live_address`]): the protocol has no authentication.

mod address;
mod feed;
mod pace;
#[cfg(feature = "live")]
pub mod server;
mod snapshot;

pub use address::{DEFAULT_ADDRESS, live_address};
pub use feed::{FeedStats, LiveFeed, MAX_PENDING_EVENTS};
pub use pace::Pacer;
pub use snapshot::{EventLevel, LiveValues, Scene, Snapshot, event_level, event_text};

use thiserror::Error;

/// A scene every this much wall time (10 Hz): in the simulator paced at
/// `rate` × real time, every `SCENE_PERIOD_S * rate` of the cell's time.
pub const SCENE_PERIOD_S: f64 = 0.1;

/// The live view's topics (the ROS ones are the recorder's:
/// [`recell_cell::log::topics`]).
pub mod topics {
    /// The plot values ([`crate::LiveValues`], JSON).
    pub const VALUES: &str = "/recell/live";
    /// The events (`foxglove.Log`).
    pub const EVENTS: &str = "/recell/events";
}

/// Why the live view could not start or run.
#[derive(Debug, Error)]
pub enum LiveError {
    /// The address does not parse.
    #[error("--live {text}: {reason}")]
    Address {
        /// The text given.
        text: String,
        /// What is wrong.
        reason: String,
    },
    /// A non-loopback address without the permission to serve on it.
    #[error(
        "--live {address}: not a loopback address; the live view has no authentication or encryption, \
         so it serves on loopback (127.0.0.1, ::1) unless --live-allow-remote is given"
    )]
    NotLoopback {
        /// The address.
        address: std::net::SocketAddr,
    },
    /// A pacing rate that is not a positive number.
    #[error("--live-rate {0}: expected a positive multiple of real time")]
    Rate(f64),
    /// The server could not start or publish.
    #[error("live view on {address}: {reason}")]
    Server {
        /// The address served.
        address: std::net::SocketAddr,
        /// What failed.
        reason: String,
    },
}
