//! The simulation section.

use serde::{Deserialize, Serialize};

/// Simulation settings.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// Seed of noise and dropouts.
    #[serde(default)]
    pub seed: u64,
    /// Stop after this much simulated time, s.
    #[serde(default = "default_max_time")]
    pub max_time_s: f64,
    /// Trace and recording interval, s.
    #[serde(default = "default_record")]
    pub record_every_s: f64,
    /// The base pose estimate's bias (drawn anew for every drive), m.
    #[serde(default = "default_bias_m")]
    pub slam_bias_std_m: f64,
    /// Its heading bias, rad.
    #[serde(default = "default_bias_rad")]
    pub slam_bias_std_rad: f64,
}

fn default_bias_m() -> f64 {
    0.03
}
fn default_bias_rad() -> f64 {
    0.017
}

fn default_max_time() -> f64 {
    3.0 * 3600.0
}
fn default_record() -> f64 {
    0.5
}

impl Default for SimSection {
    fn default() -> Self {
        Self {
            seed: 0,
            max_time_s: default_max_time(),
            record_every_s: default_record(),
            slam_bias_std_m: default_bias_m(),
            slam_bias_std_rad: default_bias_rad(),
        }
    }
}
