//! Analysis of a field with local attractors (section 4.2.2): active radii,
//! the critical attractor strength α̃ and the placement constraints.
//!
//! **Active radius (eq. 4.3, 4.6, corrected).** For `U = β exp(−γ/2 r²)`,
//! `|∇U| = βγ r exp(−γ r²/2)`. Setting it to the zero threshold `s` and
//! squaring, `β²γ² r² e^{−γ r²} = s²`; with `u = −γ r²` this is
//! `u eᵘ = −s²/(β²γ)`, so `γ R*² = −W₋₁(−s²/(β²γ))`. The outer solution is
//! the lower branch. The printed argument `−s²/(2β²γ)` has a spurious factor
//! 2 (docs/errata.md, "Active radius of a Gaussian field"). A solution
//! exists while `s ≤ β √γ e^{−1/2}`, the maximum of the gradient (at
//! `r = 1/√γ`).
//!
//! **Critical strength (eq. 4.10–4.13).** On the axis from the goal through
//! the attractor (`x'`, origin at the goal), `∂U_ga/∂x' = σx' + αγ(x' − x'_a)
//! e^{−γ/2 (x' − x'_a)²}`. A saddle appears when this and its derivative
//! vanish together; eliminating α gives `γ x̃'(x̃' − x'_a)² = x'_a`, a cubic in
//! `t = x̃'/x'_a` whose root in `[1/3, 1]` is eq. 4.11–4.12. It exists when
//! `γ x'_a² ≥ 27/4`; otherwise no strength makes a local minimum and α̃ = ∞.

use nalgebra::{Point2, Vector2};
use serde::Serialize;
use thiserror::Error;

use crate::field::{Field, Goal, LocalAttractor, Repulsor};
use crate::lambert::lambert_w_m1;

/// Why a field quantity cannot be computed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AnalysisError {
    /// A parameter is not a positive finite number.
    #[error("{name} = {value}: expected a positive finite number")]
    NotPositive {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The fraction of the peak gradient must lie in (0, 1).
    #[error("gradient fraction {0}: expected a value in (0, 1)")]
    Fraction(f64),
}

fn positive(name: &'static str, value: f64) -> Result<f64, AnalysisError> {
    if value.is_finite() && value > 0.0 { Ok(value) } else { Err(AnalysisError::NotPositive { name, value }) }
}

/// The active radius of a Gaussian field.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ActiveRadius {
    /// `R*`, m: beyond it `|∇U| < s`. Zero when even the peak gradient is
    /// below the threshold.
    pub radius_m: f64,
    /// The peak gradient `β √γ e^{−1/2}`.
    pub peak_gradient: f64,
}

/// Active radius `R*` of `peak · exp(−γ/2 r²)` for the zero threshold `s`:
/// `R* = √(−W₋₁(−s²/(peak² γ)) / γ)`.
pub fn active_radius(peak: f64, gamma: f64, zero_threshold: f64) -> Result<ActiveRadius, AnalysisError> {
    let peak = positive("peak", peak)?;
    let gamma = positive("gamma", gamma)?;
    let s = positive("zero_threshold", zero_threshold)?;
    let peak_gradient = peak * gamma.sqrt() * (-0.5f64).exp();
    if s >= peak_gradient {
        return Ok(ActiveRadius { radius_m: 0.0, peak_gradient });
    }
    let w = lambert_w_m1(-s * s / (peak * peak * gamma)).unwrap_or(-1.0);
    Ok(ActiveRadius { radius_m: (-w / gamma).sqrt(), peak_gradient })
}

/// The decay γ that puts the gradient at `radius` to `fraction` of its peak,
/// on the outer side of the peak (how section 4.4.2 picks γ_o = 80.35 for
/// R_o = 0.25 m and 30 %): with `u = γR²`, `√u e^{(1−u)/2} = fraction`, so
/// `u = −W₋₁(−fraction²/e)`.
pub fn gamma_for_gradient_fraction(radius: f64, fraction: f64) -> Result<f64, AnalysisError> {
    let radius = positive("radius", radius)?;
    if !(fraction > 0.0 && fraction < 1.0) {
        return Err(AnalysisError::Fraction(fraction));
    }
    let u = -lambert_w_m1(-fraction * fraction / std::f64::consts::E).ok_or(AnalysisError::Fraction(fraction))?;
    Ok(u / (radius * radius))
}

