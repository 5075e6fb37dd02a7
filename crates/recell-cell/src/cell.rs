//! The cell file (TOML): the workbench and the battery on it, the zones with
//! the stations where the base parks and the spots where the operator stands,
//! the table markers, the robot (base, arm, camera, spheres), the operator,
//! the skeleton cameras, the safety settings, the optional gaze cue, the
//! simulation and the ROS 2 settings.
//!
//! Frames: `world` is the floor frame of the cell (z up, origin under the
//! table centre); the *pack* frame is the battery's (the planner's zone
//! coordinates, x along the pack from its front edge, y across, z up from the
//! tray floor), with axes parallel to the world's and its origin at
//! `workbench.pack_origin_in_world_m`. The marker map's *battery* frame is the pack
//! frame.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use recell_arm::{ControllerParams, RepulsionParams, SupervisorParams};
use recell_core::skeleton::{BodyProfile, FusionParams};
use recell_nav::Pose2;
use recell_plan::{CellSpec, Instance, TaskSpec};
use recell_sim::SensorSpec;
use recell_sim::camera::SyntheticCamera;
use recell_vision::CameraModel;
use recell_vision::map::MarkerMap;
use recell_vision::render::RenderOptions;
use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use crate::ros_profiles::{CameraTransport, PoseDriver, SkeletonDriver};

/// The bundled Chevrolet Bolt 2017 cell.
pub const BUNDLED_CELL: &str = include_str!("../data/bolt_cell.toml");
/// The bundled cell's marker map: the Bolt pack's markers and objects.
pub const BUNDLED_MARKERS: &str = include_str!("../data/bolt_table_markers.toml");
const BUNDLED_CAMERA: &str = recell_vision::bundled::REALSENSE_D435_1280X720_TOML;
const BUNDLED_PLAN_CELL: &str = recell_plan::bundled::BOLT_CELL_TOML;

/// Why a cell file could not be used.
#[derive(Debug, Error)]
pub enum CellError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML does not match the cell schema (toml's message names the key and line).
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// What is wrong, with the line.
        message: String,
    },
    /// A field has an impossible value.
    #[error("{file}: {field}: {message}")]
    Field {
        /// The file.
        file: String,
        /// The field's path, e.g. `zone[3].robot_station`.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// Where the plan comes from.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanSection {
    /// Task table (`bundled` or a path to .csv/.xlsx/.toml).
    #[serde(default = "bundled")]
    pub tasks: String,
    /// The planner's cell (zones in the pack frame, agents): `bundled` or a path.
    #[serde(default = "bundled")]
    pub cell: String,
    /// Seed of the optimiser.
    #[serde(default = "one")]
    pub seed: u64,
    /// Annealing iterations per chain.
    #[serde(default = "default_iterations")]
    pub iterations: u64,
    /// Annealing chains.
    #[serde(default = "default_chains")]
    pub chains: usize,
}

fn bundled() -> String {
    "bundled".into()
}
fn one() -> u64 {
    1
}
fn default_iterations() -> u64 {
    60_000
}
fn default_chains() -> usize {
    2
}

/// The workbench and where the pack sits on it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkbenchSection {
    /// Table centre in the world, m.
    pub center_m: [f64; 2],
    /// Table top length (x) and width (y), m.
    pub size_m: [f64; 2],
    /// Table top height, m.
    pub height_m: f64,
    /// The base's table field (eq. 5.20): rectangle size, m.
    pub field_size_m: [f64; 2],
    /// Sigmoid steepness γ_t, 1/m.
    pub field_gamma: f64,
    /// Field gain K_t.
    pub field_k: f64,
    /// Origin of the pack frame in the world, m (pack axes = world axes).
    pub pack_origin_in_world_m: [f64; 3],
}

/// One zone of the plan, placed in the cell.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZoneSection {
    /// The planner's zone id.
    pub id: String,
    /// Where the base parks to work on this zone: world x, y (m), heading (degrees).
    #[serde(default)]
    pub robot_station: Option<[f64; 3]>,
    /// The point the arm works on (bolt, connector), pack frame, m.
    #[serde(default)]
    pub robot_target_m: Option<[f64; 3]>,
    /// Where the operator stands to work on this zone: world x, y, m.
    #[serde(default)]
    pub operator_spot: Option<[f64; 2]>,
    /// The point the operator's hand reaches for, pack frame, m.
    #[serde(default)]
    pub operator_target_m: Option<[f64; 3]>,
}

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

/// The operator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorSection {
    /// Start position (world), m.
    pub start: [f64; 2],
    /// Walking speed, m/s.
    pub walk_speed_m_s: f64,
    /// Where the operator changes tools (world), m; none: in place.
    #[serde(default)]
    pub tool_board: Option<[f64; 2]>,
    /// Waypoints the operator walks through between spots on different sides (world), m.
    #[serde(default)]
    pub corners: Vec<[f64; 2]>,
    /// One reach (out, hold, back) every this long while working, s.
    pub reach_period_s: f64,
    /// Capsule radii.
    #[serde(default)]
    pub body: BodyProfile,
}

/// A skeleton camera (Kinect class) watching the cell.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinectSection {
    /// Position in the world, m.
    pub position_m: [f64; 3],
    /// Roll, pitch, yaw in the world, degrees.
    #[serde(default)]
    pub rpy_deg: [f64; 3],
    /// Rate, latency, noise, dropout.
    pub sensor: SensorSpec,
}

impl KinectSection {
    /// `world_from_camera`.
    pub fn world_from_camera(&self) -> Isometry3<f64> {
        iso(self.position_m, self.rpy_deg.map(f64::to_radians))
    }
}

/// Safety settings.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetySection {
    /// The SSM supervisor (arm and base).
    #[serde(default)]
    pub supervisor: SupervisorParams,
    /// Multi-camera skeleton fusion.
    #[serde(default)]
    pub fusion: FusionParams,
    /// The task clock slows down while the arm is repelled (so the arm resumes where it left).
    #[serde(default = "yes")]
    pub pause_task_when_repelled: bool,
}

fn yes() -> bool {
    true
}

