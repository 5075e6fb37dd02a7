//! The bridge: one ROS 2 node with recell's subscriptions and publishers,
//! input validation, and the control loop with its safety rules.

use std::net::{IpAddr, Ipv4Addr};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::dds::{Context, Node, Publisher, Subscription};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::body_tracking::TrackedBodies;
use crate::msg::{
    CameraInfo, Clock, CompressedImage, Float64MultiArray, Header, IdsList, Image, JointState, MarkerArray, PoseArray,
    PoseWithCovarianceStamped, RobotMode, SafetyMode, StringMessage, TFMessage, Time, Twist, TwistStamped,
};
use crate::pose_source::TfChain;
use crate::ros4hri::HriBodies;

/// The bridge could not be set up or could not send.
#[derive(Debug, Error)]
pub enum BridgeError {
    /// DDS participant, node, topic, reader or writer creation failed.
    #[error("ROS 2 set-up: {0}")]
    Setup(String),
    /// A configured name is not a valid ROS 2 name.
    #[error("invalid ROS 2 name '{name}': {reason}")]
    Name {
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
    /// Publishing failed.
    #[error("publishing on {topic}: {reason}")]
    Publish {
        /// Topic.
        topic: String,
        /// Why.
        reason: String,
    },
}

/// Topic names of the bridge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Topics {
    /// Base pose in, `geometry_msgs/PoseWithCovarianceStamped` (empty:
    /// none, the pose comes from `/tf`).
    pub robot_pose: String,
    /// Transforms in, `tf2_msgs/TFMessage`: the base pose as the chain
    /// [`BridgeConfig::pose_frames`] (when given) and a ROS4HRI tracker's
    /// bodies (with [`Topics::hri_tracked`]; empty: none).
    pub tf: String,
    /// Static transforms in, `tf2_msgs/TFMessage` (transient local; empty: none).
    pub tf_static: String,
    /// The Azure Kinect driver's body markers in,
    /// `visualization_msgs/MarkerArray` (empty: none).
    pub body_tracking: String,
    /// A ROS4HRI body tracker's ids in, `hri_msgs/IdsList` (empty: none).
    /// The bodies' frames come on `tf` and `tf_static`
    /// ([`crate::ros4hri::HriBodies`]).
    pub hri_tracked: String,
    /// Arm joint states in, `sensor_msgs/JointState`.
    pub joint_states: String,
    /// Operator skeleton in, `geometry_msgs/PoseArray` (empty: none).
    pub skeleton: String,
    /// Base command out, `geometry_msgs/Twist`.
    pub cmd_vel: String,
    /// Arm joint velocities out, `std_msgs/Float64MultiArray`.
    pub arm_command: String,
    /// Marker camera images in, `sensor_msgs/Image` (empty: none).
    pub camera_image: String,
    /// Marker camera images in, `sensor_msgs/CompressedImage` (JPEG or
    /// PNG; empty: none).
    pub camera_compressed: String,
    /// The marker camera's intrinsics in, `sensor_msgs/CameraInfo` (empty: none).
    pub camera_info: String,
    /// The operator's current task out, `std_msgs/String` (empty: none).
    pub operator_task: String,
    /// Tasks the operator reports done in, `std_msgs/String` (empty: none).
    pub operator_done: String,
    /// Tasks the operator reports started in, `std_msgs/String` (empty: none).
    pub operator_start: String,
    /// The operator's next task out, `std_msgs/String`: its id, followed by
    /// ` ready` when it may start (empty: none).
    pub operator_next: String,
    /// Simulated time in, `rosgraph_msgs/Clock` (empty: the wall clock).
    /// With a clock the controller runs once per new clock value.
    pub clock: String,
    /// Marker camera trigger out, `std_msgs/String` with the reason
    /// (empty: the camera streams).
    pub camera_trigger: String,
    /// The time of each finished tick out, `rosgraph_msgs/Clock` (empty:
    /// none); a simulator in lockstep waits for it.
    pub tick: String,
    /// The arm driver's robot mode in, `ur_dashboard_msgs/RobotMode`
    /// (empty: none). When set, the arm moves only while it is `RUNNING`.
    pub robot_mode: String,
    /// The arm driver's safety mode in, `ur_dashboard_msgs/SafetyMode`
    /// (empty: none). When set, the arm moves only while it is `NORMAL` or
    /// `REDUCED`.
    pub safety_mode: String,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            robot_pose: "/robot_pose".into(),
            tf: String::new(),
            tf_static: String::new(),
            body_tracking: String::new(),
            hri_tracked: String::new(),
            joint_states: "/joint_states".into(),
            skeleton: "/skeleton".into(),
            cmd_vel: "/cmd_vel".into(),
            arm_command: "/arm_velocity_controller/commands".into(),
            camera_image: String::new(),
            camera_compressed: String::new(),
            camera_info: String::new(),
            operator_task: String::new(),
            operator_done: String::new(),
            operator_start: String::new(),
            operator_next: String::new(),
            clock: String::new(),
            camera_trigger: String::new(),
            tick: String::new(),
            robot_mode: String::new(),
            safety_mode: String::new(),
        }
    }
}