/// The critical strength of a local attractor and where its saddle forms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CriticalStrength {
    /// α̃: for α ≥ α̃ a local minimum appears near the attractor;
    /// `f64::INFINITY` when none can form.
    pub alpha_tilde: f64,
    /// `x'_a = ‖x_a − x_g‖`, m.
    pub attractor_offset_m: f64,
    /// `x̃'`: distance of the would-be saddle from the goal, m (NaN when none).
    pub saddle_offset_m: f64,
    /// `ε = x'_a − x̃'`, m (zero when none).
    pub epsilon_m: f64,
    /// The would-be saddle in the world (the attractor centre when none).
    pub saddle: Point2<f64>,
}

/// α̃ of an attractor of decay `gamma` at `attractor` with the goal `goal`
/// (eq. 4.11–4.13).
pub fn critical_strength(goal: &Goal, attractor: &Point2<f64>, gamma: f64) -> Result<CriticalStrength, AnalysisError> {
    let sigma = positive("sigma", goal.sigma)?;
    let gamma = positive("gamma", gamma)?;
    let axis = attractor - goal.position;
    let xa = positive("attractor distance from the goal", axis.norm())?;
    let k = 27.0 / (2.0 * gamma * xa * xa) - 1.0;
    if k > 1.0 {
        return Ok(CriticalStrength {
            alpha_tilde: f64::INFINITY,
            attractor_offset_m: xa,
            saddle_offset_m: f64::NAN,
            epsilon_m: 0.0,
            saddle: *attractor,
        });
    }
    let theta = k.max(-1.0).acos();
    let xs = 2.0 / 3.0 * xa * (((theta + 4.0 * std::f64::consts::PI) / 3.0).cos() + 1.0);
    Ok(strength_at_saddle(sigma, gamma, goal, &axis, xa, xs))
}

/// The same as [`critical_strength`], with the cubic of eq. 4.11 solved by
/// Halley's method from `saddle_ratio_guess` (a previous `x̃'/x'_a`, e.g. of
/// the same attractor one sensor frame earlier) instead of the trigonometric
/// form: a few multiply-adds and one division per iteration instead of
/// `acos` and `cos`. The cubic is `f(t) = t (t − 1)² − 1/(γ x'_a²) = 0` for
/// `t = x̃'/x'_a` on `[1/3, 1]`, where it decreases. Halley's error cubes
/// per iteration (`e' ≈ A e³` with `A ≈ (f''/2f')²`), so where `|f'| ≥ 0.02`
/// (A ≤ 2 500) a step below 10⁻⁷ t leaves an error below 10⁻¹⁷ t and ends
/// the iteration; nearer the double roots a step below 10⁻¹⁵ t does. The
/// iteration is kept when it ends so within six iterations and stays in
/// the interval, otherwise (no guess, a guess far off, or the double root
/// at `t = 1/3` where the derivative vanishes) the closed form is used. Both
/// agree to a few units in the last place (tested). From one Kinect frame
/// to the next this takes two or three iterations where Newton's method
/// took four or five, each ending in a division the next one waits for.
pub fn critical_strength_near(
    goal: &Goal,
    attractor: &Point2<f64>,
    gamma: f64,
    saddle_ratio_guess: Option<f64>,
) -> Result<CriticalStrength, AnalysisError> {
    let (Some(mut t), Ok(sigma), Ok(gamma)) =
        (saddle_ratio_guess, positive("sigma", goal.sigma), positive("gamma", gamma))
    else {
        return critical_strength(goal, attractor, gamma);
    };
    let axis = attractor - goal.position;
    let xa = axis.norm();
    let c = 1.0 / (gamma * xa * xa);
    if !(xa > 0.0 && xa.is_finite() && c < 4.0 / 27.0 && t > 1.0 / 3.0 && t <= 1.0) {
        return critical_strength(goal, attractor, gamma);
    }
    for _ in 0..6 {
        let f = t * (t - 1.0) * (t - 1.0) - c;
        let slope = (t - 1.0) * (3.0 * t - 1.0);
        let curvature = 6.0 * t - 4.0;
        let step = 2.0 * f * slope / (2.0 * slope * slope - f * curvature);
        t -= step;
        if !(t > 1.0 / 3.0 && t <= 1.0) {
            break;
        }
        let tolerance = if slope.abs() >= 0.02 { 1e-7 } else { 1e-15 };
        if step.abs() <= tolerance * t {
            return Ok(strength_at_saddle(sigma, gamma, goal, &axis, xa, xa * t));
        }
    }
    critical_strength(goal, attractor, gamma)
}