impl Default for SafetySection {
    fn default() -> Self {
        Self {
            supervisor: SupervisorParams::default(),
            fusion: FusionParams::default(),
            pause_task_when_repelled: true,
        }
    }
}

/// The gaze cue (section 4.1.1's aim): where the operator looks tells where
/// the operator will work next.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GazeSection {
    /// Use the cue.
    pub enabled: bool,
    /// The operator looks at the next zone this long before walking there, s.
    pub lead_s: f64,
    /// Probability that the gazed zone is read correctly (else a random zone).
    pub accuracy: f64,
    /// Robot tasks ahead in the plan the executive may choose from.
    pub lookahead: usize,
    /// Zones closer than this to the gazed zone are avoided, m.
    pub avoid_radius_m: f64,
}

/// Simulation settings.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// Seed of noise and dropouts.
    #[serde(default)]
    pub seed: u64,
    /// Stop after this much simulated time, s.
    #[serde(default = "default_max_time")]
    pub max_time_s: f64,
    /// Trace and recording interval, s.
    #[serde(default = "default_record")]
    pub record_every_s: f64,
    /// The base pose estimate's bias (drawn anew for every drive), m.
    #[serde(default = "default_bias_m")]
    pub slam_bias_std_m: f64,
    /// Its heading bias, rad.
    #[serde(default = "default_bias_rad")]
    pub slam_bias_std_rad: f64,
}

fn default_bias_m() -> f64 {
    0.03
}
fn default_bias_rad() -> f64 {
    0.017
}

fn default_max_time() -> f64 {
    3.0 * 3600.0
}
fn default_record() -> f64 {
    0.5
}

impl Default for SimSection {
    fn default() -> Self {
        Self {
            seed: 0,
            max_time_s: default_max_time(),
            record_every_s: default_record(),
            slam_bias_std_m: default_bias_m(),
            slam_bias_std_rad: default_bias_rad(),
        }
    }
}

/// ROS 2 settings of `recell ros`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosSection {
    /// Interfaces DDS binds to (loopback unless named here), by address:
    /// every DDS socket hears only datagrams arriving on these.
    #[serde(default = "loopback")]
    pub interfaces: Vec<String>,
    /// Hosts heard off loopback, by IPv4 address (empty: any host on
    /// `interfaces`). A source-address check: it stops other hosts and
    /// misconfigured nodes, not a host that forges its source address.
    #[serde(default)]
    pub peers: Vec<String>,
    /// The interface profile of the arm's driver.
    #[serde(default)]
    pub arm: ArmDriver,
    /// The arm driver's velocity controller, commanded on
    /// `/<arm_controller>/commands` (empty: the profile's:
    /// `forward_velocity_controller` for `ur` and `franka`,
    /// `arm_velocity_controller` for `recell`).
    #[serde(default)]
    pub arm_controller: String,
    /// Prefix of the driver's joint names (`ur_robot_driver`'s `tf_prefix`,
    /// franka's arm prefix); empty: none.
    #[serde(default)]
    pub joint_prefix: String,
    /// The interface profile of the mobile base's velocity command.
    #[serde(default)]
    pub base: BaseDriver,
    /// The base's frame, in the header of stamped velocity commands.
    #[serde(default = "default_base_frame")]
    pub base_frame: String,
    /// Topic overrides (empty: the profile's): the arm's joint states in.
    #[serde(default)]
    pub joint_states_topic: String,
    /// Topic override: the arm's velocity command out.
    #[serde(default)]
    pub arm_command_topic: String,
    /// Topic override: the base's velocity command out.
    #[serde(default)]
    pub cmd_vel_topic: String,
    /// Where the base pose comes from.
    #[serde(default)]
    pub pose: PoseDriver,
    /// Topic override: the base pose in (`recell` and `amcl`).
    #[serde(default)]
    pub pose_topic: String,
    /// The frames from the world (the map) to the base, for `pose = "tf"`
    /// (`["map", "odom", "base_link"]`); with `amcl`, the first names the
    /// frame the pose must be in.
    #[serde(default = "crate::ros_profiles::default_pose_frames")]
    pub pose_frames: Vec<String>,
    /// Where the operator's skeleton comes from.
    #[serde(default)]
    pub skeleton: SkeletonDriver,
    /// Topic override: the skeleton in (`/skeleton` or `/body_tracking_data`).
    #[serde(default)]
    pub skeleton_topic: String,
    /// For `skeleton = "azure-kinect"`: the frame of each of the cell's
    /// Kinects as the body tracker names it (the i-th frame is the i-th
    /// `[[kinect]]`'s pose; with the driver's `tf_prefix`).
    #[serde(default = "crate::ros_profiles::default_body_frames")]
    pub body_frames: Vec<String>,
    /// DDS domain.
    #[serde(default)]
    pub domain_id: u16,
    /// Control rate, Hz.
    #[serde(default = "default_ros_rate")]
    pub rate_hz: f64,
    /// Inputs older than this stop the robot, s.
    #[serde(default = "default_ros_age")]
    pub max_input_age_s: f64,
    /// The marker camera's images (`sensor_msgs/Image`, at the camera
    /// model's size); the arm localises on the pack from the markers in the
    /// first image that arrives after it asked. Empty: no camera on the
    /// wire, the arm localises from the base pose and `world_from_pack`.
    #[serde(default = "default_camera_topic")]
    pub camera_topic: String,
    /// Camera images older than this are not used, s.
    #[serde(default = "default_image_age")]
    pub max_image_age_s: f64,
    /// How the camera's images travel: `raw` (`sensor_msgs/Image`) or
    /// `compressed` (`sensor_msgs/CompressedImage` on `<camera_topic>/compressed`).
    #[serde(default)]
    pub camera_transport: CameraTransport,
    /// The camera's `sensor_msgs/CameraInfo` (empty: none): its intrinsics
    /// become the camera model, when the cell gives none of its own
    /// (`robot.camera.model = "bundled"`).
    #[serde(default)]
    pub camera_info_topic: String,
    /// The operator interface (a tablet or button box): the task the
    /// operator should do now goes out on `operator_task_topic` as
    /// `"<id>: <description>"`, and the operator reports it done on
    /// `operator_done_topic` with its id (`std_msgs/String` both). Empty
    /// `operator_done_topic`: no interface, the operator's tasks count as
    /// done at their planned times.
    #[serde(default = "default_operator_task_topic")]
    pub operator_task_topic: String,
    /// See `operator_task_topic`.
    #[serde(default = "default_operator_done_topic")]
    pub operator_done_topic: String,
    /// An operator interface with a start button: the operator reports each
    /// task started here (its id) and it starts only then, if it may.
    /// Empty: a task starts as soon as it may.
    #[serde(default)]
    pub operator_start_topic: String,
    /// The operator's next task goes out here as its id, followed by
    /// ` ready` when it may start (empty: not sent).
    #[serde(default)]
    pub operator_next_topic: String,
    /// A marker camera that takes an image when asked: the request goes
    /// out here (`std_msgs/String`). Empty: the camera streams.
    #[serde(default)]
    pub camera_trigger_topic: String,
    /// Follow a simulator's clock (`rosgraph_msgs/Clock` on `/clock`, as
    /// `use_sim_time` does in ROS): one tick per clock value, message
    /// stamps as the inputs' times, each finished tick acknowledged on
    /// `/recell/tick` for a simulator in lockstep.
    #[serde(default)]
    pub use_sim_time: bool,
}

