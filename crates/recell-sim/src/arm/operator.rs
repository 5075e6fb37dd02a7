//! The simulated operator: a parametric reach (shoulder fixed, the hand
//! travels to a target and back) or the replay of a recorded skeleton CSV.
//!
//! The body is a standing adult in a body frame (x forward, y to the left,
//! z up), placed by the position of its `SpineBase` joint and its heading.
//! During a reach the hand tip follows a minimum-jerk profile from the arm
//! hanging at rest to the target and back; the wrist sits on the line from
//! the shoulder to the hand tip, and the elbow is placed by two-link inverse
//! kinematics bending downwards.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use recell_core::skeleton::{JOINT_COUNT, JointId, SkeletonFrame, TrackingState};
use serde::{Deserialize, Serialize};

/// Upper arm (shoulder to elbow), m.
const UPPER_ARM_M: f64 = 0.30;
/// Forearm (elbow to wrist), m.
const FOREARM_M: f64 = 0.26;
/// Wrist to hand centre, m.
const WRIST_TO_HAND_M: f64 = 0.08;
/// Wrist to hand tip, m.
const WRIST_TO_TIP_M: f64 = 0.15;

/// Which arm reaches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The left arm (the dissertation's tests).
    Left,
    /// The right arm.
    Right,
}

/// A parametric reach.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachMotion {
    /// World position of the SpineBase joint, m.
    pub spine_base_m: [f64; 3],
    /// Heading of the body's x axis in the world, degrees about z.
    pub facing_deg: f64,
    /// The reaching arm.
    pub arm: Side,
    /// World position the hand tip reaches for, m.
    pub target_m: [f64; 3],
    /// When the reach starts, s.
    pub start_s: f64,
    /// Time to extend the arm, s.
    pub extend_s: f64,
    /// Time held extended, s.
    pub hold_s: f64,
    /// Time to withdraw, s.
    pub retract_s: f64,
}

fn smooth(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

impl ReachMotion {
    /// `world_from_body`.
    pub fn world_from_body(&self) -> Isometry3<f64> {
        let p = self.spine_base_m;
        Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_euler_angles(0.0, 0.0, self.facing_deg.to_radians()),
        )
    }

    /// The extension in [0, 1] at time `t`.
    pub fn extension(&self, t: f64) -> f64 {
        let t1 = self.start_s + self.extend_s;
        let t2 = t1 + self.hold_s;
        if t <= self.start_s {
            0.0
        } else if t < t1 {
            smooth((t - self.start_s) / self.extend_s.max(1e-9))
        } else if t <= t2 {
            1.0
        } else {
            1.0 - smooth((t - t2) / self.retract_s.max(1e-9))
        }
    }

    /// When the arm is back at rest, s.
    pub fn end_s(&self) -> f64 {
        self.start_s + self.extend_s + self.hold_s + self.retract_s
    }

    /// The true skeleton at `t`, world frame, every joint tracked.
    pub fn skeleton_at(&self, t: f64) -> SkeletonFrame {
        self.skeleton_extended(t, self.extension(t))
    }

    /// The skeleton at time `t` with the arm at extension `k` in [0, 1]
    /// ([`skeleton_at`](Self::skeleton_at) is `k = extension(t)`). Its
    /// joints depend on the body's placement, the arm, the target and `k`
    /// alone (see [`ReachPose`]), so a caller whose pose did not change may
    /// keep them.
    pub fn skeleton_extended(&self, t: f64, k: f64) -> SkeletonFrame {
        let world_from_body = self.world_from_body();
        let mut f = standing_body(t);
        let (s, e, w, h, tip, thumb) = arm_joints(self.arm);
        let shoulder = f.joints[s.index()];
        let target_body = world_from_body.inverse_transform_point(&Point3::from(self.target_m));
        // Rest: arm hanging, slightly bent; reach: pointing at the target.
        let rest_dir = Vector3::new(0.05, 0.0, -1.0).normalize();
        let to_target = target_body - shoulder;
        let reach_dir = to_target.try_normalize(1e-9).unwrap_or(Vector3::x());
        let rest_len = 0.54;
        let reach_len = (to_target.norm() - WRIST_TO_TIP_M).clamp(0.1, UPPER_ARM_M + FOREARM_M - 1e-3);
        let dir = (rest_dir * (1.0 - k) + reach_dir * k).try_normalize(1e-9).unwrap_or(reach_dir);
        let len = rest_len * (1.0 - k) + reach_len * k;
        let wrist = shoulder + dir * len;
        // Two-link IK: elbow on the circle around the shoulder–wrist line, bent down.
        let a = (UPPER_ARM_M * UPPER_ARM_M - FOREARM_M * FOREARM_M + len * len) / (2.0 * len);
        let hgt = (UPPER_ARM_M * UPPER_ARM_M - a * a).max(0.0).sqrt();
        let down = Vector3::new(0.0, 0.0, -1.0);
        let perp = (down - dir * down.dot(&dir)).try_normalize(1e-9).unwrap_or(Vector3::x());
        let elbow = shoulder + dir * a + perp * hgt;
        f.joints[e.index()] = elbow;
        f.joints[w.index()] = wrist;
        f.joints[h.index()] = wrist + dir * WRIST_TO_HAND_M;
        f.joints[tip.index()] = wrist + dir * WRIST_TO_TIP_M;
        f.joints[thumb.index()] = wrist + dir * WRIST_TO_HAND_M + perp * 0.03;
        f.transformed(&world_from_body)
    }
}