/// How the bridge joins the ROS 2 graph and what it accepts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// DDS domain (ROS_DOMAIN_ID).
    pub domain_id: u16,
    /// Interfaces DDS may use, by address. Default: loopback only. Every
    /// DDS socket hears only these (see [`crate::net`]).
    pub networks: Vec<IpAddr>,
    /// Hosts heard off loopback, by IPv4 source address (empty: any host on
    /// `networks`).
    pub peers: Vec<Ipv4Addr>,
    /// Node name.
    pub node_name: String,
    /// Node namespace.
    pub namespace: String,
    /// Topic names.
    pub topics: Topics,
    /// Largest accepted joint count in a `JointState`.
    pub max_joints: usize,
    /// Largest accepted number of skeleton joints in a `PoseArray`.
    pub max_skeleton_joints: usize,
    /// Largest accepted image, bytes of pixel data.
    pub max_image_bytes: usize,
    /// Largest accepted operator report, bytes.
    pub max_report_bytes: usize,
    /// Operator reports kept; later ones are dropped with a log line.
    pub max_reports: usize,
    /// The arm's joints as its driver names them, in chain order: joint
    /// states are taken by name and reordered (empty: by position).
    pub arm_joint_names: Vec<String>,
    /// Base commands as `geometry_msgs/TwistStamped` (Nav2 on Jazzy).
    pub cmd_vel_stamped: bool,
    /// The base's frame, in stamped base commands.
    pub base_frame: String,
    /// Base poses published only on change and latched (AMCL): the pose
    /// subscription is reliable and transient local.
    pub pose_latched: bool,
    /// The frame base poses must be in (empty: any).
    pub pose_frame: String,
    /// With a `tf` topic, the frames from the world to the base.
    pub pose_frames: Vec<String>,
    /// With a body-tracking topic, the frame of each camera as the tracker
    /// names it (the i-th is the cell's i-th Kinect).
    pub body_frames: Vec<String>,
    /// Largest accepted number of markers in a body-tracking message.
    pub max_body_markers: usize,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            domain_id: 0,
            networks: vec![IpAddr::V4(Ipv4Addr::LOCALHOST)],
            peers: Vec::new(),
            node_name: "recell".into(),
            namespace: "/".into(),
            topics: Topics::default(),
            max_joints: 32,
            max_skeleton_joints: 128,
            // 1920 x 1080 in rgba8.
            max_image_bytes: 1920 * 1080 * 4,
            max_report_bytes: 256,
            max_reports: 4096,
            arm_joint_names: Vec::new(),
            cmd_vel_stamped: false,
            base_frame: "base_link".into(),
            pose_latched: false,
            pose_frame: String::new(),
            pose_frames: Vec::new(),
            body_frames: Vec::new(),
            max_body_markers: crate::body_tracking::MAX_BODIES * recell_core::skeleton::AZURE_JOINT_COUNT,
        }
    }
}

impl BridgeConfig {
    /// A DDS participant on this domain that hears only `networks` and
    /// `peers` ([`crate::net::participant`]).
    pub fn participant(&self) -> Result<ros2_client::dds::rustdds::DomainParticipant, BridgeError> {
        let filter = crate::net::WireFilter::new(&self.networks, &self.peers)?;
        crate::net::participant(self.domain_id, &self.networks, &filter)
    }
}

/// A received message and when it arrived.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped<T> {
    /// The message.
    pub message: T,
    /// Arrival time on this machine.
    pub received: Instant,
}

impl<T> Stamped<T> {
    /// How old the message is at `now`.
    pub fn age(&self, now: Instant) -> Duration {
        now.saturating_duration_since(self.received)
    }
}

/// With a simulated clock, how long a tick waits for the joint states of its time.
const LOCKSTEP_WAIT: Duration = Duration::from_secs(1);

/// Skeleton messages queued between two ticks at most (older ones are dropped).
const MAX_QUEUED_SKELETONS: usize = 64;

/// The latest valid input of each kind.
#[derive(Debug, Clone, Default)]
pub struct Inputs {
    /// Latest base pose.
    pub base_pose: Option<Stamped<PoseWithCovarianceStamped>>,
    /// Latest joint state.
    pub joint_state: Option<Stamped<JointState>>,
    /// Latest skeleton.
    pub skeleton: Option<Stamped<PoseArray>>,
    /// Skeletons since the consumer last emptied the queue (several
    /// cameras publish on one topic; each message says its frame).
    pub skeletons: Vec<Stamped<PoseArray>>,
    /// Latest simulated time (only with a clock topic).
    pub clock: Option<Stamped<Clock>>,
    /// Latest camera image (only with a camera topic).
    pub camera_image: Option<Stamped<Image>>,
    /// Latest compressed camera image (only with a compressed camera topic).
    pub camera_compressed: Option<Stamped<CompressedImage>>,
    /// Latest camera intrinsics (only with a camera_info topic).
    pub camera_info: Option<Stamped<CameraInfo>>,
    /// Every operator report so far, in arrival order (a consumer keeps how
    /// many it has read).
    pub operator_reports: Vec<Stamped<String>>,
    /// Every operator start report so far, in arrival order.
    pub operator_starts: Vec<Stamped<String>>,
    /// The arm driver's latest robot mode (only with a robot mode topic).
    pub robot_mode: Option<Stamped<RobotMode>>,
    /// The arm driver's latest safety mode (only with a safety mode topic).
    pub safety_mode: Option<Stamped<SafetyMode>>,
    /// The chain of transforms to the base (only with a `tf` topic and
    /// `pose_frames`); each
    /// complete chain also sets `base_pose`, as old as its last link.
    pub tf_chain: Option<TfChain>,
    /// Body-tracking messages since the consumer last emptied the queue.
    pub bodies: Vec<Stamped<TrackedBodies>>,
    /// A ROS4HRI tracker's bodies (only with a `hri_tracked` topic): the
    /// tracked ids and each body's links from `/tf` and `/tf_static`.
    pub hri: Option<HriBodies>,
    /// Why the arm's driver holds the robot now ([`RosBridge::driver_fault`]),
    /// set before each call of the controller.
    pub driver_stop: Option<String>,
}

/// What the controller asks the robot to do.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Commands {
    /// Base velocity.
    pub base: Twist,
    /// Arm joint velocities, rad/s (empty: send none).
    pub arm_joint_velocities: Vec<f64>,
    /// The task to show the operator (None: leave what was shown). Sent when
    /// it changes and once a second.
    pub operator_task: Option<String>,
    /// The operator's next task (None: leave what was shown), as
    /// [`Topics::operator_next`] describes. Sent when it changes and once a second.
    pub operator_next: Option<String>,
    /// Ask the marker camera for an image.
    pub camera_trigger: bool,
    /// Acknowledge the tick of this time (after the commands).
    pub tick: Option<Time>,
}

impl Commands {
    /// Zero base velocity and `arm_joints` zero joint velocities.
    pub fn zero(arm_joints: usize) -> Self {
        Self {
            base: Twist::default(),
            arm_joint_velocities: vec![0.0; arm_joints],
            operator_task: None,
            operator_next: None,
            camera_trigger: false,
            tick: None,
        }
    }

    fn is_finite(&self) -> bool {
        let (l, a) = (&self.base.linear, &self.base.angular);
        [l.x, l.y, l.z, a.x, a.y, a.z].iter().chain(&self.arm_joint_velocities).all(|v| v.is_finite())
    }
}

pub(crate) fn topic_name(full: &str) -> Result<Name, BridgeError> {
    let (ns, base) = match full.rsplit_once('/') {
        Some(("", base)) => ("/", base),
        Some((ns, base)) => (ns, base),
        None => ("/", full),
    };
    Name::new(ns, base).map_err(|e| BridgeError::Name { name: full.into(), reason: format!("{e:?}") })
}

