//! The implausible-jump rule and the bone envelope on generated recordings
//! with the artefacts of real Kinect V2 ones: a 12 cm joint jump within one
//! frame, bone lengths that change from frame to frame (a forearm of
//! 0.231 ± 0.019 m dropping to 0.119 m for a frame), two bodies at once.

use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use recell_body::guard::{BoneEnvelope, GuardOutcome, JumpGuard, JumpGuardConfig, JumpRule};
use recell_core::shapes::Capsule;
use recell_core::skeleton::{JOINT_COUNT, JointId, Limb, OperatorCapsules, SkeletonFrame, TrackingState};

fn still_body(t: f64) -> SkeletonFrame {
    let mut f = SkeletonFrame::empty(t, 0);
    for j in 0..JOINT_COUNT {
        f.joints[j] = Point3::new(0.01 * j as f64, 1.0 - 0.04 * j as f64, 2.5);
        f.states[j] = TrackingState::Tracked;
    }
    f
}

#[test]
fn a_one_frame_glitch_is_held_and_a_persistent_jump_is_taken_next_frame() {
    let wrist = JointId::WristRight.index();
    let rest = still_body(0.0).joints[wrist];
    let jump = Vector3::new(0.0, 0.0, -0.12);
    let mut guard = JumpGuard::new(JumpGuardConfig::default());
    let mut outcomes = Vec::new();
    for k in 0..40 {
        let t = k as f64 / 30.0;
        let mut f = still_body(t);
        // Frame 10 alone jumps 12 cm; from frame 20 on the wrist stays there.
        if k == 10 || k >= 20 {
            f.joints[wrist] += jump;
        }
        outcomes.push((guard.apply(7, &mut f), f.joints[wrist]));
    }
    assert_eq!(outcomes[10], (GuardOutcome::Held(1), rest), "the glitch vanishes");
    assert_eq!(outcomes[11].0, GuardOutcome::Plausible);
    assert_eq!(outcomes[20], (GuardOutcome::Held(1), rest), "held for one frame");
    assert_eq!(outcomes[21], (GuardOutcome::Plausible, rest + jump), "then taken");
    assert_eq!(guard.held_total(), 2);
    // A hand at 1.8 m/s (under ISO 13855's 2 m/s) is never held.
    let mut guard = JumpGuard::new(JumpGuardConfig::default());
    for k in 0..30 {
        let t = k as f64 / 30.0;
        let mut f = still_body(t);
        f.joints[wrist] += Vector3::new(1.8 * t, 0.0, 0.0);
        assert_eq!(guard.apply(1, &mut f), GuardOutcome::Plausible, "frame {k}");
    }
    // Under the stop rule the glitch asks for a stop; bodies are apart.
    let mut guard = JumpGuard::new(JumpGuardConfig { rule: JumpRule::Stop, ..JumpGuardConfig::default() });
    let (mut a, mut b) = (still_body(0.0), still_body(0.0));
    guard.apply(1, &mut a);
    guard.apply(2, &mut b);
    let mut a = still_body(1.0 / 30.0);
    a.joints[wrist] += jump;
    assert_eq!(guard.apply(1, &mut a), GuardOutcome::Stop);
    let mut b = still_body(1.0 / 30.0);
    assert_eq!(guard.apply(2, &mut b), GuardOutcome::Plausible);
    assert_eq!(guard.stops(), 1);
}

/// The forearm's capsule (elbow at the origin, wrist along x) of length
/// `length`, every other capsule invalid.
fn forearm(t: f64, length: f64) -> OperatorCapsules {
    let mut c = OperatorCapsules::none(t);
    let k = Limb::ALL.iter().position(|l| *l == Limb::ForearmRight).unwrap();
    c.capsules[k] = Capsule::new(Point3::origin(), Point3::new(length, 0.0, 0.0), 0.05);
    c.valid[k] = true;
    c
}

#[test]
fn capsules_never_shrink_below_the_recent_bone_length() {
    let k = Limb::ALL.iter().position(|l| *l == Limb::ForearmRight).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut envelope = BoneEnvelope::new(1.0);
    let mut recent: Vec<(f64, f64)> = Vec::new();
    let mut t = 0.0;
    for frame in 0..300 {
        // 28–68 ms apart (dropped frames), 0.231 ± 0.019 m, a 0.119 m frame.
        t += rng.random_range(0.028..0.068);
        let length = if frame == 150 { 0.119 } else { 0.231 + 0.019 * rng.random_range(-1.7..1.7) };
        let mut c = forearm(t, length);
        envelope.apply(1, &mut c);
        recent.retain(|&(t0, _)| t - t0 <= 1.0);
        recent.push((t, length));
        let want = recent.iter().map(|&(_, l)| l).fold(0.0, f64::max);
        let capsule = c.capsules[k];
        let got = (capsule.b - capsule.a).norm();
        assert!(got >= want - 1e-12, "frame {frame}: {got} < {want}");
        if frame == 150 {
            // Whichever end moved, the real wrist (0.231 m out) is inside.
            assert!(capsule.b.x >= 0.231 && capsule.a.x <= 0.119 - 0.231, "{capsule:?}");
        }
    }
    assert!(envelope.reference_length(1, Limb::ForearmRight).unwrap() > 0.25);
    // Another body keeps its own statistics.
    let mut other = forearm(20.0, 0.2);
    envelope.apply(2, &mut other);
    assert!(((other.capsules[k].b - other.capsules[k].a).norm() - 0.2).abs() < 1e-12);
}
