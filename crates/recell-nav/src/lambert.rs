//! The Lambert W function on the reals: the inverse of `w ↦ w eʷ`.
//!
//! For `x ∈ [−1/e, 0)` the equation `w eʷ = x` has two real solutions: the
//! principal branch `W₀(x) ≥ −1` and the lower branch `W₋₁(x) ≤ −1`. The
//! active radius of a Gaussian field (eq. 4.3, 4.6) needs the lower branch.
//!
//! Both are computed by Halley's iteration on `f(w) = w eʷ − x`,
//! `w ← w − f / (eʷ(w + 1) − (w + 2) f / (2w + 2))`, from a starting point
//! given by the series at the branch point `x = −1/e`
//! (`w ≈ −1 + p − p²/3 + 11p³/72`, `p = ±√(2(1 + e x))`) or, for W₋₁ near 0,
//! by the asymptotic `w ≈ L₁ − L₂ + L₂/L₁` with `L₁ = ln(−x)`, `L₂ = ln(−L₁)`
//! (Corless et al., "On the Lambert W function", 1996, eq. 4.19 and 4.22).

use std::f64::consts::E;

/// The branch point `−1/e`.
pub const BRANCH_POINT: f64 = -1.0 / E;

fn halley(x: f64, mut w: f64) -> f64 {
    for _ in 0..64 {
        let ew = w.exp();
        let f = w * ew - x;
        if f == 0.0 {
            break;
        }
        let wp1 = w + 1.0;
        // At the branch point (w = −1) the derivative vanishes; the start
        // value is then already exact to rounding.
        if wp1.abs() < 1e-12 {
            break;
        }
        let step = f / (ew * wp1 - (w + 2.0) * f / (2.0 * wp1));
        w -= step;
        if step.abs() <= 4.0 * f64::EPSILON * w.abs().max(1.0) {
            break;
        }
    }
    w
}

/// Series of both branches at the branch point, in `p = ±√(2(1 + e x))`.
fn branch_series(p: f64) -> f64 {
    -1.0 + p - p * p / 3.0 + 11.0 / 72.0 * p * p * p
}

/// The lower branch `W₋₁(x)` for `x ∈ [−1/e, 0)`; `None` outside.
pub fn lambert_w_m1(x: f64) -> Option<f64> {
    if !(BRANCH_POINT - 1e-15..0.0).contains(&x) {
        return None;
    }
    let x = x.max(BRANCH_POINT);
    let start = if x < -0.25 {
        branch_series(-(2.0 * (1.0 + E * x)).max(0.0).sqrt())
    } else {
        let l1 = (-x).ln();
        let l2 = (-l1).ln();
        l1 - l2 + l2 / l1
    };
    Some(halley(x, start))
}

/// The principal branch `W₀(x)` for `x ≥ −1/e`; `None` below or for NaN.
pub fn lambert_w0(x: f64) -> Option<f64> {
    if !(x.is_finite() && x >= BRANCH_POINT - 1e-15) {
        return None;
    }
    let x = x.max(BRANCH_POINT);
    let start = if x < -0.25 {
        branch_series((2.0 * (1.0 + E * x)).max(0.0).sqrt())
    } else if x < 3.0 {
        (1.0 + x).ln()
    } else {
        let l1 = x.ln();
        l1 - l1.ln()
    };
    Some(halley(x, start))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_branches_invert_w_exp_w() {
        let mut x = BRANCH_POINT;
        while x < 0.0 {
            let wm = lambert_w_m1(x).unwrap();
            let w0 = lambert_w0(x).unwrap();
            assert!(wm <= -1.0 + 1e-7 && w0 >= -1.0 - 1e-7, "x {x}: {wm} {w0}");
            assert!((wm * wm.exp() - x).abs() < 1e-13, "W-1({x}) = {wm}");
            assert!((w0 * w0.exp() - x).abs() < 1e-13, "W0({x}) = {w0}");
            x += 1e-3;
        }
        for x in [1e-300, 1e-30, 1e-10, 1e-6] {
            let wm = lambert_w_m1(-x).unwrap();
            assert!(((wm * wm.exp() + x) / x).abs() < 1e-12, "W-1(-{x}) = {wm}");
        }
        for x in [0.0, 0.5, 1.0, E, 10.0, 1e6, 1e100] {
            let w = lambert_w0(x).unwrap();
            assert!(((w * w.exp() - x) / x.max(1.0)).abs() < 1e-12, "W0({x}) = {w}");
        }
    }

    #[test]
    fn known_values() {
        // W0(1) is the omega constant; W-1(-1/e) = W0(-1/e) = -1;
        // W-1(-ln2 / 2) = -2 ln 2 (since -2ln2 · e^{-2 ln 2} = -ln2/2).
        assert!((lambert_w0(1.0).unwrap() - 0.567_143_290_409_783_8).abs() < 1e-15);
        assert!((lambert_w_m1(BRANCH_POINT).unwrap() + 1.0).abs() < 1e-7);
        assert!((lambert_w0(BRANCH_POINT).unwrap() + 1.0).abs() < 1e-7);
        let x = -std::f64::consts::LN_2 / 2.0;
        assert!((lambert_w_m1(x).unwrap() + 2.0 * std::f64::consts::LN_2).abs() < 1e-14);
        assert!((lambert_w0(x).unwrap() + std::f64::consts::LN_2).abs() < 1e-14);
        assert!((lambert_w_m1(-0.1).unwrap() - -3.577_152_063_957_297).abs() < 1e-13);
    }

    #[test]
    fn outside_the_domain_is_none() {
        assert!(lambert_w_m1(0.0).is_none());
        assert!(lambert_w_m1(0.1).is_none());
        assert!(lambert_w_m1(-0.4).is_none());
        assert!(lambert_w0(-0.4).is_none());
        assert!(lambert_w0(f64::NAN).is_none());
        assert!(lambert_w_m1(f64::NAN).is_none());
    }
}