pub(crate) fn setup(e: impl std::fmt::Debug) -> BridgeError {
    BridgeError::Setup(format!("{e:?}"))
}

/// The topic `name` of type `package/type_name` on `node`, or None when the
/// name is empty (the input or output is not used).
fn optional_topic(
    node: &mut Node,
    name: &str,
    (package, type_name): (&str, &str),
    qos: &QosProfile,
) -> Result<Option<ros2_client::dds::rustdds::Topic>, BridgeError> {
    if name.is_empty() {
        return Ok(None);
    }
    node.create_topic(&topic_name(name)?, MessageTypeName::new(package, type_name), qos).map(Some).map_err(setup)
}

/// One ROS 2 node with recell's inputs and outputs.
pub struct RosBridge {
    config: BridgeConfig,
    // The node must outlive its readers and writers.
    _node: Node,
    pose_sub: Option<Subscription<PoseWithCovarianceStamped>>,
    joints_sub: Subscription<JointState>,
    skeleton_sub: Option<Subscription<PoseArray>>,
    tf_sub: Option<Subscription<TFMessage>>,
    tf_static_sub: Option<Subscription<TFMessage>>,
    body_sub: Option<Subscription<MarkerArray>>,
    hri_sub: Option<Subscription<IdsList>>,
    camera_sub: Option<Subscription<Image>>,
    compressed_sub: Option<Subscription<CompressedImage>>,
    camera_info_sub: Option<Subscription<CameraInfo>>,
    operator_done_sub: Option<Subscription<StringMessage>>,
    operator_start_sub: Option<Subscription<StringMessage>>,
    clock_sub: Option<Subscription<Clock>>,
    operator_task_pub: Option<Publisher<StringMessage>>,
    operator_next_pub: Option<Publisher<StringMessage>>,
    trigger_pub: Option<Publisher<StringMessage>>,
    tick_pub: Option<Publisher<Clock>>,
    /// The operator task and next task last announced and when.
    announced: Option<(String, Instant)>,
    announced_next: Option<(String, Instant)>,
    cmd_vel_pub: CmdVelPublisher,
    arm_pub: Publisher<Float64MultiArray>,
    robot_mode_sub: Option<Subscription<RobotMode>>,
    safety_mode_sub: Option<Subscription<SafetyMode>>,
    /// Why the arm driver holds the robot, as last logged.
    driver_stop: Option<String>,
    inputs: Inputs,
    rejected: u64,
    last_rejection: Option<String>,
}

