//! The base pose from the drivers that publish it (`[ros] pose`), and the
//! staleness rule for a pose that is published only when it changes.
//!
//! - `recell`: `geometry_msgs/PoseWithCovarianceStamped` on `/robot_pose`
//!   at a steady rate; a pose older than `max_input_age_s` stops the robot.
//! - `amcl` (Nav2's `nav2_amcl`): the same type on `/amcl_pose`, reliable
//!   and transient local, published only when the filter updates: after
//!   the base has moved `update_min_d` (0.25 m) or turned `update_min_a`
//!   (0.2 rad), never while it stands. [`StandingRule`] decides how old
//!   such a pose is.
//! - `tf`: `tf2_msgs/TFMessage` on `/tf` and `/tf_static`, the chain of
//!   `pose_frames` (`map` → `odom` → `base_link`) composed from the latest
//!   transform of each link ([`TfChain`]). The last link (`odom` →
//!   `base_link`, odometry at a high rate) carries the motion, and the pose
//!   is as old as its transform; the others (AMCL's `map` → `odom`, which
//!   it re-sends with every scan and post-dates by `transform_tolerance`,
//!   or a static link) may be of any age: they hold the slow correction of
//!   the odometry's drift, not the motion.

use std::time::Instant;

use nalgebra::{Isometry3, Quaternion as NaQuaternion, Translation3, UnitQuaternion};
use recell_nav::Pose2;

use crate::msg::{TFMessage, Time, Transform};

/// A frame name as tf2 compares them: without a leading slash.
fn frame(name: &str) -> &str {
    name.strip_prefix('/').unwrap_or(name)
}

/// `parent_from_child` of a `geometry_msgs/Transform`, or None when it is
/// not finite or its rotation is not a unit quaternion (within 1 %).
pub fn isometry(t: &Transform) -> Option<Isometry3<f64>> {
    let (v, q) = (&t.translation, &t.rotation);
    if ![v.x, v.y, v.z, q.x, q.y, q.z, q.w].iter().all(|x| x.is_finite()) {
        return None;
    }
    let raw = NaQuaternion::new(q.w, q.x, q.y, q.z);
    if (raw.norm() - 1.0).abs() > 0.01 {
        return None;
    }
    Some(Isometry3::from_parts(Translation3::new(v.x, v.y, v.z), UnitQuaternion::from_quaternion(raw)))
}

/// The planar pose (x, y, heading) of `world_from_base`.
pub fn planar(world_from_base: &Isometry3<f64>) -> Pose2 {
    let t = world_from_base.translation.vector;
    let x_axis = world_from_base.rotation * nalgebra::Vector3::x();
    Pose2::new(t.x, t.y, x_axis.y.atan2(x_axis.x))
}

/// The latest transform of one link of the chain.
#[derive(Debug, Clone, Copy)]
struct Link {
    parent_from_child: Isometry3<f64>,
    /// The transform's header stamp.
    stamp: Time,
    /// When it arrived.
    received: Instant,
}

/// The base pose composed from the chain's links, with the time of the
/// last link's transform.
#[derive(Debug, Clone, Copy)]
pub struct ChainPose {
    /// `world_from_base`: the first frame from the last.
    pub world_from_base: Isometry3<f64>,
    /// The last link's header stamp.
    pub stamp: Time,
    /// When the last link's transform arrived.
    pub received: Instant,
}

/// The chain of frames from the world to the base, kept from `/tf` and
/// `/tf_static` (only the chain's links; every other transform is ignored).
#[derive(Debug, Clone)]
pub struct TfChain {
    frames: Vec<String>,
    /// `links[i]`: `frames[i]` from `frames[i + 1]`.
    links: Vec<Option<Link>>,
}

impl TfChain {
    /// The chain through `frames`, world first, base last: at least two
    /// frames, none empty, none twice.
    pub fn new(frames: &[String]) -> Result<Self, String> {
        if frames.len() < 2 {
            return Err(format!("needs at least two frames (world … base), has {frames:?}"));
        }
        let names: Vec<String> = frames.iter().map(|f| frame(f).to_string()).collect();
        for (i, f) in names.iter().enumerate() {
            if f.is_empty() {
                return Err(format!("frame {} is empty", i + 1));
            }
            if names[..i].contains(f) {
                return Err(format!("frame '{f}' is listed twice"));
            }
        }
        Ok(Self { links: vec![None; names.len() - 1], frames: names })
    }

    /// The chain's frames, world first.
    pub fn frames(&self) -> &[String] {
        &self.frames
    }

