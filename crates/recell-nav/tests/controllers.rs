//! Controllers never emit NaN or exceed their limits on random fields, and
//! stop on missing data.

mod common;

use common::{field, params};
use nalgebra::Point2;
use proptest::prelude::*;
use recell_nav::control::{PersonAttractor, WorkbenchParams};
use recell_nav::{
    Field, Goal, GradientTracker, PersonAvoidance, PersonEstimate, Pose2, PredictiveLimit, Repulsor, TrackerParams,
    Workbench,
};

fn check(c: recell_nav::PlanarTwist, p: &TrackerParams) {
    assert!(c.v_m_s.is_finite() && c.omega_rad_s.is_finite(), "{c:?}");
    assert!(c.v_m_s >= 0.0 && c.v_m_s <= p.v_max_m_s + 1e-12, "{c:?}");
    assert!(c.omega_rad_s.abs() <= p.omega_max_rad_s + 1e-12, "{c:?}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn commands_are_finite_and_within_limits(
        seed in prop::array::uniform12(-3.0f64..3.0),
        x in -5.0f64..5.0, y in -5.0f64..5.0, h in -10.0f64..10.0,
        px in -5.0f64..5.0, py in -5.0f64..5.0,
    ) {
        let p = params();
        let f = field(&seed);
        let pose = Pose2::new(x, y, h);
        let mut g = GradientTracker::new(p, f.clone());
        let mut w = Workbench::new(p, f.clone(), WorkbenchParams { goal_heading_rad: Some(h), ..WorkbenchParams::default() });
        let attractor = PersonAttractor { angle_rad: 0.8, distance_m: 1.5, radius_m: 1.7, strength_ratio: 0.99 };
        let rep = Repulsor { center: Point2::origin(), beta: 1.0, gamma: 1.7 };
        let mut a = PersonAvoidance::new(p, f, 1, rep, Some(attractor), Some(PredictiveLimit::tiago()));
        for k in 0..40 {
            let t = k as f64 / 60.0;
            let person = [Some(PersonEstimate { position: Point2::new(px - 0.02 * k as f64, py), sampled_at_s: t })];
            check(g.step(Some(&pose), 1.0 / 60.0), &p);
            check(w.step(Some(&pose), 1.0 / 60.0), &p);
            check(a.step(Some(&pose), &person, 1.0 / 60.0), &p);
        }
        // Missing data stops every controller.
        prop_assert_eq!(g.step(None, 0.01), recell_nav::PlanarTwist::STOP);
        prop_assert_eq!(w.step(None, 0.01), recell_nav::PlanarTwist::STOP);
        prop_assert_eq!(a.step(Some(&pose), &[None], 0.01), recell_nav::PlanarTwist::STOP);
    }
}

/// The person controller reuses `−∇U` while neither the pose nor the field
/// changed; an edit of the field (`field_mut`) between ticks (same pose) must still
/// be followed, and a repeated tick must give the command a fresh controller
/// in the same state gives.
#[test]
fn person_controller_sees_field_edits_at_an_unchanged_pose() {
    let p = params();
    let goal = Goal { position: Point2::new(4.0, 0.0), sigma: 0.5 };
    let rep = Repulsor { center: Point2::origin(), beta: 3.0, gamma: 1.7 };
    let attractor = PersonAttractor { angle_rad: 0.8, distance_m: 2.5, radius_m: 2.5, strength_ratio: 0.99 };
    let mut c = PersonAvoidance::new(p, Field::new(goal), 1, rep, Some(attractor), Some(PredictiveLimit::tiago()));
    let pose = Pose2::new(0.0, 0.0, 0.0);
    let person = [Some(PersonEstimate { position: Point2::new(3.0, 0.4), sampled_at_s: 0.0 })];
    for _ in 0..30 {
        c.step(Some(&pose), &person, 1.0 / 60.0);
    }
    let mut twin = c.clone();
    assert_eq!(c.step(Some(&pose), &person, 1.0 / 60.0), twin.step(Some(&pose), &person, 1.0 / 60.0));
    // Move the goal behind the base: the base must turn the other way.
    let before = c.step(Some(&pose), &person, 1.0 / 60.0);
    assert!(before.omega_rad_s < 0.0, "the person at +y pushes the base right: {before:?}");
    c.field_mut().goal.position = Point2::new(-4.0, 3.0);
    let after = c.step(Some(&pose), &person, 1.0 / 60.0);
    assert!(after.omega_rad_s > 0.5, "the goal behind on the left turns the base left: {after:?}");
}