/// α̃ (eq. 4.13) and the report, for the saddle at `xs` from the goal.
fn strength_at_saddle(sigma: f64, gamma: f64, goal: &Goal, axis: &Vector2<f64>, xa: f64, xs: f64) -> CriticalStrength {
    let dx = xs - xa;
    let alpha_tilde = -sigma * xs / (gamma * dx * (-0.5 * gamma * dx * dx).exp());
    CriticalStrength {
        alpha_tilde,
        attractor_offset_m: xa,
        saddle_offset_m: xs,
        epsilon_m: xa - xs,
        saddle: goal.position + axis * (xs / xa),
    }
}

/// Whether the segment `a`–`b` meets the disc of `radius` around `c`.
fn segment_meets_disc(a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>, radius: f64) -> bool {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 { ((c - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (a + ab * t - c).norm() <= radius
}

/// One placement constraint and how far it holds (positive margin) or
/// fails (negative margin).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConstraintCheck {
    /// What is checked, e.g. `"4.8 attractor 0 outside obstacle 0 active region"`.
    pub name: String,
    /// Whether it holds.
    pub holds: bool,
    /// Slack of the inequality in its own unit (m, or units of α).
    pub margin: f64,
}

/// Analysis of one local attractor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttractorReport {
    /// Critical strength and saddle.
    pub critical: CriticalStrength,
    /// α / α̃.
    pub strength_ratio: f64,
    /// Active radius `R_a*`, m.
    pub active_radius_m: f64,
}

/// The field diagnostic: α̃ and active radii of every source, constraints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldReport {
    /// The zero threshold used, in units of |∇U|.
    pub zero_threshold: f64,
    /// Active radius `R_o*` of each repulsor, m.
    pub active_radius_obstacles_m: Vec<f64>,
    /// One entry per local attractor.
    pub attractors: Vec<AttractorReport>,
    /// Every constraint, for every attractor (and obstacle).
    pub constraints: Vec<ConstraintCheck>,
}

impl FieldReport {
    /// Whether every constraint holds.
    pub fn all_hold(&self) -> bool {
        self.constraints.iter().all(|c| c.holds)
    }
}

/// Constraint 4.8 with ε̃ of eq. 4.14–4.15, for one attractor and obstacle.
fn obstacle_clearance(
    goal: &Goal,
    a: &LocalAttractor,
    crit: &CriticalStrength,
    o: &Repulsor,
    obstacle_active_m: f64,
) -> (f64, bool) {
    let crosses = segment_meets_disc(&a.center, &goal.position, &o.center, obstacle_active_m);
    let eps = if crosses { crit.epsilon_m } else { 0.0 };
    ((a.center - o.center).norm() - obstacle_active_m - eps, crosses)
}