fn loopback() -> Vec<String> {
    vec!["127.0.0.1".into()]
}
fn default_base_frame() -> String {
    "base_link".into()
}

/// Which driver runs the arm, and so which topics, types and joint names
/// recell speaks to it (`[ros] arm`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ArmDriver {
    /// recell's own names: the arm's joints in chain order, positionally.
    #[default]
    Recell,
    /// Universal Robots' `ur_robot_driver` (ros2_control): joints by name,
    /// and its robot and safety modes must say running and normal.
    Ur,
    /// Franka's `franka_ros2` (ros2_control) with a joint-group velocity
    /// controller: joints by name.
    Franka,
}

/// How the mobile base takes velocity commands (`[ros] base`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BaseDriver {
    /// `geometry_msgs/Twist` on `/cmd_vel` (Nav2 up to Iron, most bases).
    #[default]
    Twist,
    /// `geometry_msgs/TwistStamped` on `/cmd_vel`, as Nav2 on Jazzy sends it.
    #[serde(rename = "nav2-jazzy")]
    Nav2Jazzy,
}
fn default_ros_rate() -> f64 {
    100.0
}
fn default_ros_age() -> f64 {
    0.2
}
fn default_camera_topic() -> String {
    "/camera/color/image_raw".into()
}
fn default_image_age() -> f64 {
    0.5
}
fn default_operator_task_topic() -> String {
    "/cell/operator_task".into()
}
fn default_operator_done_topic() -> String {
    "/cell/operator_done".into()
}

impl Default for RosSection {
    fn default() -> Self {
        Self {
            interfaces: loopback(),
            peers: Vec::new(),
            arm: ArmDriver::default(),
            arm_controller: String::new(),
            joint_prefix: String::new(),
            base: BaseDriver::default(),
            base_frame: default_base_frame(),
            joint_states_topic: String::new(),
            arm_command_topic: String::new(),
            cmd_vel_topic: String::new(),
            pose: PoseDriver::default(),
            pose_topic: String::new(),
            pose_frames: crate::ros_profiles::default_pose_frames(),
            skeleton: SkeletonDriver::default(),
            skeleton_topic: String::new(),
            body_frames: crate::ros_profiles::default_body_frames(),
            domain_id: 0,
            rate_hz: default_ros_rate(),
            max_input_age_s: default_ros_age(),
            camera_topic: default_camera_topic(),
            max_image_age_s: default_image_age(),
            camera_transport: CameraTransport::default(),
            camera_info_topic: String::new(),
            operator_task_topic: default_operator_task_topic(),
            operator_done_topic: default_operator_done_topic(),
            operator_start_topic: String::new(),
            operator_next_topic: String::new(),
            camera_trigger_topic: String::new(),
            use_sim_time: false,
        }
    }
}

/// The cell file as written.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellFile {
    /// Name of the cell.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The plan.
    #[serde(default = "default_plan")]
    pub plan: PlanSection,
    /// The workbench.
    pub workbench: WorkbenchSection,
    /// Zones placed in the cell.
    #[serde(rename = "zone")]
    pub zones: Vec<ZoneSection>,
    /// The table's marker map (`bundled` or a path), in the pack frame.
    #[serde(default = "bundled")]
    pub markers: String,
    /// The robot.
    pub robot: RobotSection,
    /// The operator.
    pub operator: OperatorSection,
    /// Skeleton cameras.
    #[serde(rename = "kinect")]
    pub kinects: Vec<KinectSection>,
    /// Safety.
    #[serde(default)]
    pub safety: SafetySection,
    /// Optional gaze cue.
    #[serde(default)]
    pub gaze: Option<GazeSection>,
    /// Simulation.
    #[serde(default)]
    pub sim: SimSection,
    /// ROS 2.
    #[serde(default)]
    pub ros: RosSection,
    /// Re-planning while the cell runs.
    #[serde(default)]
    pub replan: ReplanSection,
}

/// Re-planning while the cell runs: when execution drifts from the plan
/// (the operator's pace, a robot task that fails, markers lost for good),
/// the remaining tasks are planned again from the cell's current state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplanSection {
    /// Re-plan at all (only with an operator interface: without one the
    /// operator's progress is not observed).
    pub enabled: bool,
    /// The operator's pace (executed over planned duration, mean over the
    /// finished tasks) may differ from the one planned by this fraction.
    pub pace_margin: f64,
    /// Operator tasks finished before the pace is judged.
    pub min_observed_tasks: usize,
    /// Failed localisation attempts after which a zone's markers count as
    /// lost for good and the task goes to the operator.
    pub localisation_attempts: u32,
    /// Shortest time between two requests, s.
    pub min_interval_s: f64,
    /// Random list schedules that start the optimiser.
    pub initial_runs: u64,
    /// Optimiser iterations (a fixed budget, so the plan is the same on every machine).
    pub iterations: u64,
    /// The optimiser's seed.
    pub seed: u64,
}

