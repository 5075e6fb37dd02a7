//! The wheel–floor friction of section 3.3.2: slip ratio (eq. 3.7), slip
//! angle (eq. 3.8) and the piecewise-linear simplifications of Pacejka's
//! longitudinal force, lateral force and self-aligning torque curves.
//!
//! Each curve is odd and continuous, made of three straight pieces: it rises
//! linearly to its peak at the first break point (stable, adherent region,
//! coefficient f_a), falls linearly to the sliding level at the second break
//! point (stick-slip region), and stays there (sliding, coefficient f):
//!
//! ```text
//!  F(x) = sign(x) · { k f_a N |x| / x₁                          |x| ≤ x₁
//!                   { k N (f_a + (f − f_a)(|x| − x₁)/(x₂ − x₁))  x₁ < |x| ≤ x₂
//!                   { k f N                                       |x| > x₂
//! ```
//!
//! with k = 1 for the longitudinal force (x = slip ratio σ, break points
//! s₁, s₂), k = the lateral ratio F_μ,st/F_λ,st for the lateral force (x =
//! slip angle α, a₁, a₂) and k = the aligning arm M_st/F_λ,st for the
//! self-aligning torque (a_m1, a_m2). Table 3.5's peak values are these
//! curves at the load for which F_λ,st = f_a N = 122.01 N.

use crate::params::Friction;

/// A three-piece odd curve: peak `peak` at `x1`, level `sliding` from `x2`.
#[inline]
pub fn piecewise_odd(x: f64, x1: f64, x2: f64, peak: f64, sliding: f64) -> f64 {
    let ax = x.abs();
    let magnitude = if ax <= x1 {
        peak * ax / x1
    } else if ax <= x2 {
        peak + (sliding - peak) * (ax - x1) / (x2 - x1)
    } else {
        sliding
    };
    magnitude.copysign(x)
}

/// Longitudinal friction force F_λ(σ) in N under normal load `normal_n`:
/// positive when the wheel turns faster than it travels (traction).
#[inline]
pub fn longitudinal_force(fr: &Friction, slip_ratio: f64, normal_n: f64) -> f64 {
    piecewise_odd(slip_ratio, fr.s1, fr.s2, fr.f_a * normal_n, fr.f * normal_n)
}

/// Magnitude-with-sign of the lateral friction force F_μ(α) in N; the force
/// on the wheel is −F_μ(α) along μ (eq. 3.9): it opposes the lateral slip.
#[inline]
pub fn lateral_force(fr: &Friction, slip_angle: f64, normal_n: f64) -> f64 {
    let k = fr.lateral_ratio * normal_n;
    piecewise_odd(slip_angle, fr.a1, fr.a2, fr.f_a * k, fr.f * k)
}

/// Self-aligning torque M(α) in N·m about the vertical through the contact,
/// turning the wheel towards its velocity (eq. 3.9).
#[inline]
pub fn aligning_torque(fr: &Friction, slip_angle: f64, normal_n: f64) -> f64 {
    let k = fr.aligning_arm_m * normal_n;
    piecewise_odd(slip_angle, fr.am1, fr.am2, fr.f_a * k, fr.f * k)
}

/// Slip ratio (eq. 3.7) of a wheel with peripheral speed `rim_m_s` (ω r)
/// whose hub moves at `hub_m_s` along the wheel's heading. The denominator
/// is max(|ω r|, |V|, v_reg): for motion in either direction the ratio stays
/// in [−1, 1], and near standstill it is measured against the
/// regularisation speed so it stays finite and continuous.
#[inline]
pub fn slip_ratio(rim_m_s: f64, hub_m_s: f64, regularisation_m_s: f64) -> f64 {
    (rim_m_s - hub_m_s) / rim_m_s.abs().max(hub_m_s.abs()).max(regularisation_m_s)
}

/// Slip angle (eq. 3.8): asin(V_μ / |V|), the angle between the hub
/// velocity and the wheel's heading, in [−π/2, π/2]; |V| is floored at the
/// regularisation speed.
#[inline]
pub fn slip_angle(v_lambda: f64, v_mu: f64, regularisation_m_s: f64) -> f64 {
    let speed = v_lambda.hypot(v_mu).max(regularisation_m_s);
    (v_mu / speed).clamp(-1.0, 1.0).asin()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::BaseParams;

    fn friction() -> Friction {
        BaseParams::bundled("mir250").unwrap().friction
    }

    #[test]
    fn curves_are_odd_and_continuous() {
        let fr = friction();
        let n = 244.02;
        type Curve<'a> = (&'a str, Box<dyn Fn(f64) -> f64 + 'a>, f64, f64);
        let curves: [Curve; 3] = [
            ("longitudinal", Box::new(|x| longitudinal_force(&fr, x, n)), fr.s1, fr.s2),
            ("lateral", Box::new(|x| lateral_force(&fr, x, n)), fr.a1, fr.a2),
            ("aligning", Box::new(|x| aligning_torque(&fr, x, n)), fr.am1, fr.am2),
        ];
        for (name, curve, x1, x2) in &curves {
            // Odd everywhere on a fine grid.
            for i in 0..=2000 {
                let x = -1.5 + 3.0 * i as f64 / 2000.0;
                assert!((curve(x) + curve(-x)).abs() < 1e-12, "{name} not odd at {x}");
            }
            assert_eq!(curve(0.0), 0.0);
            // Continuous at the break points and at zero.
            for &b in &[0.0, *x1, *x2, -*x1, -*x2] {
                let eps = 1e-9;
                assert!((curve(b + eps) - curve(b - eps)).abs() < 1e-5, "{name} jumps at {b}");
            }
        }
    }

    #[test]
    fn table_3_5_peaks_are_reproduced() {
        // F_λ,st = f_a N = 122.01 N at N = 244.02 N; F_μ,st = 97.61 N; M_st = 1.04 N·m.
        let fr = friction();
        let n = 122.01 / fr.f_a;
        assert!((longitudinal_force(&fr, fr.s1, n) - 122.01).abs() < 1e-9);
        assert!((lateral_force(&fr, fr.a1, n) - 97.61).abs() < 0.01);
        assert!((aligning_torque(&fr, fr.am1, n) - 1.04).abs() < 1e-3);
        // Sliding level f N beyond the second break point.
        assert!((longitudinal_force(&fr, 0.95, n) - fr.f * n).abs() < 1e-9);
    }

    #[test]
    fn slip_definitions() {
        assert_eq!(slip_ratio(1.0, 1.0, 0.05), 0.0);
        assert!((slip_ratio(1.0, 0.5, 0.05) - 0.5).abs() < 1e-12);
        assert!((slip_ratio(0.0, 1.0, 0.05) + 1.0).abs() < 1e-12);
        assert!((slip_ratio(-1.0, -0.5, 0.05) + 0.5).abs() < 1e-12);
        assert!(slip_ratio(0.0, 0.0, 0.05).abs() < 1e-12);
        assert!((slip_angle(1.0, 1.0, 0.05) - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!((slip_angle(-1.0, 1.0, 0.05) - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!(slip_angle(0.0, 0.0, 0.05).abs() < 1e-12);
    }
}