/// Analyses `field` with the zero threshold `s`: α̃ of every attractor,
/// active radii, and constraints 4.8 (with ε̃ of 4.14/4.15), 4.9 and α < α̃.
pub fn analyse(field: &Field, zero_threshold: f64) -> Result<FieldReport, AnalysisError> {
    let mut active_obstacles = Vec::with_capacity(field.repulsors.len());
    for o in &field.repulsors {
        active_obstacles.push(active_radius(o.beta, o.gamma, zero_threshold)?.radius_m);
    }
    let mut attractors = Vec::new();
    let mut constraints = Vec::new();
    for (i, a) in field.attractors.iter().enumerate() {
        let crit = critical_strength(&field.goal, &a.center, a.gamma)?;
        let active_a = if a.alpha > 0.0 { active_radius(a.alpha, a.gamma, zero_threshold)?.radius_m } else { 0.0 };
        for (j, o) in field.repulsors.iter().enumerate() {
            let (margin, crosses) = obstacle_clearance(&field.goal, a, &crit, o, active_obstacles[j]);
            constraints.push(ConstraintCheck {
                name: format!(
                    "4.8 attractor {i} outside the active region of obstacle {j} (ε̃ = {}, eq. {})",
                    if crosses { "ε" } else { "0" },
                    if crosses { "4.15" } else { "4.14" }
                ),
                holds: margin > 0.0,
                margin,
            });
        }
        let margin = crit.attractor_offset_m - active_a;
        constraints.push(ConstraintCheck {
            name: format!("4.9 goal outside the active region of attractor {i}"),
            holds: margin >= 0.0,
            margin,
        });
        let margin = crit.alpha_tilde - a.alpha;
        constraints.push(ConstraintCheck {
            name: format!("attractor {i} strength below the critical α̃ (no local minimum)"),
            holds: margin > 0.0,
            margin: if margin.is_finite() { margin } else { f64::MAX },
        });
        attractors.push(AttractorReport {
            critical: crit,
            strength_ratio: if crit.alpha_tilde.is_finite() { a.alpha / crit.alpha_tilde } else { 0.0 },
            active_radius_m: active_a,
        });
    }
    Ok(FieldReport { zero_threshold, active_radius_obstacles_m: active_obstacles, attractors, constraints })
}