impl Default for ReplanSection {
    fn default() -> Self {
        Self {
            enabled: true,
            pace_margin: 0.15,
            min_observed_tasks: 2,
            localisation_attempts: 20,
            min_interval_s: 30.0,
            initial_runs: 200,
            iterations: 20_000,
            seed: 7,
        }
    }
}

fn default_plan() -> PlanSection {
    PlanSection {
        tasks: bundled(),
        cell: bundled(),
        seed: 1,
        iterations: default_iterations(),
        chains: default_chains(),
    }
}

/// A zone resolved: planner index and world geometry.
#[derive(Debug, Clone)]
pub struct CellZone {
    /// The planner's id.
    pub id: String,
    /// Index in the plan instance's zones.
    pub plan_index: usize,
    /// Base parking pose (world).
    pub robot_station: Option<Pose2>,
    /// Arm target (pack frame).
    pub robot_target_in_pack: Option<Point3<f64>>,
    /// Operator spot (world).
    pub operator_spot: Option<Point2<f64>>,
    /// Operator hand target (pack frame).
    pub operator_target_in_pack: Option<Point3<f64>>,
}

/// A loaded, checked cell: the file, the planning instance, the marker map
/// and the camera model.
#[derive(Debug, Clone)]
pub struct Cell {
    /// The file as given (after defaults).
    pub file: CellFile,
    /// Where it came from.
    pub source: String,
    /// The planning problem.
    pub instance: Instance,
    /// Zones by planner index (`zones[i].plan_index == i`).
    pub zones: Vec<CellZone>,
    /// The table markers (pack frame).
    pub markers: MarkerMap,
    /// The marker camera's intrinsics.
    pub camera: CameraModel,
    /// The task table the instance was built from.
    pub task_specs: Vec<TaskSpec>,
    /// The planner's cell the instance was built from.
    pub plan_cell: CellSpec,
    /// The text of `robot.spheres` (read when the cell is loaded), if given.
    pub spheres_toml: Option<String>,
}

/// An isometry from a position and roll, pitch, yaw (radians).
pub fn iso(xyz: [f64; 3], rpy_rad: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy_rad[0], rpy_rad[1], rpy_rad[2]),
    )
}

impl Cell {
    /// The bundled Chevrolet Bolt cell.
    pub fn bundled() -> Result<Cell, CellError> {
        Cell::from_toml_str(BUNDLED_CELL, "bundled:bolt_cell.toml", None)
    }

    /// Loads a cell file; relative paths in it are relative to its folder.
    pub fn load(path: &Path) -> Result<Cell, CellError> {
        let bytes = std::fs::read(path).map_err(|source| CellError::Io { path: path.display().to_string(), source })?;
        let text = recell_core::limits::utf8(&bytes)
            .map_err(|e| CellError::Parse { file: path.display().to_string(), message: e.to_string() })?;
        Cell::from_toml_str(text, &path.display().to_string(), path.parent())
    }

    /// Parses and checks a cell file.
    pub fn from_toml_str(text: &str, source: &str, dir: Option<&Path>) -> Result<Cell, CellError> {
        let file: CellFile =
            toml::from_str(text).map_err(|e| CellError::Parse { file: source.into(), message: e.to_string() })?;
        Cell::from_file(file, source, dir)
    }

    /// Checks a parsed cell file and resolves its references.
    pub fn from_file(file: CellFile, source: &str, dir: Option<&Path>) -> Result<Cell, CellError> {
        let field =
            |field: &str, message: String| CellError::Field { file: source.into(), field: field.into(), message };
        let read = |what: &str, name: &str| -> Result<(String, String), CellError> {
            let path = dir.map(|d| d.join(name)).unwrap_or_else(|| PathBuf::from(name));
            let bytes =
                std::fs::read(&path).map_err(|e| field(what, format!("cannot read {}: {e}", path.display())))?;
            let text =
                recell_core::limits::utf8(&bytes).map_err(|e| field(what, format!("{}: {e}", path.display())))?;
            Ok((text.to_string(), path.display().to_string()))
        };
        check_file(&file, &field)?;

        let mut origins = recell_plan::Origins::default();
        let tasks: Vec<TaskSpec> = if file.plan.tasks == "bundled" {
            recell_plan::bundled::bolt_tasks()
        } else {
            let path = dir.map(|d| d.join(&file.plan.tasks)).unwrap_or_else(|| PathBuf::from(&file.plan.tasks));
            let table = recell_plan::io::load_task_table(&path).map_err(|e| field("plan.tasks", e.to_string()))?;
            origins.tasks_file = table.source;
            origins.task_rows = table.rows;
            table.tasks
        };
        let plan_cell: CellSpec = if file.plan.cell == "bundled" {
            recell_plan::io::cell_from_toml_str("bundled", BUNDLED_PLAN_CELL)
                .map_err(|e| field("plan.cell", e.to_string()))?
        } else {
            let (text, name) = read("plan.cell", &file.plan.cell)?;
            recell_plan::io::cell_origins(&mut origins, &name, &text);
            recell_plan::io::cell_from_toml_str(&name, &text).map_err(|e| field("plan.cell", e.to_string()))?
        };
        let instance = Instance::new_located(&tasks, &plan_cell, &origins).map_err(|e| field("plan", e.to_string()))?;
        if instance.agents.iter().filter(|a| a.kind == recell_plan::AgentKind::Robot).count() != 1
            || instance.agents.iter().filter(|a| a.kind == recell_plan::AgentKind::Human).count() != 1
        {
            return Err(field("plan.cell", "the cell runs one operator and one robot".into()));
        }

        let mut zones: Vec<CellZone> = instance
            .zones
            .iter()
            .enumerate()
            .map(|(i, z)| CellZone {
                id: z.id.clone(),
                plan_index: i,
                robot_station: None,
                robot_target_in_pack: None,
                operator_spot: None,
                operator_target_in_pack: None,
            })
            .collect();
        for (k, z) in file.zones.iter().enumerate() {
            let Some(i) = instance.zones.iter().position(|p| p.id == z.id) else {
                return Err(field(&format!("zone[{k}].id"), format!("'{}' is not a zone of the plan", z.id)));
            };
            let cz = &mut zones[i];
            cz.robot_station = z.robot_station.map(|s| Pose2::new(s[0], s[1], s[2].to_radians()));
            cz.robot_target_in_pack = z.robot_target_m.map(|p| Point3::new(p[0], p[1], p[2]));
            cz.operator_spot = z.operator_spot.map(|p| Point2::new(p[0], p[1]));
            cz.operator_target_in_pack = z.operator_target_m.map(|p| Point3::new(p[0], p[1], p[2]));
        }
        // Every zone an agent may work in needs that agent's geometry.
        for t in &instance.tasks {
            let z = &zones[t.zone];
            if t.mode(recell_plan::AgentKind::Robot).is_some()
                && (z.robot_station.is_none() || z.robot_target_in_pack.is_none())
            {
                return Err(field(
                    "zone",
                    format!(
                        "task {} can be done by the robot in zone '{}', which has no robot_station/robot_target_m",
                        t.id, z.id
                    ),
                ));
            }
            if t.mode(recell_plan::AgentKind::Human).is_some()
                && (z.operator_spot.is_none() || z.operator_target_in_pack.is_none())
            {
                return Err(field(
                    "zone",
                    format!(
                        "task {} can be done by the operator in zone '{}', which has no operator_spot/operator_target_m",
                        t.id, z.id
                    ),
                ));
            }
        }

        let markers = if file.markers == "bundled" {
            MarkerMap::from_toml_str(BUNDLED_MARKERS).map_err(|e| field("markers", e.to_string()))?
        } else {
            let (text, path) = read("markers", &file.markers)?;
            MarkerMap::from_toml_str(&text).map_err(|e| field("markers", format!("{path}: {e}")))?
        };
        let camera = if file.robot.camera.model == "bundled" {
            CameraModel::from_toml_str(BUNDLED_CAMERA)
        } else {
            let (text, _) = read("robot.camera.model", &file.robot.camera.model)?;
            CameraModel::from_toml_str(&text)
        }
        .map_err(|e| field("robot.camera.model", e.to_string()))?;
        let spheres_toml = match &file.robot.spheres {
            Some(p) => Some(read("robot.spheres", &p.display().to_string())?.0),
            None => None,
        };
        Ok(Cell {
            file,
            source: source.into(),
            instance,
            zones,
            markers,
            camera,
            task_specs: tasks,
            plan_cell,
            spheres_toml,
        })
    }

