//! One catalog of the mobile bases recell knows: the footprint the dynamics
//! model uses and the clearance radius the navigation and safety code treat
//! the base as, each with its source. The simulator's kinematic bases
//! (`recell-sim`) and the dynamics parameter files (`recell-dyn`) both take
//! their sizes from here, and a test in each checks it.

/// A base's size and top speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseSpec {
    /// Catalog name.
    pub name: &'static str,
    /// Whether the footprint is a disc (its diameter is the length and the
    /// width).
    pub round: bool,
    /// Footprint along the driving direction, m.
    pub footprint_length_m: f64,
    /// Footprint across the driving direction, m.
    pub footprint_width_m: f64,
    /// Radius of the disc the base is treated as by the potential fields and
    /// the separation checks, m: the footprint's circumscribed radius or
    /// more.
    pub clearance_radius_m: f64,
    /// Top speed, m/s.
    pub v_max_m_s: f64,
    /// Where the numbers come from.
    pub source: &'static str,
}

impl BaseSpec {
    /// Radius of the circle around the footprint, m.
    pub fn footprint_radius_m(&self) -> f64 {
        if self.round {
            0.5 * self.footprint_length_m
        } else {
            0.5 * self.footprint_length_m.hypot(self.footprint_width_m)
        }
    }
}

/// PAL Robotics TIAGo base (PMB2), round.
pub const TIAGO: BaseSpec = BaseSpec {
    name: "tiago",
    round: true,
    footprint_length_m: 0.54,
    footprint_width_m: 0.54,
    clearance_radius_m: 0.32,
    v_max_m_s: 1.0,
    source: "dissertation Table 5.5 (footprint Ø 540 mm, up to 1 m/s); §5.4.1 sets the robot's radius to 0.32 m \
             in the walking-person tests: the 0.27 m footprint radius and a 0.05 m margin",
};

/// ROBOTIS Turtlebot3 Burger, round for the fields.
pub const TURTLEBOT3_BURGER: BaseSpec = BaseSpec {
    name: "turtlebot3",
    round: true,
    footprint_length_m: 0.21,
    footprint_width_m: 0.21,
    clearance_radius_m: 0.105,
    v_max_m_s: 0.22,
    source: "dissertation Table 4.4 (0.22 m/s) and fig. 4.20 (outer radius 0.105 m)",
};

/// Mobile Industrial Robots MiR250, rectangular.
pub const MIR250: BaseSpec = BaseSpec {
    name: "mir250",
    round: false,
    footprint_length_m: 0.80,
    footprint_width_m: 0.58,
    clearance_radius_m: 0.495,
    v_max_m_s: 2.0,
    source: "dissertation Table 3.1 (800 × 580 mm, 2 m/s); the clearance radius circumscribes the rectangle",
};

/// Every catalog base.
pub const ALL: [BaseSpec; 3] = [TIAGO, TURTLEBOT3_BURGER, MIR250];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clearance_discs_cover_the_footprints() {
        for b in ALL {
            assert!(b.clearance_radius_m >= b.footprint_radius_m() - 1e-12, "{}", b.name);
        }
        assert!((TIAGO.footprint_radius_m() - 0.27).abs() < 1e-12);
        assert!((MIR250.footprint_radius_m() - 0.5 * 0.8f64.hypot(0.58)).abs() < 1e-12);
    }
}
