//! The ROS 2 section and the driver profiles it names.

use serde::{Deserialize, Serialize};

use super::{CameraTransport, PoseDriver, SkeletonDriver};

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
    /// Topic override: the skeleton in (`/skeleton`, `/body_tracking_data`
    /// or, for `ros4hri`, the tracked ids' `/humans/bodies/tracked`).
    #[serde(default)]
    pub skeleton_topic: String,
    /// For `skeleton = "azure-kinect"` or `"ros4hri"`: the frame of each of
    /// the cell's Kinects as the body tracker names it (the i-th frame is
    /// the i-th `[[kinect]]`'s pose; with the driver's `tf_prefix`; for
    /// ROS4HRI the camera image's frame, `body_<id>`'s parent).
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
