//! Differential-drive bases as kinematic unicycles with speed and
//! acceleration limits.

use recell_core::bases;
use recell_nav::{PlanarTwist, Pose2};
use serde::Serialize;

/// The limits and footprint of a base.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BaseModel {
    /// Catalog name.
    pub name: &'static str,
    /// Radius of the circular footprint, m.
    pub radius_m: f64,
    /// Linear speed limit, m/s.
    pub v_max_m_s: f64,
    /// Angular speed limit, rad/s.
    pub omega_max_rad_s: f64,
    /// Linear acceleration limit, m/s².
    pub accel_max_m_s2: f64,
    /// Angular acceleration limit, rad/s².
    pub angular_accel_max_rad_s2: f64,
}

impl BaseModel {
    /// Turtlebot3 Burger: size and speed from the catalog
    /// (`recell_core::bases`); acceleration limits are typical values, not
    /// from the dissertation.
    pub const TURTLEBOT3: BaseModel = BaseModel {
        name: bases::TURTLEBOT3_BURGER.name,
        radius_m: bases::TURTLEBOT3_BURGER.clearance_radius_m,
        v_max_m_s: bases::TURTLEBOT3_BURGER.v_max_m_s,
        omega_max_rad_s: 2.84,
        accel_max_m_s2: 1.0,
        angular_accel_max_rad_s2: 10.0,
    };

    /// PAL TIAGo base: the catalog's clearance radius (0.32 m, §5.4.1) and
    /// speed; ω and acceleration limits are typical values, not from the
    /// dissertation.
    pub const TIAGO: BaseModel = BaseModel {
        name: bases::TIAGO.name,
        radius_m: bases::TIAGO.clearance_radius_m,
        v_max_m_s: bases::TIAGO.v_max_m_s,
        omega_max_rad_s: 1.5,
        accel_max_m_s2: 1.0,
        angular_accel_max_rad_s2: 4.0,
    };

    /// A catalog base by name.
    pub fn by_name(name: &str) -> Option<BaseModel> {
        [Self::TURTLEBOT3, Self::TIAGO].into_iter().find(|b| b.name == name)
    }
}

/// A base's true state in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Base {
    /// Limits.
    pub model: BaseModel,
    /// True pose.
    pub pose: Pose2,
    /// Current linear velocity, m/s.
    pub v: f64,
    /// Current angular velocity, rad/s.
    pub omega: f64,
}

impl Base {
    /// A base at rest at `pose`.
    pub fn new(model: BaseModel, pose: Pose2) -> Self {
        Self { model, pose, v: 0.0, omega: 0.0 }
    }

    /// Applies `cmd` for `dt` seconds: velocities move towards the command
    /// within the acceleration limits, then are clamped to the speed limits
    /// (a non-finite command counts as stop); the pose advances along the
    /// exact arc of constant (v, ω).
    pub fn step(&mut self, cmd: &PlanarTwist, dt: f64) {
        self.step_with(cmd, dt, &mut HeadingTrig::default());
    }

    /// [`Base::step`] keeping the sine and cosine of the heading in `trig`
    /// between calls: the end angle of one arc is the start of the next, and
    /// its sine and cosine are the start's rotated by the small turn of one
    /// tick (a few multiply-adds instead of a sine-cosine pair; see
    /// [`HeadingTrig`]). The pose agrees with [`Base::step`]'s to about
    /// 10⁻¹⁴ m per metre travelled.
    #[inline]
    pub fn step_with(&mut self, cmd: &PlanarTwist, dt: f64, trig: &mut HeadingTrig) {
        let m = &self.model;
        let target_v = if cmd.v_m_s.is_finite() { cmd.v_m_s.clamp(-m.v_max_m_s, m.v_max_m_s) } else { 0.0 };
        let target_w = if cmd.omega_rad_s.is_finite() {
            cmd.omega_rad_s.clamp(-m.omega_max_rad_s, m.omega_max_rad_s)
        } else {
            0.0
        };
        let dv = m.accel_max_m_s2 * dt;
        let dw = m.angular_accel_max_rad_s2 * dt;
        self.v += (target_v - self.v).clamp(-dv, dv);
        self.omega += (target_w - self.omega).clamp(-dw, dw);
        let th = self.pose.heading_rad;
        let dth = self.omega * dt;
        let (sin_th, cos_th) = trig.of(th);
        let end = th + dth;
        let (dx, dy) = if dth.abs() < 1e-9 {
            (self.v * dt * cos_th, self.v * dt * sin_th)
        } else {
            let r = self.v / self.omega;
            let (sin_end, cos_end) = trig.rotated(end, sin_th, cos_th, dth);
            (r * (sin_end - sin_th), r * (cos_th - cos_end))
        };
        self.pose.position.x += dx;
        self.pose.position.y += dy;
        self.pose.heading_rad = recell_nav::control::wrap_angle(end);
    }
}