    /// Takes the chain's links from a `/tf` (`is_static` false) or
    /// `/tf_static` message that arrived at `received`. A static transform
    /// never sets the last link (the motion must come from `/tf`). Returns
    /// how many links it set, or why a link of the chain was refused (not
    /// finite, not a rotation); the other links of the message are kept.
    pub fn take(&mut self, message: &TFMessage, is_static: bool, received: Instant) -> Result<usize, String> {
        let mut set = 0;
        let mut refused = None;
        let last = self.links.len() - 1;
        for t in &message.transforms {
            let (parent, child) = (frame(&t.header.frame_id), frame(&t.child_frame_id));
            let Some(i) = (0..self.links.len()).find(|&i| self.frames[i] == parent && self.frames[i + 1] == child)
            else {
                continue;
            };
            if is_static && i == last {
                refused = Some(format!("'{parent}' → '{child}' carries the motion and may not be static"));
                continue;
            }
            match isometry(&t.transform) {
                Some(parent_from_child) => {
                    self.links[i] = Some(Link { parent_from_child, stamp: t.header.stamp, received });
                    set += 1;
                }
                None => refused = Some(format!("'{parent}' → '{child}' is not finite or not a rotation")),
            }
        }
        match refused {
            Some(why) => Err(why),
            None => Ok(set),
        }
    }

    /// The frames whose link has not arrived yet, as `parent → child`.
    pub fn missing(&self) -> Vec<String> {
        (0..self.links.len())
            .filter(|&i| self.links[i].is_none())
            .map(|i| format!("{} → {}", self.frames[i], self.frames[i + 1]))
            .collect()
    }

    /// The composed pose, once every link has arrived.
    pub fn pose(&self) -> Option<ChainPose> {
        let mut world_from_base = Isometry3::identity();
        for link in &self.links {
            world_from_base *= link.as_ref()?.parent_from_child;
        }
        let last = self.links.last()?.as_ref()?;
        Some(ChainPose { world_from_base, stamp: last.stamp, received: last.received })
    }
}

/// The staleness rule for a base pose published only when it changes
/// (AMCL): a pose counts as taken at the last moment the base is known to
/// have stood where it was measured.
///
/// - While no non-zero base command has been sent since the pose's time,
///   the base has not been moved by recell since it was measured: the pose
///   is as good as new, and counts as taken now. A standing base (the arm
///   at work, the base waiting for its zone) is not stopped by AMCL's
///   silence.
/// - From the first non-zero base command after the pose's time, the pose
///   counts as taken at that command: the base may move on it for
///   `max_input_age_s` at most, as on any pose, and then stops until a
///   newer pose arrives. So a base can never move on an old pose for longer
///   than on a fresh one.
///
/// The driver calls [`StandingRule::pose_time`] for the pose it hands the
/// runtime and [`StandingRule::commanded`] with each base command it sends.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StandingRule {
    /// The time of the pose the rule is following.
    pose_t_s: Option<f64>,
    /// The first non-zero base command at or after it.
    moved_at_s: Option<f64>,
}

impl StandingRule {
    /// Records the base command sent at `t_s`.
    pub fn commanded(&mut self, t_s: f64, v_m_s: f64, omega_rad_s: f64) {
        let moving = v_m_s != 0.0 || omega_rad_s != 0.0;
        if moving && self.moved_at_s.is_none() && self.pose_t_s.is_some_and(|p| t_s >= p) {
            self.moved_at_s = Some(t_s);
        }
    }

