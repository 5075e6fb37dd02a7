//! The planar vocabulary of mobile bases, shared by navigation, the
//! simulator, the dynamics, the arm's base supervisor and the cell: a pose
//! in the plane ([`Pose2`]), a unicycle velocity ([`PlanarTwist`]) and the
//! angle wrap ([`wrap_angle`]).

use std::f64::consts::PI;

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

/// Position and heading of a base in the plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose2 {
    /// Position of the base centre, m.
    pub position: Point2<f64>,
    /// Heading from the world x axis, rad.
    pub heading_rad: f64,
}

impl Pose2 {
    /// A pose from coordinates.
    pub fn new(x: f64, y: f64, heading_rad: f64) -> Self {
        Self { position: Point2::new(x, y), heading_rad }
    }

    /// Unit vector of the heading.
    pub fn direction(&self) -> Vector2<f64> {
        Vector2::new(self.heading_rad.cos(), self.heading_rad.sin())
    }
}

/// The velocity of a unicycle (differential-drive) base: forward speed and
/// yaw rate, the commands `/cmd_vel` carries and a MiR's "set velocity".
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlanarTwist {
    /// Forward speed, m/s.
    pub v_m_s: f64,
    /// Yaw rate, rad/s (positive counter-clockwise).
    pub omega_rad_s: f64,
}

impl PlanarTwist {
    /// Standing still.
    pub const STOP: PlanarTwist = PlanarTwist { v_m_s: 0.0, omega_rad_s: 0.0 };

    /// A twist from its two components.
    pub fn new(v_m_s: f64, omega_rad_s: f64) -> Self {
        Self { v_m_s, omega_rad_s }
    }
}

/// Wraps an angle to (−π, π].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    // Fast path, the same result: for |a| < 2π the remainder is `a` itself.
    if a > -PI && a <= PI {
        return a;
    }
    let mut a = a % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_wrap_into_the_half_open_interval() {
        for (a, w) in [(0.0, 0.0), (PI, PI), (-PI, PI), (3.0 * PI, PI), (-3.0 * PI, PI), (2.5 * PI, 0.5 * PI)] {
            assert!((wrap_angle(a) - w).abs() < 1e-12, "{a} -> {}", wrap_angle(a));
        }
        for k in -20..20 {
            let a = 0.37 * k as f64;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI);
            assert!(((a - w) / (2.0 * PI)).fract().abs() < 1e-9 || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9);
        }
    }

    #[test]
    fn a_pose_points_along_its_heading() {
        let d = Pose2::new(1.0, 2.0, PI / 2.0).direction();
        assert!(d.x.abs() < 1e-12 && (d.y - 1.0).abs() < 1e-12);
        assert_eq!(PlanarTwist::default(), PlanarTwist::STOP);
    }
}