    /// The same cell with only the first `n` tasks of the table (their
    /// precedences among themselves kept): a shorter job for tests and sweeps.
    pub fn with_first_tasks(&self, n: usize) -> Result<Cell, CellError> {
        let keep: Vec<TaskSpec> = self.task_specs.iter().take(n).cloned().collect();
        let ids: Vec<String> = keep.iter().map(|t| t.id.clone()).collect();
        let tasks: Vec<TaskSpec> = keep
            .into_iter()
            .map(|mut t| {
                t.predecessors.retain(|p| ids.contains(p));
                t
            })
            .collect();
        let instance = Instance::new(&tasks, &self.plan_cell).map_err(|e| CellError::Field {
            file: self.source.clone(),
            field: "plan".into(),
            message: e.to_string(),
        })?;
        Ok(Cell { instance, task_specs: tasks, ..self.clone() })
    }

    /// `world_from_pack`.
    pub fn world_from_pack(&self) -> Isometry3<f64> {
        let p = self.file.workbench.pack_origin_in_world_m;
        Isometry3::translation(p[0], p[1], p[2])
    }

    /// `base_from_arm`: the arm base on the mobile base.
    pub fn base_from_arm(&self) -> Isometry3<f64> {
        let p = self.file.robot.arm_mount_m;
        Isometry3::translation(p[0], p[1], p[2])
    }

    /// `base_from_camera` of the marker camera (as calibrated).
    pub fn base_from_camera(&self) -> Isometry3<f64> {
        let c = &self.file.robot.camera;
        // Camera axes: x right (−y of the base), y down (−z), z forward (+x).
        let look_forward = UnitQuaternion::from_basis_unchecked(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
        let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), c.pitch_down_deg.to_radians());
        Isometry3::from_parts(
            Translation3::new(c.position_m[0], c.position_m[1], c.position_m[2]),
            pitch * look_forward,
        )
    }

    /// The robot's start pose.
    pub fn robot_start(&self) -> Pose2 {
        let s = self.file.robot.start;
        Pose2::new(s[0], s[1], s[2].to_radians())
    }

    /// The arm's home pose, rad, without the locked joint (the chain the
    /// executive drives).
    pub fn arm_home(&self) -> Result<Vec<f64>, CellError> {
        let r = &self.file.robot;
        let arm: recell_kin::Robot = r.arm.parse().map_err(|e: recell_kin::KinError| CellError::Field {
            file: self.source.clone(),
            field: "robot.arm".into(),
            message: e.to_string(),
        })?;
        let mut q = arm.home();
        if r.lock_joint > 0 {
            q.remove(r.lock_joint - 1);
        }
        Ok(q)
    }

    /// The simulated marker camera as the cell file sets it up (pose, blur,
    /// noise), its image noise drawn from `seed`.
    pub fn marker_camera(&self, seed: u64) -> SyntheticCamera {
        let c = &self.file.robot.camera;
        SyntheticCamera {
            model: self.camera,
            base_from_camera: self.base_from_camera(),
            map: self.markers.clone(),
            world_from_battery: self.world_from_pack(),
            options: RenderOptions {
                blur_sigma_px: c.blur_px,
                noise_sigma: c.noise,
                light_gradient: 0.2,
                seed,
                ..RenderOptions::default()
            },
            margin_cells: 1.5,
        }
    }
}

/// The base pose as a 3-D isometry on the floor.
pub fn world_from_base(pose: &Pose2) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(pose.position.x, pose.position.y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), pose.heading_rad),
    )
}

