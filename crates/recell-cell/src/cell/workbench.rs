//! The workbench, the pack on it, and the zones placed in the cell.

use serde::{Deserialize, Serialize};

/// The workbench and where the pack sits on it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkbenchSection {
    /// Table centre in the world, m.
    pub center_m: [f64; 2],
    /// Table top length (x) and width (y), m.
    pub size_m: [f64; 2],
    /// Table top height, m.
    pub height_m: f64,
    /// The base's table field (eq. 5.20): rectangle size, m.
    pub field_size_m: [f64; 2],
    /// Sigmoid steepness γ_t, 1/m.
    pub field_gamma: f64,
    /// Field gain K_t.
    pub field_k: f64,
    /// Origin of the pack frame in the world, m (pack axes = world axes).
    pub pack_origin_in_world_m: [f64; 3],
}

/// One zone of the plan, placed in the cell.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZoneSection {
    /// The planner's zone id.
    pub id: String,
    /// Where the base parks to work on this zone: world x, y (m), heading (degrees).
    #[serde(default)]
    pub robot_station: Option<[f64; 3]>,
    /// The point the arm works on (bolt, connector), pack frame, m.
    #[serde(default)]
    pub robot_target_m: Option<[f64; 3]>,
    /// Where the operator stands to work on this zone: world x, y, m.
    #[serde(default)]
    pub operator_spot: Option<[f64; 2]>,
    /// The point the operator's hand reaches for, pack frame, m.
    #[serde(default)]
    pub operator_target_m: Option<[f64; 3]>,
}
