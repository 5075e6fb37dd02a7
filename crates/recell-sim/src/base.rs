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
    /// between calls: the end angle of one arc is the start of the next, so
    /// a loop that passes the same `trig` every tick evaluates one
    /// sine-cosine pair per tick instead of two, with the same results.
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
            let (sin_end, cos_end) = end.sin_cos();
            trig.set(end, sin_end, cos_end);
            (r * (sin_end - sin_th), r * (cos_th - cos_end))
        };
        self.pose.position.x += dx;
        self.pose.position.y += dy;
        self.pose.heading_rad = recell_nav::control::wrap_angle(end);
    }
}

/// The sine and cosine of one heading, kept by [`Base::step_with`] for the
/// next step (reused only when the next heading is bitwise the same angle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingTrig {
    heading_rad: f64,
    sin: f64,
    cos: f64,
}

impl Default for HeadingTrig {
    /// Holds no angle yet.
    fn default() -> Self {
        Self { heading_rad: f64::NAN, sin: f64::NAN, cos: f64::NAN }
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

    fn set(&mut self, heading_rad: f64, sin: f64, cos: f64) {
        *self = Self { heading_rad, sin, cos };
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
        // Keeping the heading's sine and cosine between steps changes nothing,
        // also across the ±π wrap and when the base goes straight.
        let start = Base { v: 0.2, omega: 1.0, ..Base::new(BaseModel::TIAGO, Pose2::new(0.0, 0.0, 3.0)) };
        let (mut plain, mut kept, mut trig) = (start, start, HeadingTrig::default());
        for k in 0..3000 {
            let cmd = PlanarTwist { v_m_s: 0.5, omega_rad_s: if k % 700 < 350 { 1.3 } else { -1.0e-10 } };
            plain.step(&cmd, 0.01);
            kept.step_with(&cmd, 0.01, &mut trig);
            assert_eq!(plain, kept, "step {k}");
        }
        assert_eq!((c.v, c.omega), (0.0, 0.0));
    }
}