type FieldErr<'a> = dyn Fn(&str, String) -> CellError + 'a;

/// The most annealing chains a cell may ask the planner for.
pub const MAX_CHAINS: u64 = 256;
/// The most annealing iterations per chain.
pub const MAX_ITERATIONS: u64 = 100_000_000;
/// The most control ticks of a simulated run (`sim.max_time_s × robot.task.rate_hz`).
pub const MAX_TICKS: u64 = 100_000_000;
/// The most recorded samples of a simulated run (`sim.max_time_s / sim.record_every_s`):
/// about 1 GB of recording.
pub const MAX_RECORDED_SAMPLES: u64 = 200_000;

fn check_file(f: &CellFile, field: &FieldErr) -> Result<(), CellError> {
    use recell_core::limits::{self, Range};
    let range = |name: &str, r: Range, v: f64| -> Result<(), CellError> {
        r.check(name, v).map(|_| ()).map_err(|e| field(&e.field, format!("{}: expected {}", e.value, e.range)))
    };
    let positions = |name: &str, v: &[f64]| -> Result<(), CellError> {
        for (i, x) in v.iter().enumerate() {
            range(&format!("{name}[{i}]"), limits::POSITION_M, *x)?;
        }
        Ok(())
    };
    // A pose `[x, y, heading_deg]`.
    let pose = |name: &str, v: &[f64; 3]| -> Result<(), CellError> {
        positions(name, &v[..2])?;
        range(&format!("{name}[2]"), limits::ANGLE_DEG, v[2])
    };
    let count = |name: &str, v: u64, min: u64, max: u64| -> Result<(), CellError> {
        limits::check_count(name, v, min, max, None).map(|_| ()).map_err(|e| field(name, e.to_string()))
    };
    count("plan.chains", f.plan.chains as u64, 1, MAX_CHAINS)?;
    count("plan.iterations", f.plan.iterations, 1, MAX_ITERATIONS)?;
    let w = &f.workbench;
    positions("workbench.center_m", &w.center_m)?;
    positions("workbench.pack_origin_in_world_m", &w.pack_origin_in_world_m)?;
    for (i, v) in w.size_m.iter().enumerate() {
        range(&format!("workbench.size_m[{i}]"), limits::LENGTH_M, *v)?;
    }
    for (i, v) in w.field_size_m.iter().enumerate() {
        range(&format!("workbench.field_size_m[{i}]"), limits::LENGTH_M, *v)?;
        if *v < w.size_m[i] {
            return Err(field(
                &format!("workbench.field_size_m[{i}]"),
                format!("{v} is smaller than the table ({})", w.size_m[i]),
            ));
        }
    }
    range("workbench.height_m", limits::LENGTH_M, w.height_m)?;
    range("workbench.field_gamma", limits::GAIN, w.field_gamma)?;
    range("workbench.field_k", limits::GAIN, w.field_k)?;
    for (i, z) in f.zones.iter().enumerate() {
        if let Some(s) = &z.robot_station {
            pose(&format!("zone[{i}].robot_station"), s)?;
        }
        for (name, v) in [
            ("robot_target_m", z.robot_target_m.map(|v| v.to_vec())),
            ("operator_spot", z.operator_spot.map(|v| v.to_vec())),
            ("operator_target_m", z.operator_target_m.map(|v| v.to_vec())),
        ] {
            if let Some(v) = v {
                positions(&format!("zone[{i}].{name}"), &v)?;
            }
        }
        if let Some(s) = z.robot_station {
            let (dx, dy) = ((s[0] - w.center_m[0]).abs(), (s[1] - w.center_m[1]).abs());
            if dx < w.size_m[0] / 2.0 && dy < w.size_m[1] / 2.0 {
                return Err(field(
                    &format!("zone[{i}].robot_station"),
                    format!("({}, {}) is on the table", s[0], s[1]),
                ));
            }
        }
    }
    let r = &f.robot;
    if recell_sim::base::BaseModel::by_name(&r.base).is_none() {
        return Err(field("robot.base", format!("unknown base '{}' (turtlebot3, tiago)", r.base)));
    }
    if r.arm.parse::<recell_kin::Robot>().is_err() {
        return Err(field("robot.arm", format!("unknown arm '{}'", r.arm)));
    }
    let dof = r.arm.parse::<recell_kin::Robot>().map(|a| a.home().len()).unwrap_or(0);
    if r.lock_joint > dof {
        return Err(field(
            "robot.lock_joint",
            format!("{}: expected 0 (none) or a joint number 1..={dof} of the {}", r.lock_joint, r.arm),
        ));
    }
    range("robot.lock_value_rad", limits::ANGLE_RAD, r.lock_value_rad)?;
    positions("robot.arm_mount_m", &r.arm_mount_m)?;
    pose("robot.start", &r.start)?;
    positions("robot.camera.position_m", &r.camera.position_m)?;
    range("robot.camera.pitch_down_deg", Range::closed(-90.0, 90.0, "°"), r.camera.pitch_down_deg)?;
    range("robot.camera.blur_px", Range::closed(0.0, 100.0, "px"), r.camera.blur_px)?;
    range("robot.camera.noise", Range::closed(0.0, 255.0, "grey levels"), r.camera.noise)?;
    let n = &r.nav;
    range("robot.nav.gain", limits::GAIN, n.gain)?;
    range("robot.nav.accel_m_s2", limits::ACCEL_M_S2, n.accel_m_s2)?;
    range("robot.nav.v_max_m_s", limits::SPEED_M_S, n.v_max_m_s)?;
    range("robot.nav.omega_max_rad_s", limits::ANGULAR_SPEED_RAD_S, n.omega_max_rad_s)?;
    range("robot.nav.goal_tolerance_m", limits::LENGTH_M, n.goal_tolerance_m)?;
    range("robot.nav.goal_sigma", limits::GAIN, n.goal_sigma)?;
    range("robot.nav.operator_field_radius_m", limits::LENGTH_M, n.operator_field_radius_m)?;
    range("robot.nav.pose_jump_m", limits::LENGTH_M, n.pose_jump_m)?;
    range("robot.nav.operator_beta", limits::GAIN_OR_ZERO, n.operator_beta)?;
    range("robot.nav.pose_jump_hold_s", limits::DURATION_OR_ZERO_S, n.pose_jump_hold_s)?;
    n.pose_sensor.validate().map_err(|e| field("robot.nav.pose_sensor", e.to_string()))?;
    let t = &r.task;
    range("robot.task.approach_s", limits::DURATION_S, t.approach_s)?;
    range("robot.task.lift_s", limits::DURATION_S, t.lift_s)?;
    range("robot.task.return_s", limits::DURATION_S, t.return_s)?;
    range("robot.task.rate_hz", Range::closed(1.0, 10_000.0, "Hz"), t.rate_hz)?;
    range("robot.task.lift_m", Range::closed(0.0, 10.0, "m"), t.lift_m)?;
    range("robot.task.hover_m", Range::closed(0.0, 10.0, "m"), t.hover_m)?;
    r.control.validate().map_err(|e| field("robot.control", e.to_string()))?;
    let o = &f.operator;
    positions("operator.start", &o.start)?;
    range("operator.walk_speed_m_s", limits::SPEED_M_S, o.walk_speed_m_s)?;
    if let Some(b) = &o.tool_board {
        positions("operator.tool_board", b)?;
    }
    for (i, c) in o.corners.iter().enumerate() {
        positions(&format!("operator.corners[{i}]"), c)?;
    }
    range("operator.reach_period_s", limits::DURATION_S, o.reach_period_s)?;
    let b = &o.body;
    for (name, v) in [
        ("head_radius_m", b.head_radius_m),
        ("torso_radius_m", b.torso_radius_m),
        ("upper_arm_radius_m", b.upper_arm_radius_m),
        ("forearm_radius_m", b.forearm_radius_m),
        ("hand_radius_m", b.hand_radius_m),
        ("thigh_radius_m", b.thigh_radius_m),
        ("shin_radius_m", b.shin_radius_m),
    ] {
        range(&format!("operator.body.{name}"), Range::closed(0.0, 2.0, "m"), v)?;
    }
    if f.kinects.is_empty() {
        return Err(field("kinect", "at least one skeleton camera is needed".into()));
    }
    count("kinect (cameras)", f.kinects.len() as u64, 1, 64)?;
    for (i, k) in f.kinects.iter().enumerate() {
        positions(&format!("kinect[{i}].position_m"), &k.position_m)?;
        for (j, a) in k.rpy_deg.iter().enumerate() {
            range(&format!("kinect[{i}].rpy_deg[{j}]"), limits::ANGLE_DEG, *a)?;
        }
        k.sensor.validate().map_err(|e| field(&format!("kinect[{i}].sensor"), e.to_string()))?;
    }
    f.safety.supervisor.validate().map_err(|e| field("safety.supervisor", e.to_string()))?;
    let fu = &f.safety.fusion;
    range("safety.fusion.max_age_s", limits::DURATION_S, fu.max_age_s)?;
    range("safety.fusion.tracked_weight", limits::GAIN_OR_ZERO, fu.tracked_weight)?;
    range("safety.fusion.inferred_weight", limits::GAIN_OR_ZERO, fu.inferred_weight)?;
    if let Some(g) = &f.gaze {
        range("gaze.lead_s", limits::DURATION_OR_ZERO_S, g.lead_s)?;
        range("gaze.accuracy", limits::PROBABILITY, g.accuracy)?;
        count("gaze.lookahead", g.lookahead as u64, 1, 10_000)?;
        range("gaze.avoid_radius_m", limits::LENGTH_OR_ZERO_M, g.avoid_radius_m)?;
    }
    range("sim.max_time_s", limits::DURATION_S, f.sim.max_time_s)?;
    range("sim.record_every_s", Range::closed(1.0 / t.rate_hz, 3600.0, "s"), f.sim.record_every_s).map_err(
        |e| match e {
            CellError::Field { file, field, message } => CellError::Field {
                file,
                field,
                message: format!("{message} (from one control step, 1 / robot.task.rate_hz)"),
            },
            other => other,
        },
    )?;
    count(
        "sim.max_time_s × robot.task.rate_hz (control ticks)",
        (f.sim.max_time_s * t.rate_hz).ceil() as u64,
        1,
        MAX_TICKS,
    )?;
    count(
        "sim.max_time_s / sim.record_every_s (recorded samples)",
        (f.sim.max_time_s / f.sim.record_every_s).ceil() as u64,
        1,
        MAX_RECORDED_SAMPLES,
    )?;
    range("sim.slam_bias_std_m", limits::LENGTH_OR_ZERO_M, f.sim.slam_bias_std_m)?;
    range("sim.slam_bias_std_rad", Range::closed(0.0, std::f64::consts::TAU, "rad"), f.sim.slam_bias_std_rad)?;
    range("ros.rate_hz", Range::closed(1.0, 10_000.0, "Hz"), f.ros.rate_hz)?;
    range("ros.max_input_age_s", limits::DURATION_S, f.ros.max_input_age_s)?;
    range("ros.max_image_age_s", limits::DURATION_S, f.ros.max_image_age_s)?;
    let r = &f.replan;
    range("replan.pace_margin", Range::above(0.0, 10.0, ""), r.pace_margin)?;
    range("replan.min_interval_s", limits::DURATION_OR_ZERO_S, r.min_interval_s)?;
    count("replan.localisation_attempts", u64::from(r.localisation_attempts), 1, 1_000_000)?;
    count("replan.initial_runs", r.initial_runs, 1, 1_000_000)?;
    count("replan.iterations", r.iterations, 0, 10_000_000)?;
    for (name, topic) in [
        ("ros.camera_topic", &f.ros.camera_topic),
        ("ros.operator_task_topic", &f.ros.operator_task_topic),
        ("ros.operator_done_topic", &f.ros.operator_done_topic),
        ("ros.operator_start_topic", &f.ros.operator_start_topic),
        ("ros.operator_next_topic", &f.ros.operator_next_topic),
        ("ros.camera_trigger_topic", &f.ros.camera_trigger_topic),
        ("ros.joint_states_topic", &f.ros.joint_states_topic),
        ("ros.arm_command_topic", &f.ros.arm_command_topic),
        ("ros.cmd_vel_topic", &f.ros.cmd_vel_topic),
    ] {
        let absolute = topic.starts_with('/') && topic.len() > 1 && !topic.contains(char::is_whitespace);
        if !topic.is_empty() && !absolute {
            return Err(field(name, format!("'{topic}' is not an absolute topic name (or empty for none)")));
        }
    }
    for (i, a) in f.ros.interfaces.iter().enumerate() {
        if a.parse::<std::net::IpAddr>().is_err() {
            return Err(field(&format!("ros.interfaces[{i}]"), format!("'{a}' is not an IP address")));
        }
    }
    if f.ros.interfaces.is_empty() {
        return Err(field("ros.interfaces", "names no interface (loopback is \"127.0.0.1\")".into()));
    }
    for (i, a) in f.ros.peers.iter().enumerate() {
        if a.parse::<std::net::Ipv4Addr>().is_err() {
            return Err(field(&format!("ros.peers[{i}]"), format!("'{a}' is not an IPv4 address")));
        }
    }
    let name_ok = |n: &str| n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    for (name, value) in [
        ("ros.arm_controller", &f.ros.arm_controller),
        ("ros.joint_prefix", &f.ros.joint_prefix),
        ("ros.base_frame", &f.ros.base_frame),
    ] {
        if !name_ok(value) {
            return Err(field(name, format!("'{value}' is not a ROS name (letters, digits and _)")));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bundled cell with one replacement, loaded: the error's text.
    fn refused(from: &str, to: &str) -> String {
        let text = BUNDLED_CELL.replacen(from, to, 1);
        assert_ne!(text, BUNDLED_CELL, "{from}");
        Cell::from_toml_str(&text, "cell.toml", None).unwrap_err().to_string()
    }

    #[test]
    fn counts_that_set_memory_and_work_are_bounded() {
        // Regression: 2³² chains tried to allocate 343 GB.
        let e = refused("chains = 2", "chains = 4294967296");
        assert!(e.contains("cell.toml") && e.contains("plan.chains = 4294967296") && e.contains("[1, 256]"), "{e}");
        let e = refused("iterations = 60000", "iterations = 18446744073709551615");
        assert!(e.contains("plan.iterations"), "{e}");
        // Regression: record_every_s = 1e-320 wrote 163 MB for 200 s.
        let e = refused("record_every_s = 0.5", "record_every_s = 1e-320");
        assert!(e.contains("sim.record_every_s: 1e-320") && e.contains("one control step"), "{e}");
        let e = refused("record_every_s = 0.5", "record_every_s = 0.01");
        assert!(e.contains("recorded samples") && e.contains("200000"), "{e}");
    }

    #[test]
    fn fields_that_would_fail_mid_run_are_refused_at_load() {
        // Regression: rate_hz = 1e-320 failed mid-run with "joint 1 is not a finite number".
        let task = BUNDLED_CELL.find("[robot.task]").unwrap();
        let rate = task + BUNDLED_CELL[task..].find("rate_hz = 100.0").unwrap();
        let text = format!("{}rate_hz = 1e-320{}", &BUNDLED_CELL[..rate], &BUNDLED_CELL[rate + 15..]);
        let e = Cell::from_toml_str(&text, "cell.toml", None).unwrap_err().to_string();
        assert!(e.contains("robot.task.rate_hz: 1e-320") && e.contains("[1, 10000] Hz"), "{e}");
        let e = refused("v_max_m_s = 0.3", "v_max_m_s = 1e308");
        assert!(e.contains("robot.nav.v_max_m_s: 1e308") && e.contains("m/s"), "{e}");
        let e = refused("rpy_deg = [0.0, 20.0, 40.0]", "rpy_deg = [1e308, 20.0, 40.0]");
        assert!(e.contains("kinect[0].rpy_deg[0]") && e.contains("°"), "{e}");
        let e = refused("max_time_s = 7200.0", "max_time_s = 1e308");
        assert!(e.contains("sim.max_time_s"), "{e}");
        let e = refused("robot_station = [0.0, 1.25, -90.0]", "robot_station = [0.0, -1e308, -90.0]");
        assert!(e.contains("zone[0].robot_station[1]") && e.contains("[-10000, 10000] m"), "{e}");
    }

    #[test]
    fn a_cell_file_that_is_not_utf8_is_a_parse_error_naming_the_line() {
        let p = std::env::temp_dir().join(format!("recell-cell-latin1-{}.toml", std::process::id()));
        std::fs::write(&p, b"name = \"Bolt\"\ndescription = \"caf\xe9\"\n").unwrap();
        let e = Cell::load(&p).unwrap_err();
        assert!(matches!(e, CellError::Parse { .. }), "{e}");
        assert!(e.to_string().contains("line 2") && e.to_string().contains("UTF-8"), "{e}");
        std::fs::remove_file(&p).ok();
    }

    #[test]
    fn ros_profiles_and_peers_are_checked_with_their_field() {
        let e = refused("peers = []", "peers = [\"10.0.0.300\"]");
        assert!(e.contains("ros.peers[0]"), "{e}");
        let e = refused("interfaces = [\"127.0.0.1\"]", "interfaces = []");
        assert!(e.contains("ros.interfaces"), "{e}");
        let e = refused("arm = \"recell\"", "arm = \"kuka\"");
        assert!(e.contains("kuka") && e.contains("franka"), "{e}");
        let e = refused("base = \"twist\"", "base = \"twist\"\narm_controller = \"my controller\"");
        assert!(e.contains("ros.arm_controller"), "{e}");
        let text = BUNDLED_CELL.replacen("arm = \"recell\"", "arm = \"ur\"", 1).replacen(
            "base = \"twist\"",
            "base = \"nav2-jazzy\"",
            1,
        );
        let cell = Cell::from_toml_str(&text, "cell.toml", None).unwrap();
        assert_eq!((cell.file.ros.arm, cell.file.ros.base), (ArmDriver::Ur, BaseDriver::Nav2Jazzy));
    }
}