/// The sine and cosine of one heading, kept by [`Base::step_with`] for the
/// next step (reused only when the next heading is bitwise the same angle).
///
/// After a turn of `δ` with `|δ| ≤ 1/32` rad (a base turning at 1.5 rad/s
/// turns 0.025 rad in a 60 Hz tick) the pair is rotated by `δ`, with
/// `sin δ` and `cos δ − 1` from their Taylor series (truncation below
/// 10⁻¹⁹), instead of evaluated: each rotation adds a few units in the last
/// place, so after [`HeadingTrig::ROTATIONS`] of them in a row the pair is
/// evaluated afresh, which bounds the error near 10⁻¹⁴.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingTrig {
    heading_rad: f64,
    sin: f64,
    cos: f64,
    /// Rotations since the pair was last evaluated.
    rotations: u32,
}

impl Default for HeadingTrig {
    /// Holds no angle yet.
    fn default() -> Self {
        Self { heading_rad: f64::NAN, sin: f64::NAN, cos: f64::NAN, rotations: 0 }
    }
}

impl HeadingTrig {
    /// `(sin, cos)` of `heading_rad`, from the cache when it holds that angle.
    fn of(&mut self, heading_rad: f64) -> (f64, f64) {
        if heading_rad.to_bits() != self.heading_rad.to_bits() {
            let (s, c) = heading_rad.sin_cos();
            self.set(heading_rad, s, c);
        }
        (self.sin, self.cos)
    }

    /// Rotations in a row before the pair is evaluated afresh.
    pub const ROTATIONS: u32 = 64;

    fn set(&mut self, heading_rad: f64, sin: f64, cos: f64) {
        *self = Self { heading_rad, sin, cos, rotations: 0 };
    }