/// Gradient descent on `field` from `start` with a fixed step, stopping where
/// the gradient vanishes: the point reached and whether the Hessian there is
/// positive definite (a minimum). A numerical check of the analysis.
pub fn descend(field: &Field, start: Point2<f64>, step_m: f64, max_steps: usize) -> (Point2<f64>, bool) {
    let mut x = start;
    for _ in 0..max_steps {
        let g = field.gradient(&x);
        if g.norm() < 1e-9 {
            break;
        }
        // Normalised steps near steep walls, plain gradient steps elsewhere.
        let d: Vector2<f64> = if g.norm() * step_m > 0.01 { g.normalize() * 0.01 } else { g * step_m };
        x -= d;
    }
    let h = field.eval(&x).hessian;
    let is_min = h[(0, 0)] > 0.0 && h.determinant() > 0.0;
    (x, is_min)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Newton from a nearby guess gives the closed form's α̃ and saddle to
    /// round-off; a bad or missing guess falls back to the closed form.
    #[test]
    fn newton_saddle_matches_the_closed_form() {
        let goal = Goal { position: Point2::new(6.0, 0.0), sigma: 0.5 };
        let mut checked = 0;
        for i in 0..4000 {
            let angle = i as f64 * 0.37;
            let r = 0.3 + (i % 97) as f64 * 0.05;
            let attractor = goal.position + Vector2::new(angle.cos(), angle.sin()) * r;
            let gamma = 0.5 + (i % 13) as f64 * 2.3;
            let exact = critical_strength(&goal, &attractor, gamma).unwrap();
            let t = exact.saddle_offset_m / exact.attractor_offset_m;
            for guess in [Some(t * (1.0 + 1e-3)), Some(t * (1.0 - 2e-4)), Some(t), None, Some(5.0), Some(0.2)] {
                let near = critical_strength_near(&goal, &attractor, gamma, guess).unwrap();
                if exact.alpha_tilde.is_infinite() {
                    assert!(near.alpha_tilde.is_infinite());
                    continue;
                }
                let rel = ((near.alpha_tilde - exact.alpha_tilde) / exact.alpha_tilde).abs();
                assert!(
                    rel < 1e-12,
                    "α̃ {} vs {} (γ {gamma}, r {r}, guess {guess:?})",
                    near.alpha_tilde,
                    exact.alpha_tilde
                );
                assert!((near.saddle_offset_m - exact.saddle_offset_m).abs() < 1e-13 * exact.attractor_offset_m);
                assert!((near.saddle - exact.saddle).norm() < 1e-12);
                checked += 1;
            }
        }
        assert!(checked > 10_000, "{checked}");
        // Bad parameters are reported as by the closed form.
        assert!(critical_strength_near(&goal, &Point2::new(1.0, 1.0), -1.0, Some(0.5)).is_err());
        assert!(critical_strength_near(&goal, &goal.position, 3.0, Some(0.5)).is_err());
    }

    fn sim_goal() -> Goal {
        Goal { position: Point2::new(2.5, 0.0), sigma: 0.5 }
    }

    /// Erratum of eq. 4.3/4.6 (docs/errata.md, "Active radius of a Gaussian
    /// field"): the corrected radius has |∇U| = s.
    #[test]
    fn active_radius_has_the_threshold_gradient() {
        for (beta, gamma, s) in [(1.0, 80.35, 0.01), (0.266, 17.02, 0.01), (2.0, 1.7, 0.05), (1.0, 80.35, 1.0)] {
            let r = active_radius(beta, gamma, s).unwrap().radius_m;
            let o = Repulsor { center: Point2::origin(), beta, gamma };
            let g = o.gradient(&Point2::new(r, 0.0)).norm();
            assert!((g - s).abs() < 1e-10 * s.max(1.0), "β {beta} γ {gamma}: |∇U(R*)| = {g}, s = {s}");
            // Outer side: the gradient keeps falling beyond R*.
            assert!(o.gradient(&Point2::new(r * 1.01, 0.0)).norm() < s);
            assert!(r > 1.0 / gamma.sqrt());
        }
        // The printed form (factor 2) misses the threshold.
        let (beta, gamma, s) = (1.0f64, 80.35f64, 0.01f64);
        let printed = (-lambert_w_m1(-s * s / (2.0 * beta * beta * gamma)).unwrap() / gamma).sqrt();
        let g = Repulsor { center: Point2::origin(), beta, gamma }.gradient(&Point2::new(printed, 0.0)).norm();
        assert!((g - s).abs() > 0.1 * s);
        assert_eq!(active_radius(1.0, 80.35, 100.0).unwrap().radius_m, 0.0);
        assert!(active_radius(-1.0, 80.35, 0.01).is_err());
    }

    /// Check of eq. 4.2 (docs/errata.md, "Steepness of the obstacle field"):
    /// γ_o = 80.35 puts 30 % of the peak gradient at 0.25 m.
    #[test]
    fn gamma_of_the_turtlebot_obstacle() {
        let g = gamma_for_gradient_fraction(0.25, 0.3).unwrap();
        assert!((g - 80.35).abs() < 0.01, "γ = {g}");
        let o = Repulsor { center: Point2::origin(), beta: 1.0, gamma: 80.35 };
        let peak = active_radius(1.0, 80.35, 1e-3).unwrap().peak_gradient;
        let ratio = o.gradient(&Point2::new(0.25, 0.0)).norm() / peak;
        assert!((ratio - 0.30).abs() < 1e-3, "ratio {ratio}");
    }

    /// Section 4.4.2: α = 0.8 α̃ is the printed 0.266.
    #[test]
    fn critical_strength_of_the_simulation_tests() {
        let c = critical_strength(&sim_goal(), &Point2::new(0.64, -0.46), 17.02).unwrap();
        assert!((0.8 * c.alpha_tilde - 0.266).abs() < 0.001, "α̃ = {}", c.alpha_tilde);
        assert!(c.saddle_offset_m < c.attractor_offset_m && c.epsilon_m > 0.0);
    }

    /// The closed form against a numerical search along the axis: bisection on
    /// α for the appearance of a sign change of ∂U/∂x' on (0, x'_a).
    #[test]
    fn critical_strength_matches_a_numerical_saddle_search() {
        for (sigma, xa, gamma) in [(0.5, 1.916, 17.02), (1.0, 1.0, 10.0), (0.2, 3.0, 2.0), (0.5, 0.8, 11.0)] {
            let goal = Goal { position: Point2::origin(), sigma };
            let c = critical_strength(&goal, &Point2::new(xa, 0.0), gamma).unwrap();
            // ∂U/∂x' is negative at 0 and crosses zero upward at the global
            // minimum; a downward crossing on (0, x'_a) means a second minimum.
            let has_min = |alpha: f64| {
                let slope = |x: f64| {
                    let d = x - xa;
                    sigma * x + alpha * gamma * d * (-0.5 * gamma * d * d).exp()
                };
                (1..4000).any(|i| {
                    let (x0, x1) = (xa * (i - 1) as f64 / 4000.0, xa * i as f64 / 4000.0);
                    slope(x0) > 0.0 && slope(x1) <= 0.0
                })
            };
            // The strengths with a second minimum form an interval (α̃, α_max):
            // scan upward to the first one, then bisect.
            let mut hi = 1e-4;
            while !has_min(hi) {
                hi *= 1.02;
                assert!(hi < 1e3, "no local minimum found");
            }
            let mut lo = hi / 1.02;
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if has_min(mid) { hi = mid } else { lo = mid }
            }
            assert!(
                (hi - c.alpha_tilde).abs() < 1e-3 * c.alpha_tilde,
                "{sigma} {xa} {gamma}: {hi} vs {}",
                c.alpha_tilde
            );
            // In 2D: just above α̃ a descent from the attractor stops in a
            // local minimum; just below it reaches the goal.
            let mut f = Field::new(goal);
            f.attractors.push(LocalAttractor { center: Point2::new(xa, 0.0), alpha: 1.05 * c.alpha_tilde, gamma });
            let (x, is_min) = descend(&f, Point2::new(xa, 0.01), 0.01, 200_000);
            assert!(is_min && x.x > 0.5 * xa, "stuck at {x}");
            f.attractors[0].alpha = 0.95 * c.alpha_tilde;
            // (the global minimum sits a little off the goal, towards the attractor)
            let (x, is_min) = descend(&f, Point2::new(xa, 0.01), 0.01, 200_000);
            assert!(is_min && x.x < 0.5 * c.saddle_offset_m, "reached {x}");
        }
        let far =
            critical_strength(&Goal { position: Point2::origin(), sigma: 1.0 }, &Point2::new(0.5, 0.0), 1.0).unwrap();
        assert!(far.alpha_tilde.is_infinite());
    }

    #[test]
    fn constraint_report_names_what_fails() {
        let mut f = Field::new(sim_goal());
        f.repulsors.push(Repulsor { center: Point2::new(1.25, 0.0), beta: 1.0, gamma: 80.35 });
        f.attractors.push(LocalAttractor { center: Point2::new(0.64, -0.46), alpha: 0.266, gamma: 17.02 });
        let r = analyse(&f, 0.01).unwrap();
        assert!(r.all_hold(), "{:#?}", r.constraints);
        // Attractor too close to the obstacle, too strong, and covering the goal.
        f.attractors[0] = LocalAttractor { center: Point2::new(1.35, -0.1), alpha: 5.0, gamma: 1.0 };
        let r = analyse(&f, 0.01).unwrap();
        let failing: Vec<&str> = r.constraints.iter().filter(|c| !c.holds).map(|c| c.name.as_str()).collect();
        assert!(failing.iter().any(|n| n.starts_with("4.8")), "{failing:?}");
        assert!(failing.iter().any(|n| n.starts_with("4.9")), "{failing:?}");
        assert!(r.constraints.iter().all(|c| c.holds == (c.margin > 0.0) || c.margin == 0.0));
    }
}
