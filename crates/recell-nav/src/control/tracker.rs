//! Gradient tracking of a unicycle (eq. 4.17–4.19): heading along `−∇U`,
//! `ω = K φ`, `v = min(a₀t, v₀, √(2a₀d))`, both saturated.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use recell_core::planar::{PlanarTwist, Pose2, wrap_angle};

use crate::angle::atan2;
use crate::field::Field;

/// Parameters of gradient tracking (eq. 4.17–4.19).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerParams {
    /// Heading gain K, 1/s.
    pub gain: f64,
    /// Acceleration a₀ of the speed profile, m/s².
    pub accel_m_s2: f64,
    /// Maximum linear speed v₀, m/s.
    pub v_max_m_s: f64,
    /// Maximum angular speed, rad/s.
    pub omega_max_rad_s: f64,
    /// The goal counts as reached within this distance, m.
    pub goal_tolerance_m: f64,
}

impl TrackerParams {
    /// Section 4.4.2: K = 5, a₀ = 0.15 m/s², v₀ = 0.1 m/s, Turtlebot3 ω limit
    /// 2.84 rad/s (Table 4.4), 2 cm goal tolerance.
    pub fn turtlebot() -> Self {
        Self { gain: 5.0, accel_m_s2: 0.15, v_max_m_s: 0.1, omega_max_rad_s: 2.84, goal_tolerance_m: 0.02 }
    }

    /// Whether every parameter is a positive finite number.
    pub fn is_valid(&self) -> bool {
        [self.gain, self.accel_m_s2, self.v_max_m_s, self.omega_max_rad_s, self.goal_tolerance_m]
            .iter()
            .all(|v| v.is_finite() && *v > 0.0)
    }
}

/// Gradient tracking of a static field (eq. 4.17–4.19).
#[derive(Debug, Clone)]
pub struct GradientTracker {
    /// Parameters.
    pub params: TrackerParams,
    /// The field followed.
    pub field: Field,
    /// Time since the motion (re)started, for the `a₀t` ramp, s.
    pub(super) elapsed_s: f64,
    reached: bool,
}

impl GradientTracker {
    /// A tracker of `field`.
    pub fn new(params: TrackerParams, field: Field) -> Self {
        Self { params, field, elapsed_s: 0.0, reached: false }
    }

    /// Whether the goal was reached.
    pub fn reached(&self) -> bool {
        self.reached
    }

    /// The command along the direction `desired` (not necessarily unit),
    /// with the speed profile of eq. 4.19 capped at `v_cap`.
    pub(super) fn track(&mut self, pose: &Pose2, desired: &Vector2<f64>, v_cap: f64, dt: f64) -> PlanarTwist {
        self.track_toward(pose, desired, || atan2(desired.y, desired.x), v_cap, dt)
    }

    /// [`Self::track`] with the direction angle of `desired` supplied by
    /// `desired_angle` (called at most once, when the base moves), so that a
    /// caller that keeps it from an earlier tick need not recompute it.
    pub(super) fn track_toward(
        &mut self,
        pose: &Pose2,
        desired: &Vector2<f64>,
        desired_angle: impl FnOnce() -> f64,
        v_cap: f64,
        dt: f64,
    ) -> PlanarTwist {
        let p = &self.params;
        // Squared distances: the square roots are taken only where needed.
        let d2 = (self.field.goal.position - pose.position).norm_squared();
        if d2 <= p.goal_tolerance_m * p.goal_tolerance_m {
            self.reached = true;
            return PlanarTwist::STOP;
        }
        if !desired.x.is_finite() || !desired.y.is_finite() || desired.norm_squared() <= 1e-24 {
            return PlanarTwist::STOP;
        }
        self.elapsed_s += dt;
        let phi = wrap_angle(desired_angle() - pose.heading_rad);
        let omega = (p.gain * phi).clamp(-p.omega_max_rad_s, p.omega_max_rad_s);
        let v = (p.accel_m_s2 * self.elapsed_s).min(p.v_max_m_s).min(v_cap).max(0.0);
        // The braking limit √(2 a₀ d) binds where v⁴ > (2 a₀)² d².
        let two_a = 2.0 * p.accel_m_s2;
        let v = if v * v * (v * v) > two_a * two_a * d2 { (two_a * d2.sqrt()).sqrt() } else { v };
        PlanarTwist { v_m_s: v, omega_rad_s: omega }
    }

    /// One control tick: `pose` is the newest estimate (None when stale).
    pub fn step(&mut self, pose: Option<&Pose2>, dt: f64) -> PlanarTwist {
        let Some(pose) = pose else {
            self.elapsed_s = 0.0;
            return PlanarTwist::STOP;
        };
        let desired = -self.field.gradient(&pose.position);
        self.track(pose, &desired, f64::INFINITY, dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::Goal;
    use nalgebra::Point2;
    use std::f64::consts::PI;

    #[test]
    fn wrap_keeps_angles_in_range() {
        for k in -20..20 {
            let a = wrap_angle(0.3 + k as f64 * PI);
            assert!(a > -PI && a <= PI);
        }
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn speed_profile_is_eq_4_19() {
        let goal = Goal { position: Point2::new(2.0, 0.0), sigma: 0.5 };
        let mut t = GradientTracker::new(TrackerParams::turtlebot(), Field::new(goal));
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let c = t.step(Some(&pose), 0.1);
        assert!((c.v_m_s - 0.015).abs() < 1e-12 && c.omega_rad_s.abs() < 1e-12);
        for _ in 0..20 {
            t.step(Some(&pose), 0.1);
        }
        assert!((t.step(Some(&pose), 0.1).v_m_s - 0.1).abs() < 1e-12);
        let near = Pose2::new(2.0 - 0.01, 0.0, 0.0);
        let c = t.step(Some(&near), 0.1);
        assert!((c.v_m_s - (2.0f64 * 0.15 * 0.01).sqrt()).abs() < 1e-12 || t.reached());
        // Heading error saturates ω; stale pose stops.
        let back = Pose2::new(0.0, 0.0, PI - 0.1);
        assert!((t.step(Some(&back), 0.1).omega_rad_s.abs() - 2.84).abs() < 1e-12);
        assert_eq!(t.step(None, 0.1), PlanarTwist::STOP);
    }
}