/// Everything the joints of [`ReachMotion::skeleton_extended`] depend on,
/// compared bit for bit: two equal poses give the same joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReachPose {
    bits: [u64; 8],
    arm: Side,
}

impl ReachPose {
    /// The pose of `motion` with the arm at extension `k`.
    pub fn new(motion: &ReachMotion, k: f64) -> Self {
        let [x, y, z] = motion.spine_base_m;
        let [tx, ty, tz] = motion.target_m;
        Self { bits: [x, y, z, motion.facing_deg, tx, ty, tz, k].map(f64::to_bits), arm: motion.arm }
    }
}

/// A person walking at constant speed along a straight line, arms
/// hanging, facing the way they walk, then standing at the end.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WalkMotion {
    /// World position of the SpineBase joint at the start, m.
    pub from_m: [f64; 3],
    /// World position of the SpineBase joint at the end, m.
    pub to_m: [f64; 3],
    /// When the walk starts, s.
    pub start_s: f64,
    /// Walking speed, m/s.
    pub speed_m_s: f64,
}

impl WalkMotion {
    /// The true skeleton at `t`, world frame, every joint tracked.
    pub fn skeleton_at(&self, t: f64) -> SkeletonFrame {
        let from = Vector3::from(self.from_m);
        let path = Vector3::from(self.to_m) - from;
        let length = path.norm();
        let travelled = (self.speed_m_s * (t - self.start_s)).clamp(0.0, length);
        let dir = path.try_normalize(1e-9).unwrap_or(Vector3::x());
        let p = from + dir * travelled;
        let world_from_body = Isometry3::from_parts(
            Translation3::from(p),
            UnitQuaternion::from_euler_angles(0.0, 0.0, dir.y.atan2(dir.x)),
        );
        standing_body(t).transformed(&world_from_body)
    }
}

/// A synthetic recording of a reach: the true skeleton sampled at `rate_hz`
/// from 0 to `duration_s`, with Gaussian noise of `noise_m` on every
/// coordinate (seeded), all joints tracked, camera 0, world frame. The
/// bundled `reach-before.csv` was written by this function (see the test
/// that checks it).
pub fn reach_recording(
    reach: &ReachMotion,
    duration_s: f64,
    rate_hz: f64,
    noise_m: f64,
    seed: u64,
) -> Vec<SkeletonFrame> {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = (duration_s * rate_hz).floor() as usize;
    (0..=n)
        .map(|k| {
            let t = k as f64 / rate_hz;
            let mut f = reach.skeleton_at(t);
            f.joints = crate::sensor::Noisy::with_noise(&f.joints, noise_m, 0.0, &mut rng);
            f.time_s = (t * 1e4).round() / 1e4;
            f
        })
        .collect()
}

