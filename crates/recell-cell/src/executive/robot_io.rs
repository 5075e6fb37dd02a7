//! What the robot agent sees and what it commands, each tick.

use recell_arm::Verdict;
use recell_core::planar::PlanarTwist;
use recell_core::skeleton::OperatorCapsules;
use recell_kin::MAX_DOF;
use recell_nav::Pose2;

/// What the robot knows this tick.
#[derive(Debug, Clone, Copy)]
pub struct Perception<'a> {
    /// Now, s.
    pub now_s: f64,
    /// The newest base pose estimate (None when stale or missing).
    pub base_pose: Option<Pose2>,
    /// Arm joint positions (free joints), rad (None when stale or missing).
    pub q: Option<&'a [f64]>,
    /// The operator as sensed (capsules with the time of their skeleton).
    pub operator: &'a OperatorCapsules,
    /// The zone the operator is looking at, when a gaze source is configured.
    pub gazed_zone: Option<usize>,
}

/// The robot's commands this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotCommand {
    /// Base velocity.
    pub base: PlanarTwist,
    /// Arm joint velocities (first `dof`), rad/s.
    pub arm_qdot: [f64; MAX_DOF],
    /// Free arm joints.
    pub dof: usize,
    /// The arm or base supervisor's verdict this tick.
    pub verdict: Verdict,
    /// Protective separation distance of the last decision, m (0 when none).
    pub protective_distance_m: f64,
    /// Largest repulsion ratio of the arm (0..1).
    pub repulsion_ratio: f64,
}
