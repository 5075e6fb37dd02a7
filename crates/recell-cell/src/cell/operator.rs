//! The operator's sections: the operator, the skeleton cameras that watch
//! the operator, and the gaze cue.

use nalgebra::Isometry3;
use recell_core::skeleton::BodyProfile;
use recell_sim::SensorSpec;
use serde::{Deserialize, Serialize};

use super::iso;

/// The operator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorSection {
    /// Start position (world), m.
    pub start: [f64; 2],
    /// Walking speed, m/s.
    pub walk_speed_m_s: f64,
    /// Where the operator changes tools (world), m; none: in place.
    #[serde(default)]
    pub tool_board: Option<[f64; 2]>,
    /// Waypoints the operator walks through between spots on different sides (world), m.
    #[serde(default)]
    pub corners: Vec<[f64; 2]>,
    /// One reach (out, hold, back) every this long while working, s.
    pub reach_period_s: f64,
    /// Capsule radii.
    #[serde(default)]
    pub body: BodyProfile,
}

/// A skeleton camera (Kinect class) watching the cell.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinectSection {
    /// Position in the world, m.
    pub position_m: [f64; 3],
    /// Roll, pitch, yaw in the world, degrees.
    #[serde(default)]
    pub rpy_deg: [f64; 3],
    /// Rate, latency, noise, dropout.
    pub sensor: SensorSpec,
}

impl KinectSection {
    /// `world_from_camera`.
    pub fn world_from_camera(&self) -> Isometry3<f64> {
        iso(self.position_m, self.rpy_deg.map(f64::to_radians))
    }
}

/// The gaze cue (section 4.1.1's aim): where the operator looks tells where
/// the operator will work next.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GazeSection {
    /// Use the cue.
    pub enabled: bool,
    /// The operator looks at the next zone this long before walking there, s.
    pub lead_s: f64,
    /// Probability that the gazed zone is read correctly (else a random zone).
    pub accuracy: f64,
    /// Robot tasks ahead in the plan the executive may choose from.
    pub lookahead: usize,
    /// Zones closer than this to the gazed zone are avoided, m.
    pub avoid_radius_m: f64,
}