fn arm_joints(side: Side) -> (JointId, JointId, JointId, JointId, JointId, JointId) {
    use JointId as J;
    match side {
        Side::Left => (J::ShoulderLeft, J::ElbowLeft, J::WristLeft, J::HandLeft, J::HandTipLeft, J::ThumbLeft),
        Side::Right => (J::ShoulderRight, J::ElbowRight, J::WristRight, J::HandRight, J::HandTipRight, J::ThumbRight),
    }
}

/// A standing body in its own frame (SpineBase at the origin), arms hanging.
fn standing_body(t: f64) -> SkeletonFrame {
    use JointId as J;
    let mut f = SkeletonFrame::empty(t, 0);
    let mut put = |j: J, x: f64, y: f64, z: f64| {
        f.joints[j.index()] = Point3::new(x, y, z);
        f.states[j.index()] = TrackingState::Tracked;
    };
    put(J::SpineBase, 0.0, 0.0, 0.0);
    put(J::SpineMid, 0.0, 0.0, 0.25);
    put(J::SpineShoulder, 0.0, 0.0, 0.45);
    put(J::Neck, 0.0, 0.0, 0.52);
    put(J::Head, 0.02, 0.0, 0.68);
    for (sign, side) in [(1.0, Side::Left), (-1.0, Side::Right)] {
        let y = 0.19 * sign;
        let (s, e, w, h, tip, thumb) = arm_joints(side);
        put(s, 0.0, y, 0.42);
        put(e, 0.02, y, 0.12);
        put(w, 0.03, y, -0.14);
        put(h, 0.03, y, -0.22);
        put(tip, 0.03, y, -0.29);
        put(thumb, 0.06, y, -0.22);
        let (hip, knee, ankle, foot) = match side {
            Side::Left => (J::HipLeft, J::KneeLeft, J::AnkleLeft, J::FootLeft),
            Side::Right => (J::HipRight, J::KneeRight, J::AnkleRight, J::FootRight),
        };
        put(hip, 0.0, y * 0.5, -0.05);
        put(knee, 0.02, y * 0.5, -0.5);
        put(ankle, 0.0, y * 0.5, -0.92);
        put(foot, 0.1, y * 0.5, -0.98);
    }
    debug_assert!(f.states.iter().all(|s| *s == TrackingState::Tracked));
    debug_assert_eq!(f.joints.len(), JOINT_COUNT);
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reach() -> ReachMotion {
        ReachMotion {
            spine_base_m: [1.3, 0.0, 1.0],
            facing_deg: 180.0,
            arm: Side::Left,
            target_m: [0.75, -0.1, 1.1],
            start_s: 1.0,
            extend_s: 1.5,
            hold_s: 2.0,
            retract_s: 1.5,
        }
    }

    /// Equal poses give the same joints bit for bit at any time (what lets
    /// the cell's world keep the truth while the operator holds still), and
    /// every input of the joints is in the pose.
    #[test]
    fn equal_reach_poses_give_the_same_joints() {
        let r = reach();
        let joints_at = |m: &ReachMotion, t: f64| m.skeleton_at(t).joints.map(|p| p.coords.map(f64::to_bits));
        // Held (extension 1), at rest before the start and after the end (0).
        for (t1, t2) in [(2.6, 4.4), (0.1, 0.7), (7.0, 9.5)] {
            assert_eq!(ReachPose::new(&r, r.extension(t1)), ReachPose::new(&r, r.extension(t2)));
            assert_eq!(joints_at(&r, t1), joints_at(&r, t2), "{t1} {t2}");
        }
        // Extending: the pose and the joints change.
        assert_ne!(ReachPose::new(&r, r.extension(1.5)), ReachPose::new(&r, r.extension(1.6)));
        assert_ne!(joints_at(&r, 1.5), joints_at(&r, 1.6));
        // Each input of the joints is in the pose.
        let pose = ReachPose::new(&r, 1.0);
        let moved = [
            ReachMotion { spine_base_m: [1.3, 0.0, 1.0 + 1e-12], ..r },
            ReachMotion { facing_deg: 180.0 + 1e-12, ..r },
            ReachMotion { arm: Side::Right, ..r },
            ReachMotion { target_m: [0.75, -0.1 + 1e-12, 1.1], ..r },
        ];
        for m in &moved {
            assert_ne!(ReachPose::new(m, 1.0), pose, "{m:?}");
            assert_ne!(joints_at(m, 3.0), joints_at(&r, 3.0), "{m:?}");
        }
        assert_ne!(ReachPose::new(&r, 1.0 - 1e-12), pose);
        // A different timing with the same extension: the same pose.
        assert_eq!(ReachPose::new(&ReachMotion { start_s: 40.0, hold_s: 9.0, ..r }, 1.0), pose);
    }

    #[test]
    fn limb_lengths_hold_and_the_hand_reaches_the_target() {
        let r = reach();
        for k in 0..80 {
            let t = k as f64 * 0.1;
            let f = r.skeleton_at(t);
            let upper = (f.joint(JointId::ElbowLeft) - f.joint(JointId::ShoulderLeft)).norm();
            let fore = (f.joint(JointId::WristLeft) - f.joint(JointId::ElbowLeft)).norm();
            assert!((upper - UPPER_ARM_M).abs() < 1e-9, "{upper} at {t}");
            assert!((fore - FOREARM_M).abs() < 1e-9, "{fore} at {t}");
            assert!(f.joints.iter().all(|p| p.coords.iter().all(|v| v.is_finite())));
        }
        let extended = r.skeleton_at(3.0);
        let tip = extended.joint(JointId::HandTipLeft);
        assert!((tip - Point3::from(r.target_m)).norm() < 1e-9, "{tip}");
        let rest = r.skeleton_at(0.0);
        let back = r.skeleton_at(r.end_s() + 0.1);
        assert!((rest.joint(JointId::HandTipLeft) - back.joint(JointId::HandTipLeft)).norm() < 1e-12);
        // Facing −x, the left shoulder is on the −y side.
        assert!(rest.joint(JointId::ShoulderLeft).y < rest.joint(JointId::ShoulderRight).y);
    }

    /// The reach of the bundled recording `reach-before.csv`.
    fn recorded_reach() -> ReachMotion {
        ReachMotion {
            spine_base_m: [1.3, -0.05, 1.0],
            facing_deg: 180.0,
            arm: Side::Left,
            target_m: [0.62, -0.12, 1.22],
            start_s: 0.8,
            extend_s: 1.2,
            hold_s: 3.0,
            retract_s: 1.2,
        }
    }

    /// The bundled recording is exactly what the generator writes (set
    /// `RECELL_WRITE_RECORDING=1` to rewrite it after changing the reach).
    #[test]
    fn bundled_recording_is_reproducible() {
        let frames = reach_recording(&recorded_reach(), 32.0, 30.0, 0.01, 11);
        let text = recell_core::skeleton::write_csv(&frames);
        if std::env::var_os("RECELL_WRITE_RECORDING").is_some() {
            let path = concat!(env!("CARGO_MANIFEST_DIR"), "/src/arm/scenarios/reach-before.csv");
            std::fs::write(path, &text).unwrap();
        }
        let bundled = recell_core::skeleton::read_csv(super::super::scenario::RECORDINGS[0].1).unwrap();
        assert_eq!(bundled.len(), frames.len());
        for (a, b) in bundled.iter().zip(&frames) {
            assert!((a.time_s - b.time_s).abs() < 1e-9);
            for k in 0..JOINT_COUNT {
                assert!((a.joints[k] - b.joints[k]).norm() < 1e-4);
            }
        }
    }
}