    /// Holds `end_rad = start + delta_rad` given the start's `(sin, cos)`,
    /// and returns its `(sin, cos)`.
    fn rotated(&mut self, end_rad: f64, sin: f64, cos: f64, delta_rad: f64) -> (f64, f64) {
        if delta_rad.abs() > 1.0 / 32.0 || self.rotations >= Self::ROTATIONS {
            let (s, c) = end_rad.sin_cos();
            self.set(end_rad, s, c);
            return (s, c);
        }
        let d2 = delta_rad * delta_rad;
        const S3: f64 = -1.0 / 6.0;
        const S5: f64 = 1.0 / 120.0;
        const S7: f64 = -1.0 / 5040.0;
        const C4: f64 = 1.0 / 24.0;
        const C6: f64 = -1.0 / 720.0;
        const C8: f64 = 1.0 / 40320.0;
        let sin_d = delta_rad + delta_rad * d2 * (S3 + d2 * (S5 + d2 * S7));
        let cos_d_minus_1 = d2 * (-0.5 + d2 * (C4 + d2 * (C6 + d2 * C8)));
        let s = sin + (sin * cos_d_minus_1 + cos * sin_d);
        let c = cos + (cos * cos_d_minus_1 - sin * sin_d);
        *self = Self { heading_rad: end_rad, sin: s, cos: c, rotations: self.rotations + 1 };
        (s, c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinematic_bases_take_the_catalogs_sizes() {
        for (model, spec) in [(BaseModel::TIAGO, bases::TIAGO), (BaseModel::TURTLEBOT3, bases::TURTLEBOT3_BURGER)] {
            assert_eq!(model.radius_m, spec.clearance_radius_m);
            assert!(model.radius_m >= spec.footprint_radius_m());
            assert_eq!(BaseModel::by_name(spec.name), Some(model));
        }
    }

    #[test]
    fn limits_hold_and_arcs_close() {
        let mut b = Base::new(BaseModel::TURTLEBOT3, Pose2::new(0.0, 0.0, 0.0));
        b.step(&PlanarTwist { v_m_s: 5.0, omega_rad_s: 50.0 }, 0.01);
        assert!((b.v - 0.01).abs() < 1e-12 && (b.omega - 0.1).abs() < 1e-12);
        for _ in 0..1000 {
            b.step(&PlanarTwist { v_m_s: 5.0, omega_rad_s: 50.0 }, 0.01);
        }
        assert_eq!((b.v, b.omega), (0.22, 2.84));
        // A full circle at constant (v, ω) returns to its start.
        let mut c = Base { v: 0.2, omega: 1.0, ..Base::new(BaseModel::TURTLEBOT3, Pose2::new(1.0, 2.0, 0.3)) };
        let n = 1000;
        let dt = 2.0 * std::f64::consts::PI / n as f64;
        for _ in 0..n {
            c.step(&PlanarTwist { v_m_s: 0.2, omega_rad_s: 1.0 }, dt);
        }
        assert!((c.pose.position - nalgebra::Point2::new(1.0, 2.0)).norm() < 1e-9);
        c.step(&PlanarTwist { v_m_s: f64::NAN, omega_rad_s: f64::INFINITY }, 10.0);
        assert_eq!((c.v, c.omega), (0.0, 0.0));
        // Rotating the heading's sine and cosine between steps agrees with
        // evaluating them, also across the ±π wrap, when the base goes
        // straight and over many rotations in a row; velocities and
        // headings are the same numbers.
        let start = Base { v: 0.2, omega: 1.0, ..Base::new(BaseModel::TIAGO, Pose2::new(0.0, 0.0, 3.0)) };
        let (mut plain, mut kept, mut trig) = (start, start, HeadingTrig::default());
        let mut rotated = 0;
        for k in 0..3000 {
            let cmd = PlanarTwist { v_m_s: 0.5, omega_rad_s: if k % 700 < 350 { 1.3 } else { -1.0e-10 } };
            plain.step(&cmd, 0.01);
            kept.step_with(&cmd, 0.01, &mut trig);
            rotated += usize::from(trig.rotations > 0);
            assert_eq!((plain.v, plain.omega, plain.pose.heading_rad), (kept.v, kept.omega, kept.pose.heading_rad));
            assert!((plain.pose.position - kept.pose.position).norm() < 1e-12, "step {k}");
            let (s, c) = kept.pose.heading_rad.sin_cos();
            if trig.heading_rad == kept.pose.heading_rad {
                assert!((trig.sin - s).abs() < 2e-14 && (trig.cos - c).abs() < 2e-14, "step {k}");
            }
        }
        assert!(rotated > 1500, "{rotated}");
        // A turn larger than 1/32 rad in one step is evaluated, not rotated.
        let mut fast = Base { v: 0.2, omega: 1.5, ..start };
        let mut trig = HeadingTrig::default();
        fast.step_with(&PlanarTwist { v_m_s: 0.2, omega_rad_s: 1.5 }, 0.1, &mut trig);
        assert_eq!(trig.rotations, 0);
        assert_eq!((trig.sin, trig.cos), trig.heading_rad.sin_cos());
        assert!((trig.heading_rad - 3.15).abs() < 1e-12);
        assert_eq!((c.v, c.omega), (0.0, 0.0));
    }
}
