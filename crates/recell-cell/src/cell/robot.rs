//! The mobile manipulator's section: base, arm, marker camera, navigation
//! and the arm's task cycle.

use std::path::PathBuf;

use recell_arm::{ControllerParams, RepulsionParams};
use recell_sim::SensorSpec;
use serde::{Deserialize, Serialize};

use super::bundled;

/// The robot's marker camera.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// Intrinsics file (`bundled`: RealSense D435 colour, 1280×720).
    #[serde(default = "bundled")]
    pub model: String,
    /// Camera position in the base frame (as calibrated), m.
    pub position_m: [f64; 3],
    /// Looking forward along the base's x, tilted down by this angle, degrees.
    pub pitch_down_deg: f64,
    /// Simulated image: blur, pixels.
    #[serde(default = "default_blur")]
    pub blur_px: f64,
    /// Simulated image: noise, grey levels.
    #[serde(default = "default_noise")]
    pub noise: f64,
}

fn default_blur() -> f64 {
    0.7
}
fn default_noise() -> f64 {
    3.0
}

/// The base's navigation.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavSection {
    /// Heading gain K, 1/s.
    pub gain: f64,
    /// Acceleration of the speed profile, m/s².
    pub accel_m_s2: f64,
    /// Top speed, m/s.
    pub v_max_m_s: f64,
    /// Top yaw rate, rad/s.
    pub omega_max_rad_s: f64,
    /// Goal reached within, m.
    pub goal_tolerance_m: f64,
    /// Goal attractor σ (eq. 4.1).
    pub goal_sigma: f64,
    /// The operator's repulsor: β.
    pub operator_beta: f64,
    /// The operator's repulsor: field radius (30 % of the peak gradient), m.
    pub operator_field_radius_m: f64,
    /// SLAM pose sensor.
    pub pose_sensor: SensorSpec,
    /// A pose reading this far from where the base can have moved is a jump, m.
    pub pose_jump_m: f64,
    /// After a jump the base waits this long for the pose to settle, s.
    pub pose_jump_hold_s: f64,
}

/// The arm's part of a task.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmTaskSection {
    /// Home → above the target, s.
    pub approach_s: f64,
    /// Lift after the work, m.
    pub lift_m: f64,
    /// Lift duration, s.
    pub lift_s: f64,
    /// Back home, s.
    pub return_s: f64,
    /// Height above the target where the tool works, m.
    pub hover_m: f64,
    /// Arm control rate in the simulator, Hz.
    pub rate_hz: f64,
    /// A lift still short of its end this long after its time ends where
    /// the arm got to, and the arm returns from there, s (its end can be
    /// beyond reach when the base stands a little off its station).
    #[serde(default = "stall_s")]
    pub lift_stall_s: f64,
    /// An approach still short of its target this long after its time is
    /// abandoned: the arm returns home, the task is not done, and the robot
    /// localises again (after two such attempts a re-plan gives the task to
    /// the operator), s.
    #[serde(default = "stall_s")]
    pub approach_stall_s: f64,
}

fn stall_s() -> f64 {
    5.0
}

/// The mobile manipulator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// Base model (`tiago`).
    pub base: String,
    /// Arm (`fr3`, `ur5e`, `ur5`).
    pub arm: String,
    /// Joint locked to its value (1-based; 0 = none).
    #[serde(default)]
    pub lock_joint: usize,
    /// Value of the locked joint, rad.
    #[serde(default)]
    pub lock_value_rad: f64,
    /// Arm base in the base frame, m.
    pub arm_mount_m: [f64; 3],
    /// Start pose: world x, y (m), heading (degrees).
    pub start: [f64; 3],
    /// Sphere model file (default: the arm's bundled model).
    #[serde(default)]
    pub spheres: Option<PathBuf>,
    /// The marker camera.
    pub camera: CameraSection,
    /// Navigation.
    pub nav: NavSection,
    /// The arm's task cycle.
    pub task: ArmTaskSection,
    /// The arm's control law (repulsion and gains).
    #[serde(default = "cell_controller")]
    pub control: ControllerParams,
}

fn cell_controller() -> ControllerParams {
    ControllerParams {
        repulsion: RepulsionParams { v_max_m_s: 0.5, rho_m: 0.33, alpha: 6.0 },
        ..ControllerParams::default()
    }
}