    /// The time the runtime's staleness rule is to read for a pose taken
    /// at `pose_t_s`, at `now_s` (see the type's documentation).
    pub fn pose_time(&mut self, pose_t_s: f64, now_s: f64) -> f64 {
        if self.pose_t_s != Some(pose_t_s) {
            self.pose_t_s = Some(pose_t_s);
            self.moved_at_s = None;
        }
        match self.moved_at_s {
            None => now_s.max(pose_t_s),
            Some(moved) => moved.max(pose_t_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Header, Quaternion, TransformStamped, Vector3};
    use nalgebra::Vector3 as V3;

    fn tf(parent: &str, child: &str, x: f64, y: f64, yaw: f64, sec: i32) -> TransformStamped {
        TransformStamped {
            header: Header { stamp: Time { sec, nanosec: 0 }, frame_id: parent.into() },
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 { x, y, z: 0.0 },
                rotation: Quaternion { x: 0.0, y: 0.0, z: (yaw / 2.0).sin(), w: (yaw / 2.0).cos() },
            },
        }
    }

    fn frames(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn the_chain_composes_map_odom_and_base() {
        let mut chain = TfChain::new(&frames(&["map", "odom", "base_link"])).unwrap();
        let t0 = Instant::now();
        // Only odometry so far: no pose.
        let odom =
            TFMessage { transforms: vec![tf("odom", "base_link", 1.0, 0.0, 0.0, 5), tf("a", "b", 9.0, 9.0, 0.0, 5)] };
        assert_eq!(chain.take(&odom, false, t0), Ok(1));
        assert!(chain.pose().is_none());
        assert_eq!(chain.missing(), ["map → odom"]);
        // AMCL's correction: the odom frame 2 m along x of the map, turned 90°.
        let correction = TFMessage { transforms: vec![tf("/map", "odom", 2.0, 0.0, std::f64::consts::FRAC_PI_2, 1)] };
        assert_eq!(chain.take(&correction, false, t0), Ok(1));
        let pose = chain.pose().unwrap();
        let p = planar(&pose.world_from_base);
        assert!((p.position.x - 2.0).abs() < 1e-12 && (p.position.y - 1.0).abs() < 1e-12, "{p:?}");
        assert!((p.heading_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // The pose is as old as the odometry, not the correction.
        assert_eq!(pose.stamp.sec, 5);
        // The base's motion comes from odometry: a newer odom → base_link moves the pose.
        let later = t0 + std::time::Duration::from_millis(20);
        chain.take(&TFMessage { transforms: vec![tf("odom", "base_link", 1.5, 0.0, 0.0, 6)] }, false, later).unwrap();
        let pose = chain.pose().unwrap();
        assert!((planar(&pose.world_from_base).position.y - 1.5).abs() < 1e-12);
        assert_eq!((pose.stamp.sec, pose.received), (6, later));
        assert!((pose.world_from_base.translation.vector - V3::new(2.0, 1.5, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn a_static_link_is_kept_but_never_carries_the_motion() {
        let mut chain = TfChain::new(&frames(&["map", "odom", "base_footprint"])).unwrap();
        let t0 = Instant::now();
        let fixed = TFMessage { transforms: vec![tf("map", "odom", 0.5, 0.0, 0.0, 0)] };
        assert_eq!(chain.take(&fixed, true, t0), Ok(1));
        let static_base = TFMessage { transforms: vec![tf("odom", "base_footprint", 0.5, 0.0, 0.0, 0)] };
        let e = chain.take(&static_base, true, t0).unwrap_err();
        assert!(e.contains("may not be static"), "{e}");
        assert!(chain.pose().is_none());
    }

    #[test]
    fn bad_chains_and_bad_transforms_are_refused() {
        assert!(TfChain::new(&frames(&["map"])).unwrap_err().contains("two frames"));
        assert!(TfChain::new(&frames(&["map", "odom", "/map"])).unwrap_err().contains("twice"));
        assert!(TfChain::new(&frames(&["map", ""])).unwrap_err().contains("empty"));
        let mut chain = TfChain::new(&frames(&["odom", "base_link"])).unwrap();
        let mut bad = tf("odom", "base_link", f64::NAN, 0.0, 0.0, 1);
        let e = chain.take(&TFMessage { transforms: vec![bad.clone()] }, false, Instant::now()).unwrap_err();
        assert!(e.contains("not finite"), "{e}");
        bad.transform.translation.x = 0.0;
        bad.transform.rotation = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 2.0 };
        assert!(chain.take(&TFMessage { transforms: vec![bad] }, false, Instant::now()).is_err());
        assert!(chain.pose().is_none());
    }

    /// The runtime's rule on the time the driver hands it.
    fn fresh(pose_time_s: f64, now_s: f64, max_age_s: f64) -> bool {
        now_s - pose_time_s <= max_age_s
    }

    #[test]
    fn a_standing_base_keeps_an_old_amcl_pose() {
        let max_age = 0.2;
        let mut rule = StandingRule::default();
        // AMCL's last update at 1 s; the base stands (zero commands) for a minute.
        let mut t = 1.0;
        while t < 60.0 {
            let pose_t = rule.pose_time(1.0, t);
            assert!(fresh(pose_t, t, max_age), "stale at {t}");
            rule.commanded(t, 0.0, 0.0);
            t += 0.01;
        }
    }

    #[test]
    fn a_moving_base_on_an_old_pose_stops() {
        let max_age = 0.2;
        let mut rule = StandingRule::default();
        // The base stood since AMCL's update at 1 s, and starts moving at 30 s.
        assert!(fresh(rule.pose_time(1.0, 30.0), 30.0, max_age));
        rule.commanded(30.0, 0.3, 0.0);
        let mut t = 30.01;
        let mut moved_until = 30.0;
        while t < 31.0 {
            if fresh(rule.pose_time(1.0, t), t, max_age) {
                moved_until = t;
            }
            // Commands keep asking to move; the runtime holds once stale.
            rule.commanded(t, 0.3, 0.1);
            t += 0.01;
        }
        // It moved on that pose for the age limit at most, as on a fresh one.
        assert!(moved_until <= 30.0 + max_age + 1e-9, "moved until {moved_until}");
        assert!(moved_until >= 30.0 + max_age - 0.02);
        // Stopping does not make the old pose good again: the base moved since.
        rule.commanded(31.0, 0.0, 0.0);
        assert!(!fresh(rule.pose_time(1.0, 40.0), 40.0, max_age));
        // A new pose from AMCL (after the motion) is fresh, and holds while the base stands.
        assert!(fresh(rule.pose_time(31.5, 31.6), 31.6, max_age));
        assert!(fresh(rule.pose_time(31.5, 45.0), 45.0, max_age));
    }

    #[test]
    fn a_command_before_the_pose_does_not_age_it() {
        let mut rule = StandingRule::default();
        rule.pose_time(1.0, 1.0);
        rule.commanded(1.0, 0.2, 0.0);
        // A pose measured after that command starts afresh.
        assert_eq!(rule.pose_time(2.0, 9.0), 9.0);
        rule.commanded(9.5, 0.0, 0.5);
        assert_eq!(rule.pose_time(2.0, 20.0), 9.5);
    }
}