impl RosBridge {
    /// Joins the graph: a DDS participant restricted to `config.networks`,
    /// a node, the three subscriptions and the two publishers (reliable,
    /// volatile, keep-last 10: the ROS 2 default profile), and with a camera
    /// topic its subscription (best effort, keep-last 1: the sensor-data
    /// profile camera drivers publish with; it also matches reliable
    /// publishers).
    pub fn new(config: BridgeConfig) -> Result<Self, BridgeError> {
        let context = Context::from_domain_participant(config.participant()?).map_err(setup)?;
        let node_name = NodeName::new(&config.namespace, &config.node_name)
            .map_err(|e| BridgeError::Name { name: config.node_name.clone(), reason: format!("{e:?}") })?;
        let mut node = context.new_node(node_name, NodeOptions::new().enable_rosout(false)).map_err(setup)?;
        let qos = QosProfile::publisher_default()
            .reliability_reliable(WhenFull::DEFAULT)
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 10 });
        let t = &config.topics;
        // AMCL publishes its pose reliable and transient local, keep-last 1.
        let latched = QosProfile::publisher_default()
            .reliability_reliable(WhenFull::DEFAULT)
            .durability(Durability::TransientLocal)
            .history(History::KeepLast { depth: 1 });
        let pose_qos = if config.pose_latched { &latched } else { &qos };
        let pose_type = ("geometry_msgs", "PoseWithCovarianceStamped");
        let pose_sub = optional_topic(&mut node, &t.robot_pose, pose_type, pose_qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        let joints_topic = node
            .create_topic(&topic_name(&t.joint_states)?, MessageTypeName::new("sensor_msgs", "JointState"), &qos)
            .map_err(setup)?;
        let skeleton_sub = optional_topic(&mut node, &t.skeleton, ("geometry_msgs", "PoseArray"), &qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        // tf2's listeners (`tf2_ros/qos.hpp`): /tf reliable, volatile, depth
        // 100; /tf_static reliable, transient local, depth 100.
        let tf_qos = qos.clone().history(History::KeepLast { depth: 100 });
        let tf_sub = optional_topic(&mut node, &t.tf, ("tf2_msgs", "TFMessage"), &tf_qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        let static_qos = latched.clone().history(History::KeepLast { depth: 100 });
        let tf_static_sub = optional_topic(&mut node, &t.tf_static, ("tf2_msgs", "TFMessage"), &static_qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        let body_type = ("visualization_msgs", "MarkerArray");
        let body_sub = optional_topic(&mut node, &t.body_tracking, body_type, &qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        // ROS4HRI trackers publish their ids reliable, volatile, depth 1.
        let hri_sub = optional_topic(&mut node, &t.hri_tracked, ("hri_msgs", "IdsList"), &qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        let hri = (!t.hri_tracked.is_empty()).then(|| HriBodies::new(&config.body_frames));
        let tf_chain = if t.tf.is_empty() || config.pose_frames.is_empty() {
            None
        } else {
            Some(
                TfChain::new(&config.pose_frames)
                    .map_err(|reason| BridgeError::Name { name: format!("{:?}", config.pose_frames), reason })?,
            )
        };
        let cmd_type = if config.cmd_vel_stamped { "TwistStamped" } else { "Twist" };
        let cmd_topic = node
            .create_topic(&topic_name(&t.cmd_vel)?, MessageTypeName::new("geometry_msgs", cmd_type), &qos)
            .map_err(setup)?;
        let arm_topic = node
            .create_topic(&topic_name(&t.arm_command)?, MessageTypeName::new("std_msgs", "Float64MultiArray"), &qos)
            .map_err(setup)?;
        let joints_sub = node.create_subscription(&joints_topic, None).map_err(setup)?;
        // The sensor-data profile camera drivers publish with (it also
        // matches reliable publishers).
        let sensor_qos = QosProfile::publisher_default()
            .reliability_best_effort()
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 1 });
        // A simulator in lockstep (a clock topic) publishes its camera
        // reliably: a lost image would make the run differ from one in process.
        let camera_qos = if t.clock.is_empty() { sensor_qos } else { qos.clone() };
        let camera_sub = optional_topic(&mut node, &t.camera_image, ("sensor_msgs", "Image"), &camera_qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        let compressed_type = ("sensor_msgs", "CompressedImage");
        let compressed_sub = optional_topic(&mut node, &t.camera_compressed, compressed_type, &camera_qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        let camera_info_sub = optional_topic(&mut node, &t.camera_info, ("sensor_msgs", "CameraInfo"), &camera_qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        let operator_done_sub = optional_topic(&mut node, &t.operator_done, ("std_msgs", "String"), &qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        let operator_task_pub = optional_topic(&mut node, &t.operator_task, ("std_msgs", "String"), &qos)?
            .map(|topic| node.create_publisher(&topic, None))
            .transpose()
            .map_err(setup)?;
        let operator_start_sub = optional_topic(&mut node, &t.operator_start, ("std_msgs", "String"), &qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        let operator_next_pub = optional_topic(&mut node, &t.operator_next, ("std_msgs", "String"), &qos)?
            .map(|topic| node.create_publisher(&topic, None))
            .transpose()
            .map_err(setup)?;
        let clock_sub = optional_topic(&mut node, &t.clock, ("rosgraph_msgs", "Clock"), &qos)?
            .map(|topic| node.create_subscription(&topic, None))
            .transpose()
            .map_err(setup)?;
        let trigger_pub = optional_topic(&mut node, &t.camera_trigger, ("std_msgs", "String"), &qos)?
            .map(|topic| node.create_publisher(&topic, None))
            .transpose()
            .map_err(setup)?;
        let tick_pub = optional_topic(&mut node, &t.tick, ("rosgraph_msgs", "Clock"), &qos)?
            .map(|topic| node.create_publisher(&topic, None))
            .transpose()
            .map_err(setup)?;
        let cmd_vel_pub = if config.cmd_vel_stamped {
            CmdVelPublisher::Stamped(node.create_publisher(&cmd_topic, None).map_err(setup)?)
        } else {
            CmdVelPublisher::Plain(node.create_publisher(&cmd_topic, None).map_err(setup)?)
        };
        let arm_pub = node.create_publisher(&arm_topic, None).map_err(setup)?;
        let (robot_mode_sub, safety_mode_sub) = driver_mode_subscriptions(&mut node, t)?;
        Ok(Self {
            config,
            _node: node,
            pose_sub,
            joints_sub,
            skeleton_sub,
            tf_sub,
            tf_static_sub,
            body_sub,
            hri_sub,
            camera_sub,
            compressed_sub,
            camera_info_sub,
            operator_done_sub,
            operator_start_sub,
            clock_sub,
            operator_task_pub,
            operator_next_pub,
            trigger_pub,
            tick_pub,
            announced: None,
            announced_next: None,
            cmd_vel_pub,
            arm_pub,
            robot_mode_sub,
            safety_mode_sub,
            driver_stop: None,
            inputs: Inputs { tf_chain, hri, ..Inputs::default() },
            rejected: 0,
            last_rejection: None,
        })
    }

    fn reject(&mut self, topic: &str, why: String) {
        let line = format!("recell-ros: dropped a message on {topic}: {why}");
        eprintln!("{line}");
        self.rejected += 1;
        self.last_rejection = Some(line);
    }

    /// Takes the reports waiting on the operator's done topic (or, with
    /// `starts`, its start topic) into their queue, dropping oversized ones
    /// and any beyond `max_reports`. Returns how many were kept.
    fn take_reports(&mut self, starts: bool) -> usize {
        let mut accepted = 0;
        loop {
            let sub = if starts { &self.operator_start_sub } else { &self.operator_done_sub };
            let Some(sub) = sub else { return accepted };
            let taken = sub.take();
            let t = &self.config.topics;
            let topic = if starts { t.operator_start.clone() } else { t.operator_done.clone() };
            match taken {
                Ok(Some((m, _))) => {
                    let (max_bytes, max_reports) = (self.config.max_report_bytes, self.config.max_reports);
                    let queue =
                        if starts { &mut self.inputs.operator_starts } else { &mut self.inputs.operator_reports };
                    if m.data.len() > max_bytes {
                        self.reject(&topic, format!("{} bytes exceed the limit of {max_bytes}", m.data.len()));
                    } else if queue.len() >= max_reports {
                        self.reject(&topic, format!("more than {max_reports} operator reports"));
                    } else {
                        queue.push(Stamped { message: m.data, received: Instant::now() });
                        accepted += 1;
                    }
                }
                Ok(None) => return accepted,
                Err(e) => self.reject(&topic, format!("malformed: {e:?}")),
            }
        }
    }

    /// Takes every message waiting on the subscriptions, keeps the latest
    /// valid one of each kind, and drops (with a log line) malformed ones
    /// (that do not decode), oversized ones and ones with non-finite numbers.
    /// Returns how many valid messages arrived.
    pub fn poll_inputs(&mut self) -> usize {
        let mut accepted = 0;
        while let Some(sub) = &self.pose_sub {
            let taken = sub.take();
            let topic = self.config.topics.robot_pose.clone();
            match taken {
                Ok(Some((m, _))) => {
                    let frame = &self.config.pose_frame;
                    if !m.pose.pose.is_finite() {
                        self.reject(&topic, "non-finite pose".into());
                    } else if !frame.is_empty() && m.header.frame_id.trim_start_matches('/') != frame {
                        let why = format!("pose in frame '{}', not '{frame}'", m.header.frame_id);
                        self.reject(&topic, why);
                    } else {
                        self.inputs.base_pose = Some(Stamped { message: m, received: Instant::now() });
                        accepted += 1;
                    }
                }
                Ok(None) => break,
                Err(e) => self.reject(&topic, format!("malformed: {e:?}")),
            }
        }
        accepted += self.take_transforms(false);
        accepted += self.take_transforms(true);
        accepted += self.take_bodies();
        accepted += self.take_hri_tracked();
        loop {
            match self.joints_sub.take() {
                Ok(Some((m, _))) => {
                    let n = m.position.len();
                    let topic = self.config.topics.joint_states.clone();
                    if n > self.config.max_joints || m.name.len() > self.config.max_joints {
                        self.reject(
                            &topic,
                            format!("{} joints exceed the limit of {}", n.max(m.name.len()), self.config.max_joints),
                        );
                    } else if !m.position.iter().chain(&m.velocity).all(|v| v.is_finite()) {
                        self.reject(&topic, "non-finite joint value".into());
                    } else {
                        let mut m = m;
                        match self.by_name(&mut m) {
                            Ok(()) => {
                                self.inputs.joint_state = Some(Stamped { message: m, received: Instant::now() });
                                accepted += 1;
                            }
                            Err(why) => self.reject(&topic, why),
                        }
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    let topic = self.config.topics.joint_states.clone();
                    self.reject(&topic, format!("malformed: {e:?}"));
                }
            }
        }
        while let Some(sub) = &self.skeleton_sub {
            match sub.take() {
                Ok(Some((m, _))) => {
                    let topic = self.config.topics.skeleton.clone();
                    if m.poses.len() > self.config.max_skeleton_joints {
                        self.reject(
                            &topic,
                            format!("{} joints exceed the limit of {}", m.poses.len(), self.config.max_skeleton_joints),
                        );
                    } else if !m.poses.iter().all(|p| p.is_finite()) {
                        self.reject(&topic, "non-finite joint position".into());
                    } else {
                        let stamped = Stamped { message: m, received: Instant::now() };
                        if self.inputs.skeletons.len() >= MAX_QUEUED_SKELETONS {
                            self.inputs.skeletons.remove(0);
                        }
                        self.inputs.skeletons.push(stamped.clone());
                        self.inputs.skeleton = Some(stamped);
                        accepted += 1;
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    let topic = self.config.topics.skeleton.clone();
                    self.reject(&topic, format!("malformed: {e:?}"));
                }
            }
        }
        while let Some(sub) = &self.camera_sub {
            let taken = sub.take();
            let topic = self.config.topics.camera_image.clone();
            match taken {
                Ok(Some((m, _))) => {
                    if m.data.len() > self.config.max_image_bytes {
                        let why = format!("{} bytes exceed the limit of {}", m.data.len(), self.config.max_image_bytes);
                        self.reject(&topic, why);
                    } else if let Some(why) = m.problem() {
                        self.reject(&topic, why);
                    } else {
                        self.inputs.camera_image = Some(Stamped { message: m, received: Instant::now() });
                        accepted += 1;
                    }
                }
                Ok(None) => break,
                Err(e) => self.reject(&topic, format!("malformed: {e:?}")),
            }
        }
        accepted += self.take_camera();
        accepted += self.take_reports(false);
        accepted += self.take_reports(true);
        accepted += self.take_driver_modes();
        while let Some(sub) = &self.clock_sub {
            let taken = sub.take();
            match taken {
                Ok(Some((m, _))) => {
                    self.inputs.clock = Some(Stamped { message: m, received: Instant::now() });
                    accepted += 1;
                }
                Ok(None) => break,
                Err(e) => {
                    let topic = self.config.topics.clock.clone();
                    self.reject(&topic, format!("malformed: {e:?}"));
                }
            }
        }
        accepted
    }

    /// The configuration the bridge runs with.
    pub fn config(&self) -> &BridgeConfig {
        &self.config
    }

    /// The node, for a driver's own publishers (the cell's outputs).
    pub fn node_mut(&mut self) -> &mut Node {
        &mut self._node
    }

    /// The latest valid inputs, for the consumer to empty its queues.
    pub fn inputs_mut(&mut self) -> &mut Inputs {
        &mut self.inputs
    }

    /// The latest valid inputs.
    pub fn inputs(&self) -> &Inputs {
        &self.inputs
    }

    /// Messages dropped so far, and the log line of the last one.
    pub fn rejected(&self) -> (u64, Option<&str>) {
        (self.rejected, self.last_rejection.as_deref())
    }

    /// Shows `task` to the operator (when there is an operator task topic):
    /// sent when it changes and at most once a second otherwise, so that an
    /// interface that starts late still learns it.
    pub fn announce(&mut self, task: &str) -> Result<(), BridgeError> {
        let Some(publisher) = &self.operator_task_pub else { return Ok(()) };
        let now = Instant::now();
        let due = match &self.announced {
            Some((last, at)) => last != task || now.saturating_duration_since(*at) >= Duration::from_secs(1),
            None => true,
        };
        if due {
            publisher.publish(StringMessage { data: task.to_string() }).map_err(|e| BridgeError::Publish {
                topic: self.config.topics.operator_task.clone(),
                reason: format!("{e:?}"),
            })?;
            self.announced = Some((task.to_string(), now));
        }
        Ok(())
    }

    /// Shows the operator's next task (when there is a topic for it), as
    /// [`RosBridge::announce`] does.
    pub fn announce_next(&mut self, next: &str) -> Result<(), BridgeError> {
        let Some(publisher) = &self.operator_next_pub else { return Ok(()) };
        let now = Instant::now();
        let due = match &self.announced_next {
            Some((last, at)) => last != next || now.saturating_duration_since(*at) >= Duration::from_secs(1),
            None => true,
        };
        if due {
            publisher.publish(StringMessage { data: next.to_string() }).map_err(|e| BridgeError::Publish {
                topic: self.config.topics.operator_next.clone(),
                reason: format!("{e:?}"),
            })?;
            self.announced_next = Some((next.to_string(), now));
        }
        Ok(())
    }

    /// Publishes a command. Non-finite commands are replaced by zeros.
    pub fn publish(&self, commands: &Commands) -> Result<(), BridgeError> {
        let safe;
        let commands = if commands.is_finite() {
            commands
        } else {
            safe = Commands::zero(commands.arm_joint_velocities.len());
            &safe
        };
        let sent = match &self.cmd_vel_pub {
            CmdVelPublisher::Plain(p) => p.publish(commands.base).map_err(|e| format!("{e:?}")),
            CmdVelPublisher::Stamped(p) => p
                .publish(TwistStamped {
                    header: Header { stamp: wall_stamp(), frame_id: self.config.base_frame.clone() },
                    twist: commands.base,
                })
                .map_err(|e| format!("{e:?}")),
        };
        sent.map_err(|reason| BridgeError::Publish { topic: self.config.topics.cmd_vel.clone(), reason })?;
        if !commands.arm_joint_velocities.is_empty() {
            let msg = Float64MultiArray { data: commands.arm_joint_velocities.clone(), ..Default::default() };
            self.arm_pub.publish(msg).map_err(|e| BridgeError::Publish {
                topic: self.config.topics.arm_command.clone(),
                reason: format!("{e:?}"),
            })?;
        }
        if commands.camera_trigger
            && let Some(p) = &self.trigger_pub
        {
            p.publish(StringMessage { data: "localise".into() }).map_err(|e| BridgeError::Publish {
                topic: self.config.topics.camera_trigger.clone(),
                reason: format!("{e:?}"),
            })?;
        }
        Ok(())
    }

    /// Takes the compressed images (kept undecoded: the driver decodes the
    /// one it uses) and the camera intrinsics waiting. Returns how many
    /// arrived.
    fn take_camera(&mut self) -> usize {
        let mut accepted = 0;
        while let Some(sub) = &self.compressed_sub {
            let taken = sub.take();
            let topic = self.config.topics.camera_compressed.clone();
            match taken {
                Ok(Some((m, _))) => {
                    if m.data.len() > self.config.max_image_bytes {
                        let why = format!("{} bytes exceed the limit of {}", m.data.len(), self.config.max_image_bytes);
                        self.reject(&topic, why);
                    } else {
                        self.inputs.camera_compressed = Some(Stamped { message: m, received: Instant::now() });
                        accepted += 1;
                    }
                }
                Ok(None) => break,
                Err(e) => self.reject(&topic, format!("malformed: {e:?}")),
            }
        }
        while let Some(sub) = &self.camera_info_sub {
            let taken = sub.take();
            let topic = self.config.topics.camera_info.clone();
            match taken {
                Ok(Some((m, _))) => {
                    self.inputs.camera_info = Some(Stamped { message: m, received: Instant::now() });
                    accepted += 1;
                }
                Ok(None) => break,
                Err(e) => self.reject(&topic, format!("malformed: {e:?}")),
            }
        }
        accepted
    }

    /// Takes the transforms waiting on `/tf` (or, with `is_static`,
    /// `/tf_static`) into the chain to the base; each complete chain sets
    /// the base pose, as old as its last link. Returns how many messages
    /// set a link of the chain.
    fn take_transforms(&mut self, is_static: bool) -> usize {
        let mut accepted = 0;
        loop {
            let sub = if is_static { &self.tf_static_sub } else { &self.tf_sub };
            let Some(sub) = sub else { return accepted };
            let taken = sub.take();
            let t = &self.config.topics;
            let topic = if is_static { t.tf_static.clone() } else { t.tf.clone() };
            let m = match taken {
                Ok(Some((m, _))) => m,
                Ok(None) => return accepted,
                Err(e) => {
                    self.reject(&topic, format!("malformed: {e:?}"));
                    continue;
                }
            };
            let received = Instant::now();
            if let Some(hri) = self.inputs.hri.as_mut() {
                match hri.take_transforms(&m, is_static, received) {
                    Ok(0) => {}
                    Ok(_) => accepted += 1,
                    Err(why) => self.reject(&topic, why),
                }
            }
            let Some(chain) = self.inputs.tf_chain.as_mut() else { continue };
            let result = chain.take(&m, is_static, received);
            let pose = chain.pose();
            let world = if pose.is_some() { chain.frames()[0].clone() } else { String::new() };
            match result {
                Ok(0) => {}
                Ok(_) => accepted += 1,
                Err(why) => self.reject(&topic, why),
            }
            if let Some(p) = pose {
                let (v, q) = (p.world_from_base.translation.vector, p.world_from_base.rotation);
                let mut message = PoseWithCovarianceStamped {
                    header: Header { stamp: p.stamp, frame_id: world },
                    ..PoseWithCovarianceStamped::default()
                };
                message.pose.pose.position = crate::msg::Point { x: v.x, y: v.y, z: v.z };
                message.pose.pose.orientation = crate::msg::Quaternion { x: q.i, y: q.j, z: q.k, w: q.w };
                self.inputs.base_pose = Some(Stamped { message, received: p.received });
            }
        }
    }

    /// Takes the ROS4HRI tracker's lists of tracked bodies. Returns how
    /// many were kept.
    fn take_hri_tracked(&mut self) -> usize {
        let mut accepted = 0;
        while let Some(sub) = &self.hri_sub {
            let taken = sub.take();
            let topic = self.config.topics.hri_tracked.clone();
            let Some(hri) = self.inputs.hri.as_mut() else { return accepted };
            match taken {
                Ok(Some((m, _))) => match hri.take_tracked(&m) {
                    Ok(()) => accepted += 1,
                    Err(why) => self.reject(&topic, why),
                },
                Ok(None) => break,
                Err(e) => self.reject(&topic, format!("malformed: {e:?}")),
            }
        }
        accepted
    }

    /// Takes the body tracker's messages into their queue (the latest
    /// [`MAX_QUEUED_SKELETONS`]), dropping malformed and oversized ones.
    /// Returns how many were kept.
    fn take_bodies(&mut self) -> usize {
        let mut accepted = 0;
        while let Some(sub) = &self.body_sub {
            let taken = sub.take();
            let topic = self.config.topics.body_tracking.clone();
            match taken {
                Ok(Some((m, _))) => {
                    if m.markers.len() > self.config.max_body_markers {
                        let why =
                            format!("{} markers exceed the limit of {}", m.markers.len(), self.config.max_body_markers);
                        self.reject(&topic, why);
                        continue;
                    }
                    match crate::body_tracking::read(&m, &self.config.body_frames) {
                        Ok(bodies) => {
                            if self.inputs.bodies.len() >= MAX_QUEUED_SKELETONS {
                                self.inputs.bodies.remove(0);
                            }
                            self.inputs.bodies.push(Stamped { message: bodies, received: Instant::now() });
                            accepted += 1;
                        }
                        Err(why) => self.reject(&topic, why),
                    }
                }
                Ok(None) => break,
                Err(e) => self.reject(&topic, format!("malformed: {e:?}")),
            }
        }
        accepted
    }

    /// Takes joint states by the driver's names when the profile names the
    /// arm's joints ([`crate::profile::joints_by_name`]).
    fn by_name(&self, m: &mut JointState) -> Result<(), String> {
        if self.config.arm_joint_names.is_empty() {
            return Ok(());
        }
        crate::profile::joints_by_name(&self.config.arm_joint_names, m)
    }

    /// Takes the arm driver's robot and safety modes. Returns how many arrived.
    fn take_driver_modes(&mut self) -> usize {
        let mut accepted = 0;
        while let Some(sub) = &self.robot_mode_sub {
            match sub.take() {
                Ok(Some((m, _))) => {
                    self.inputs.robot_mode = Some(Stamped { message: m, received: Instant::now() });
                    accepted += 1;
                }
                Ok(None) => break,
                Err(e) => {
                    let topic = self.config.topics.robot_mode.clone();
                    self.reject(&topic, format!("malformed: {e:?}"));
                }
            }
        }
        while let Some(sub) = &self.safety_mode_sub {
            match sub.take() {
                Ok(Some((m, _))) => {
                    self.inputs.safety_mode = Some(Stamped { message: m, received: Instant::now() });
                    accepted += 1;
                }
                Ok(None) => break,
                Err(e) => {
                    let topic = self.config.topics.safety_mode.clone();
                    self.reject(&topic, format!("malformed: {e:?}"));
                }
            }
        }
        accepted
    }

    /// Why the arm's driver does not let the robot move, if it does not: its
    /// robot mode is not `RUNNING` or its safety mode is neither `NORMAL` nor
    /// `REDUCED`, or either has not arrived (only with mode topics). The
    /// driver publishes them on change (latched), so the latest holds until
    /// the next; a driver that dies stops its joint states, which stops the
    /// robot as stale input.
    pub fn driver_fault(&self) -> Option<String> {
        let t = &self.config.topics;
        if !t.robot_mode.is_empty() {
            match &self.inputs.robot_mode {
                None => return Some(format!("no robot mode yet on {}", t.robot_mode)),
                Some(m) if m.message.mode != RobotMode::RUNNING => {
                    return Some(format!("robot mode {} on {}", m.message.name(), t.robot_mode));
                }
                Some(_) => {}
            }
        }
        if !t.safety_mode.is_empty() {
            match &self.inputs.safety_mode {
                None => return Some(format!("no safety mode yet on {}", t.safety_mode)),
                Some(m) if ![SafetyMode::NORMAL, SafetyMode::REDUCED].contains(&m.message.mode) => {
                    return Some(format!("safety mode {} on {}", m.message.name(), t.safety_mode));
                }
                Some(_) => {}
            }
        }
        None
    }

    /// Logs a change of the arm driver's verdict; returns whether it holds the robot.
    fn driver_holds(&mut self) -> bool {
        let fault = self.driver_fault();
        if fault != self.driver_stop {
            match &fault {
                Some(why) => eprintln!("recell-ros: protective stop: {why}"),
                None => eprintln!("recell-ros: the arm's driver reports running and normal again"),
            }
            self.driver_stop = fault;
        }
        self.driver_stop.is_some()
    }

    /// The reason the arm's driver holds the robot now, as last logged.
    pub fn driver_stop(&self) -> Option<&str> {
        self.driver_stop.as_deref()
    }

    /// Acknowledges the tick of time `t` (after its commands).
    fn acknowledge(&self, t: Time) -> Result<(), BridgeError> {
        let Some(p) = &self.tick_pub else { return Ok(()) };
        p.publish(Clock { clock: t })
            .map_err(|e| BridgeError::Publish { topic: self.config.topics.tick.clone(), reason: format!("{e:?}") })
    }
}

/// The base command's publisher: plain or stamped twists.
enum CmdVelPublisher {
    Plain(Publisher<Twist>),
    Stamped(Publisher<TwistStamped>),
}

/// The wall-clock time, for stamped commands.
fn wall_stamp() -> Time {
    let since_epoch = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    Time { sec: since_epoch.as_secs().min(i32::MAX as u64) as i32, nanosec: since_epoch.subsec_nanos() }
}

/// The arm driver's robot-mode and safety-mode subscriptions, each present
/// when its topic is set.
type DriverModeSubscriptions = (Option<Subscription<RobotMode>>, Option<Subscription<SafetyMode>>);

/// The subscriptions to the arm driver's robot and safety modes (when their
/// topics are set): reliable and transient local, keep-last 1, so that the
/// latched mode the driver published before recell started arrives.
fn driver_mode_subscriptions(node: &mut Node, t: &Topics) -> Result<DriverModeSubscriptions, BridgeError> {
    let latched = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 });
    let robot = optional_topic(node, &t.robot_mode, ("ur_dashboard_msgs", "RobotMode"), &latched)?
        .map(|topic| node.create_subscription(&topic, None))
        .transpose()
        .map_err(setup)?;
    let safety = optional_topic(node, &t.safety_mode, ("ur_dashboard_msgs", "SafetyMode"), &latched)?
        .map(|topic| node.create_subscription(&topic, None))
        .transpose()
        .map_err(setup)?;
    Ok((robot, safety))
}

/// Which inputs must be fresh for the controller to run, and how fresh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Freshness {
    /// Largest accepted age of a required input.
    pub max_age: Duration,
    /// Base pose required.
    pub base_pose: bool,
    /// Joint state required.
    pub joint_state: bool,
    /// Skeleton required.
    pub skeleton: bool,
}

impl Freshness {
    /// No input required: the controller judges staleness itself.
    pub fn none() -> Self {
        Self { max_age: Duration::ZERO, base_pose: false, joint_state: false, skeleton: false }
    }

    /// Whether every required input is present and younger than `max_age`.
    pub fn holds(&self, inputs: &Inputs, now: Instant) -> bool {
        let fresh = |age: Option<Duration>| age.is_some_and(|a| a <= self.max_age);
        (!self.base_pose || fresh(inputs.base_pose.as_ref().map(|s| s.age(now))))
            && (!self.joint_state || fresh(inputs.joint_state.as_ref().map(|s| s.age(now))))
            && (!self.skeleton || fresh(inputs.skeleton.as_ref().map(|s| s.age(now))))
    }
}

/// What a control loop did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LoopStats {
    /// Commands published.
    pub published: u64,
    /// Of which zero commands because an input was stale or missing.
    pub stale_stops: u64,
    /// Of which zero commands because the controller asked to stop.
    pub controller_stops: u64,
    /// Messages dropped by validation.
    pub rejected: u64,
    /// Of the published, zero commands because the arm's driver was not
    /// running normally ([`RosBridge::driver_fault`]).
    pub driver_stops: u64,
    /// The longest a tick took, from its inputs read to its command and
    /// acknowledgement published, s.
    pub tick_max_s: f64,
    /// The mean of that time over the ticks, s.
    pub tick_mean_s: f64,
    /// Ticks that took longer than the loop's period.
    pub overruns: u64,
}

/// Installs SIGINT and SIGTERM handlers that raise the returned flag.
pub fn stop_on_signals() -> Result<Arc<AtomicBool>, BridgeError> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&flag)).map_err(setup)?;
    }
    Ok(flag)
}

/// Runs the control loop until `stop` is raised. On the wall clock (no clock
/// topic) it runs the controller on every new input and at least every
/// `1/rate_hz` seconds; with a clock topic (`use_sim_time`) once per new
/// clock value, after every input that arrived before it. It publishes
/// either the controller's command (inputs fresh, controller returned
/// `Some`) or zero velocities (an input stale or missing, or the controller
/// returned `None`, e.g. its safety supervisor said stop), then the tick's
/// acknowledgement. On stop it publishes zero velocities once more and
/// returns.
pub fn run_loop<F>(
    bridge: &mut RosBridge,
    rate_hz: f64,
    freshness: Freshness,
    arm_joints: usize,
    stop: &AtomicBool,
    mut controller: F,
) -> Result<LoopStats, BridgeError>
where
    F: FnMut(&mut Inputs, Instant) -> Option<Commands>,
{
    let sim_time = bridge.clock_sub.is_some();
    let mut last_clock: Option<Time> = None;
    let mut clock_seen: Option<Instant> = None;
    let period = Duration::from_secs_f64(1.0 / rate_hz.max(1.0));
    let mut poll = Poll::new().map_err(setup)?;
    let registry = poll.registry();
    if let Some(sub) = bridge.pose_sub.as_mut() {
        registry.register(sub, Token(0), Interest::READABLE).map_err(setup)?;
    }
    registry.register(&mut bridge.joints_sub, Token(1), Interest::READABLE).map_err(setup)?;
    if let Some(sub) = bridge.skeleton_sub.as_mut() {
        registry.register(sub, Token(2), Interest::READABLE).map_err(setup)?;
    }
    for (k, sub) in [bridge.tf_sub.as_mut(), bridge.tf_static_sub.as_mut()].into_iter().enumerate() {
        if let Some(sub) = sub {
            registry.register(sub, Token(9 + k), Interest::READABLE).map_err(setup)?;
        }
    }
    if let Some(sub) = bridge.body_sub.as_mut() {
        registry.register(sub, Token(11), Interest::READABLE).map_err(setup)?;
    }
    if let Some(sub) = bridge.hri_sub.as_mut() {
        registry.register(sub, Token(14), Interest::READABLE).map_err(setup)?;
    }
    if let Some(sub) = bridge.compressed_sub.as_mut() {
        registry.register(sub, Token(12), Interest::READABLE).map_err(setup)?;
    }
    if let Some(sub) = bridge.camera_info_sub.as_mut() {
        registry.register(sub, Token(13), Interest::READABLE).map_err(setup)?;
    }
    if let Some(sub) = bridge.camera_sub.as_mut() {
        registry.register(sub, Token(3), Interest::READABLE).map_err(setup)?;
    }
    if let Some(sub) = bridge.operator_done_sub.as_mut() {
        registry.register(sub, Token(4), Interest::READABLE).map_err(setup)?;
    }
    if let Some(sub) = bridge.operator_start_sub.as_mut() {
        registry.register(sub, Token(5), Interest::READABLE).map_err(setup)?;
    }
    if let Some(sub) = bridge.clock_sub.as_mut() {
        registry.register(sub, Token(6), Interest::READABLE).map_err(setup)?;
    }
    if let Some(sub) = bridge.robot_mode_sub.as_mut() {
        registry.register(sub, Token(7), Interest::READABLE).map_err(setup)?;
    }
    if let Some(sub) = bridge.safety_mode_sub.as_mut() {
        registry.register(sub, Token(8), Interest::READABLE).map_err(setup)?;
    }
    let mut events = Events::with_capacity(16);
    let mut stats = LoopStats::default();
    let mut tick_total = Duration::ZERO;
    let zero = Commands::zero(arm_joints);
    let mut next_tick = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let timeout = next_tick.saturating_duration_since(Instant::now());
        // A signal (the SIGINT/SIGTERM that raises `stop`) interrupts the
        // wait: go round and look at the flag.
        // With a simulated clock only new messages matter: sleep until one comes.
        let wait = if sim_time { period } else { timeout.min(period) };
        match poll.poll(&mut events, Some(wait)) {
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            other => other.map_err(setup)?,
        }
        let got = bridge.poll_inputs();
        let now = Instant::now();
        if sim_time {
            let clock = bridge.inputs.clock.as_ref().map(|c| c.message.clock);
            if clock.is_none() || clock == last_clock {
                continue;
            }
            // A simulator in lockstep publishes the joint states of every
            // tick before its clock: wait for them (a message of another
            // topic may overtake one of this), at most LOCKSTEP_WAIT.
            let joints_stamp = bridge.inputs.joint_state.as_ref().map(|j| j.message.header.stamp);
            let since = *clock_seen.get_or_insert(now);
            if joints_stamp != clock && now.saturating_duration_since(since) < LOCKSTEP_WAIT {
                continue;
            }
            clock_seen = None;
            last_clock = clock;
        } else {
            if got == 0 && now < next_tick {
                continue;
            }
            if now >= next_tick {
                next_tick = now + period;
            }
        }
        let held = bridge.driver_holds();
        if bridge.inputs.driver_stop != bridge.driver_stop {
            bridge.inputs.driver_stop.clone_from(&bridge.driver_stop);
        }
        let command = if !freshness.holds(&bridge.inputs, now) {
            stats.stale_stops += 1;
            zero.clone()
        } else if held {
            // The controller still sees the tick (and the stop, in
            // `inputs.driver_stop`), but nothing moves.
            stats.driver_stops += 1;
            match controller(&mut bridge.inputs, now) {
                Some(c) => {
                    Commands { base: Twist::default(), arm_joint_velocities: zero.arm_joint_velocities.clone(), ..c }
                }
                None => zero.clone(),
            }
        } else {
            match controller(&mut bridge.inputs, now) {
                Some(c) => c,
                None => {
                    stats.controller_stops += 1;
                    zero.clone()
                }
            }
        };
        bridge.publish(&command)?;
        if let Some(task) = &command.operator_task {
            bridge.announce(task)?;
        }
        if let Some(next) = &command.operator_next {
            bridge.announce_next(next)?;
        }
        if let Some(t) = last_clock.filter(|_| sim_time) {
            bridge.acknowledge(t)?;
        }
        stats.published += 1;
        let took = now.elapsed();
        stats.tick_max_s = stats.tick_max_s.max(took.as_secs_f64());
        tick_total += took;
        stats.overruns += u64::from(took > period);
    }
    stats.tick_mean_s = if stats.published > 0 { tick_total.as_secs_f64() / stats.published as f64 } else { 0.0 };
    bridge.publish(&zero)?;
    stats.published += 1;
    stats.rejected = bridge.rejected().0;
    Ok(stats)
}
