//! The repulsive speed of a link group (eq. 5.11–5.12).
//!
//! As docs/errata.md explains ("Repulsive speed of the arm"), eq. 5.8 and
//! eq. 5.12 disagree and 5.12 is meant:
//! `v_rep = v_rep,max / (1 + exp((2‖d‖/ρ − 1) α))`. It is half of `v_rep,max`
//! at `‖d‖ = ρ/2` and `1/(1 + e^α)` of it (0.25 % for `α = 6`) at `‖d‖ = ρ`,
//! so ρ is the distance from which the repulsion acts. The printed eq. 5.8,
//! `(‖d‖/(2/ρ) − 1) α`, would put the half point at `2/ρ` (8 m for
//! ρ = 0.25 m): repulsion everywhere in the workspace.

use serde::{Deserialize, Serialize};

/// Parameters of the repulsive sigmoid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RepulsionParams {
    /// Largest repulsive speed `v_rep,max`, m/s.
    pub v_max_m_s: f64,
    /// Distance from which the repulsion acts, ρ_F, m.
    pub rho_m: f64,
    /// Steepness α_F (6 in every test of the dissertation).
    pub alpha: f64,
}

impl Default for RepulsionParams {
    /// ρ_F = 0.25 m and α_F = 6 (the simulation of 5.3.2); v_rep,max = 0.5 m/s.
    fn default() -> Self {
        Self { v_max_m_s: 0.5, rho_m: 0.25, alpha: 6.0 }
    }
}

impl RepulsionParams {
    /// `v_rep / v_rep,max` at surface distance `d` (m), eq. 5.12 corrected.
    /// In (0, 1); negative distances (overlap) give more than at contact.
    pub fn ratio(&self, d: f64) -> f64 {
        1.0 / (1.0 + ((2.0 * d / self.rho_m - 1.0) * self.alpha).exp())
    }

    /// The repulsive speed at surface distance `d`, m/s.
    pub fn speed(&self, d: f64) -> f64 {
        self.v_max_m_s * self.ratio(d)
    }

    /// The distance at which the speed is `fraction` of its maximum
    /// (inverse of [`ratio`](Self::ratio)): `ρ/2 (1 + ln(1/f − 1)/α)`.
    pub fn distance_at_ratio(&self, fraction: f64) -> f64 {
        0.5 * self.rho_m * (1.0 + (1.0 / fraction - 1.0).ln() / self.alpha)
    }

    /// Checks the parameters are finite and positive.
    pub fn validate(&self) -> Result<(), crate::ArmError> {
        use recell_core::limits;
        let err = |e: limits::OutOfRange| crate::ArmError::Config(format!("repulsion {e}"));
        limits::SPEED_M_S.check("v_max_m_s", self.v_max_m_s).map_err(err)?;
        limits::LENGTH_M.check("rho_m", self.rho_m).map_err(err)?;
        limits::GAIN.check("alpha", self.alpha).map_err(err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eq. 5.8 exactly as printed, to show why it cannot be meant.
    fn printed_eq_5_8(p: &RepulsionParams, d: f64) -> f64 {
        p.v_max_m_s / (1.0 + ((d / (2.0 / p.rho_m) - 1.0) * p.alpha).exp())
    }

    #[test]
    fn corrected_form_acts_from_rho() {
        for rho in [0.25, 0.33, 0.40] {
            let p = RepulsionParams { v_max_m_s: 1.0, rho_m: rho, alpha: 6.0 };
            // Half at ρ/2: the exponent is zero there.
            assert!((p.ratio(rho / 2.0) - 0.5).abs() < 1e-15);
            // At ρ: 1/(1 + e^6) = 0.002473 ≈ 0.25 %.
            let at_rho = 1.0 / (1.0 + 6f64.exp());
            assert!((p.ratio(rho) - at_rho).abs() < 1e-15);
            assert!((at_rho - 0.002473).abs() < 1e-6);
            // At contact: 1/(1 + e^−6) = 99.75 %.
            assert!((p.ratio(0.0) - 0.997527).abs() < 1e-6);
            // Monotone decreasing in d.
            let mut last = f64::INFINITY;
            for k in 0..100 {
                let r = p.ratio(k as f64 * 0.01 - 0.1);
                assert!(r < last);
                last = r;
            }
            // The 1 % onset distance and its inverse.
            let d1 = p.distance_at_ratio(0.01);
            assert!((p.ratio(d1) - 0.01).abs() < 1e-12);
            assert!((d1 - rho / 2.0 * (1.0 + 99f64.ln() / 6.0)).abs() < 1e-12);
        }
    }

    #[test]
    fn printed_form_would_repel_across_the_workspace() {
        let p = RepulsionParams { v_max_m_s: 1.0, rho_m: 0.25, alpha: 6.0 };
        // As printed the half point is at 2/ρ = 8 m, and at ρ itself the
        // repulsion is still essentially at its maximum.
        assert!((printed_eq_5_8(&p, 8.0) - 0.5).abs() < 1e-12);
        assert!(printed_eq_5_8(&p, p.rho_m) > 0.99);
        assert!(printed_eq_5_8(&p, 1.0) > 0.99);
        // The corrected form agrees with the text: negligible beyond ρ.
        assert!(p.ratio(1.0) < 1e-7);
    }
}
