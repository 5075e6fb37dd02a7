//! The predictive speed limit of the base (section 5.4.1, eq. 5.27–5.28, as
//! corrected in docs/errata.md, "Predictive speed limit of the base").

use std::f64::consts::PI;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use recell_core::planar::Pose2;

use crate::angle::atan2;
use crate::field::Field;

/// The predictive speed limit of section 5.4.1 (eq. 5.27–5.28, corrected):
/// the base is moved ahead `v N/f` along its heading, the field direction there
/// is compared with the one here, and the speed is
/// `v_max / (1 + exp((2|ε|/ρ_T − 1) α_T))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PredictiveLimit {
    /// Look-ahead N, samples.
    pub horizon_samples: u32,
    /// Control rate f, Hz (the horizon is N/f seconds).
    pub rate_hz: f64,
    /// Steepness α_T.
    pub alpha_t: f64,
    /// Heading error ρ_T at which the speed is halved... at ε = ρ_T/2, rad.
    pub rho_t_rad: f64,
}

impl PredictiveLimit {
    /// Section 5.4.1: N = 30 at 60 Hz, α_T = 3, ρ_T = π/4.
    pub fn tiago() -> Self {
        Self { horizon_samples: 30, rate_hz: 60.0, alpha_t: 3.0, rho_t_rad: PI / 4.0 }
    }

    /// The horizon N/f, s.
    pub fn horizon_s(&self) -> f64 {
        self.horizon_samples as f64 / self.rate_hz
    }

    /// The speed factor (in (0, 1)) for a heading error `epsilon_rad`.
    pub fn factor(&self, epsilon_rad: f64) -> f64 {
        self.capped(1.0, epsilon_rad)
    }

    /// `v_max ·` [`Self::factor`]: the exponent's scale `2α_T/ρ_T` does not
    /// wait for ε (the division runs beside the heading error's `atan2`),
    /// and `v_max` is divided by the denominator directly; each tick's speed
    /// limit waits for the one before it through the look-ahead distance.
    #[inline]
    pub fn capped(&self, v_max: f64, epsilon_rad: f64) -> f64 {
        let scale = 2.0 * self.alpha_t / self.rho_t_rad;
        v_max / (1.0 + (epsilon_rad.abs() * scale - self.alpha_t).exp())
    }

    /// The heading error between `here` (`−∇U` at the pose) and `−∇U` at
    /// the predicted point.
    pub fn heading_error(&self, field: &Field, pose: &Pose2, v: f64, here: &Vector2<f64>) -> f64 {
        self.heading_error_along(field, pose, &pose.direction(), v, here)
    }

    /// [`Self::heading_error`] with the heading's unit vector `direction`
    /// given (the same value as `pose.direction()`, kept by the caller).
    #[inline]
    pub(super) fn heading_error_along(
        &self,
        field: &Field,
        pose: &Pose2,
        direction: &Vector2<f64>,
        v: f64,
        here: &Vector2<f64>,
    ) -> f64 {
        let ahead = pose.position + direction * (v * self.horizon_s());
        let there = -field.gradient(&ahead);
        let cross = here.x * there.y - here.y * there.x;
        atan2(cross, here.dot(&there))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predictive_factor_is_the_sigmoid_of_5_28() {
        let p = PredictiveLimit::tiago();
        assert!((p.factor(PI / 8.0) - 0.5).abs() < 1e-12);
        assert!((p.factor(0.0) - 1.0 / (1.0 + (-3.0f64).exp())).abs() < 1e-12);
        assert!(p.factor(PI / 4.0) < 0.05);
        assert!((p.horizon_s() - 0.5).abs() < 1e-12);
    }
}
