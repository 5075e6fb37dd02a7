//! The direction angle of a planar vector, for the controllers' tick.
//!
//! [`atan2`] is the four-quadrant arctangent with an error of at most two
//! units in the last place (glibc's is correctly rounded in nearly every
//! case; the two differ by one unit in about a third of the inputs). It
//! costs about a third of glibc's instructions: the ratio of the smaller to
//! the larger component puts the angle in the first octant, where two
//! breakpoints reduce it to `|u| < 7/16` and an odd polynomial of degree 23
//! gives `atan(u)`; the octant, quadrant and sign are then restored.
//!
//! The polynomial coefficients and the split constants of `atan(1/2)` and
//! `atan(1)` are those of fdlibm's `s_atan.c` (Sun Microsystems, 1993;
//! freely redistributable), which also gives the error analysis.

/// Coefficients of `atan(u) = u − u (z aT[0] + z² aT[1] + …)`, `z = u²`
/// (fdlibm, `s_atan.c`).
const AT: [f64; 11] = [
    0.3333333333333293,
    -0.19999999999876483,
    0.14285714272503466,
    -0.11111110405462356,
    0.09090887133436507,
    -0.0769187620504483,
    0.06661073137387531,
    -0.058335701337905735,
    0.049768779946159324,
    -0.036531572744216916,
    0.016285820115365782,
];

/// `atan(1/2)` split into a double and the rest.
const ATAN_HALF: (f64, f64) = (0.4636476090008061, 2.2698777452961687e-17);
/// `atan(1)` split into a double and the rest.
const ATAN_ONE: (f64, f64) = (std::f64::consts::FRAC_PI_4, 3.061616997868383e-17);
/// π/2 split into a double and the rest.
const HALF_PI: (f64, f64) = (std::f64::consts::FRAC_PI_2, 6.123233995736766e-17);
/// π split into a double and the rest.
const PI: (f64, f64) = (std::f64::consts::PI, 1.2246467991473532e-16);

/// `u (z aT[0] + z² aT[1] + …)` with the even and odd terms evaluated side
/// by side.
#[inline]
fn tail(u: f64) -> f64 {
    let z = u * u;
    let w = z * z;
    let even = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    let odd = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    u * (even + odd)
}

/// `atan(t)` for `t` in `[0, 1]`.
#[inline]
fn atan_unit(t: f64) -> f64 {
    if t < 7.0 / 16.0 {
        t - tail(t)
    } else if t < 11.0 / 16.0 {
        // atan(t) = atan(1/2) + atan((2t − 1)/(2 + t)).
        let u = (2.0 * t - 1.0) / (2.0 + t);
        ATAN_HALF.0 - ((tail(u) - ATAN_HALF.1) - u)
    } else {
        // atan(t) = atan(1) + atan((t − 1)/(t + 1)).
        let u = (t - 1.0) / (t + 1.0);
        ATAN_ONE.0 - ((tail(u) - ATAN_ONE.1) - u)
    }
}

/// The angle of the vector `(x, y)` from the x axis, in `[−π, π]`, rad: what
/// `y.atan2(x)` gives, within two units in the last place. Zero vectors,
/// infinities and NaN go to [`f64::atan2`], so their conventions are kept.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let (small, large) = if ay <= ax { (ay, ax) } else { (ax, ay) };
    if !(large > 0.0 && large.is_finite() && small.is_finite()) {
        return y.atan2(x);
    }
    let t = atan_unit(small / large);
    let first_quadrant = if ay <= ax { t } else { (HALF_PI.0 - t) + HALF_PI.1 };
    let upper = if x.is_sign_negative() { (PI.0 - first_quadrant) + PI.1 } else { first_quadrant };
    upper.copysign(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform draws in `[lo, hi)` from a splitmix64 stream.
    struct Draws(u64);

    impl Draws {
        fn next(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    /// Distance between two doubles in units in the last place of `exact`.
    fn ulps(exact: f64, got: f64) -> f64 {
        if exact == got {
            return 0.0;
        }
        let spacing = f64::from_bits(exact.abs().to_bits() + 1) - exact.abs();
        (exact - got).abs() / spacing
    }

    #[test]
    fn within_two_ulps_of_the_library_arctangent() {
        let mut rng = Draws(21);
        let mut worst = 0.0f64;
        for i in 0..300_000 {
            let (y, x) = match i % 3 {
                0 => (rng.next(-1.0, 1.0), rng.next(-1.0, 1.0)),
                1 => {
                    let mut scaled = || rng.next(-1.0, 1.0) * 10f64.powf(rng.next(-8.0, 8.0));
                    (scaled(), scaled())
                }
                _ => {
                    let a = rng.next(-3.2, 3.2);
                    let r = 10f64.powf(rng.next(-3.0, 3.0));
                    (r * a.sin(), r * a.cos())
                }
            };
            let e = ulps(y.atan2(x), atan2(y, x));
            assert!(e <= 2.0, "atan2({y:e}, {x:e}): {} against {} ({e} ulp)", atan2(y, x), y.atan2(x));
            worst = worst.max(e);
        }
        // The polynomial is doing the work: most results are exact.
        assert!(worst >= 1.0, "{worst}");
    }

    #[test]
    fn axes_diagonals_and_special_values_match() {
        let values = [0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300, 3.5, -3.5, f64::INFINITY, f64::NEG_INFINITY, f64::NAN];
        for y in values {
            for x in values {
                let (exact, got) = (y.atan2(x), atan2(y, x));
                if exact.is_nan() {
                    assert!(got.is_nan(), "atan2({y}, {x}) = {got}");
                } else {
                    assert!(ulps(exact, got) <= 1.0, "atan2({y}, {x}): {got} against {exact}");
                    assert_eq!(exact.is_sign_negative(), got.is_sign_negative(), "sign of atan2({y}, {x})");
                }
            }
        }
        assert_eq!(atan2(0.0, -1.0), std::f64::consts::PI);
        assert_eq!(atan2(-0.0, -1.0), -std::f64::consts::PI);
        assert_eq!(atan2(1.0, 0.0), std::f64::consts::FRAC_PI_2);
        assert_eq!(atan2(1.0, 1.0), std::f64::consts::FRAC_PI_4);
    }
}
