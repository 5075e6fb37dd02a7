//! The simulated cell on ROS 2: the [`SimWorld`] publishes what its
//! sensors measure with ROS 2 topic and type names (the base pose, the arm's
//! joint states, one skeleton `PoseArray` per Kinect frame, the marker
//! camera's images when triggered, the operator's start and done reports)
//! and its clock on `/clock`, and applies the commands it receives
//! (`/cmd_vel`, the arm's joint velocities, the operator display, the camera
//! trigger). It runs in lockstep, as simulators with `use_sim_time` can: it
//! publishes a tick's sensors, then the clock, waits until `recell ros`
//! acknowledges that tick on `/recell/tick`, then applies the commands and
//! steps. So a run controlled over DDS sees the inputs an in-process run
//! sees, whatever the machine's load.

use std::time::{Duration, Instant};

use recell_cell::cell::Cell;
use recell_cell::runtime::{CellOutput, OperatorDisplay, OperatorReport};
use recell_cell::sim_world::SimWorld;
use recell_cell::{SimOptions, executive::report_id};
use recell_nav::Pose2;
use ros2_client::dds::{Context, Node, Publisher, Subscription};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{MessageTypeName, NodeName, NodeOptions, QosProfile};
use serde::Serialize;

use crate::bridge::{BridgeConfig, BridgeError, setup, topic_name};
use crate::cell_driver::{CLOCK_TOPIC, DriverError, TICK_TOPIC, bridge_config};
use crate::msg::{
    Clock, Float64MultiArray, Header, Image, JointState, Pose, PoseArray, PoseWithCovariance,
    PoseWithCovarianceStamped, Quaternion, StringMessage, Time, Twist,
};

/// How long the world waits for `recell ros` to join the graph.
pub const MATCH_TIMEOUT: Duration = Duration::from_secs(60);

/// How long the world waits for `recell ros` to acknowledge a tick.
pub const TICK_TIMEOUT: Duration = Duration::from_secs(10);

/// What a world run did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WorldReport {
    /// Ticks simulated.
    pub ticks: u64,
    /// Simulated time at the end, s.
    pub sim_time_s: f64,
    /// Wall time, s.
    pub wall_time_s: f64,
    /// Images published.
    pub images: u64,
    /// Whether the simulated operator had finished its tasks.
    pub operator_done: bool,
}

fn publish_error<E: std::fmt::Debug>(topic: &str) -> impl Fn(E) -> BridgeError + '_ {
    move |e| BridgeError::Publish { topic: topic.into(), reason: format!("{e:?}") }
}

/// The world's side of the graph: the publishers of a robot's drivers and
/// sensors, and the subscriptions to recell's commands.
struct WorldNode {
    _node: Node,
    config: BridgeConfig,
    pose: Publisher<PoseWithCovarianceStamped>,
    joints: Publisher<JointState>,
    skeleton: Publisher<PoseArray>,
    image: Publisher<Image>,
    clock: Publisher<Clock>,
    started: Publisher<StringMessage>,
    done: Publisher<StringMessage>,
    cmd_vel: Subscription<Twist>,
    arm: Subscription<Float64MultiArray>,
    task: Subscription<StringMessage>,
    next: Subscription<StringMessage>,
    trigger: Subscription<StringMessage>,
    tick: Subscription<Clock>,
}

impl WorldNode {
    /// Waits until recell's node has matched every topic both ways (so that
    /// no tick's message is lost to discovery), at most `timeout`.
    fn wait_matched(&self, timeout: Duration) -> Result<(), BridgeError> {
        let deadline = Instant::now() + timeout;
        let n = &self._node;
        loop {
            let readers = [
                self.pose.get_subscription_count(n),
                self.joints.get_subscription_count(n),
                self.skeleton.get_subscription_count(n),
                self.image.get_subscription_count(n),
                self.clock.get_subscription_count(n),
                self.started.get_subscription_count(n),
                self.done.get_subscription_count(n),
            ];
            let writers = [
                self.cmd_vel.get_publisher_count(n),
                self.arm.get_publisher_count(n),
                self.task.get_publisher_count(n),
                self.next.get_publisher_count(n),
                self.trigger.get_publisher_count(n),
                self.tick.get_publisher_count(n),
            ];
            if readers.iter().chain(&writers).all(|c| *c > 0) {
                // The other side's discovery of ours completes about as fast.
                std::thread::sleep(Duration::from_millis(500));
                return Ok(());
            }
            if Instant::now() > deadline {
                return Err(BridgeError::Setup(format!(
                    "recell ros did not join within {timeout:?} (readers matched {readers:?}, writers {writers:?})"
                )));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn new(config: BridgeConfig) -> Result<Self, BridgeError> {
        let context = Context::from_domain_participant(config.participant()?).map_err(setup)?;
        let name = NodeName::new("/", "recell_world")
            .map_err(|e| BridgeError::Name { name: "recell_world".into(), reason: format!("{e:?}") })?;
        let mut node = context.new_node(name, NodeOptions::new().enable_rosout(false)).map_err(setup)?;
        // The node's event loop keeps its view of the graph (who matched
        // whom) up to date; it ends when the node is dropped.
        let spinner = node.spinner().map_err(setup)?;
        std::thread::spawn(move || futures::executor::block_on(spinner.spin()));
        let qos = QosProfile::publisher_default()
            .reliability_reliable(WhenFull::DEFAULT)
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 64 });
        let t = &config.topics;
        let topic = |name: &str, package: &str, type_name: &str| {
            node.create_topic(&topic_name(name)?, MessageTypeName::new(package, type_name), &qos).map_err(setup)
        };
        let pose_t = topic(&t.robot_pose, "geometry_msgs", "PoseWithCovarianceStamped")?;
        let joints_t = topic(&t.joint_states, "sensor_msgs", "JointState")?;
        let skeleton_t = topic(&t.skeleton, "geometry_msgs", "PoseArray")?;
        let image_t = topic(&t.camera_image, "sensor_msgs", "Image")?;
        let clock_t = topic(CLOCK_TOPIC, "rosgraph_msgs", "Clock")?;
        let started_t = topic(&t.operator_start, "std_msgs", "String")?;
        let done_t = topic(&t.operator_done, "std_msgs", "String")?;
        let cmd_t = topic(&t.cmd_vel, "geometry_msgs", "Twist")?;
        let arm_t = topic(&t.arm_command, "std_msgs", "Float64MultiArray")?;
        let task_t = topic(&t.operator_task, "std_msgs", "String")?;
        let next_t = topic(&t.operator_next, "std_msgs", "String")?;
        let trigger_t = topic(&t.camera_trigger, "std_msgs", "String")?;
        let tick_t = topic(TICK_TOPIC, "rosgraph_msgs", "Clock")?;
        Ok(Self {
            pose: node.create_publisher(&pose_t, None).map_err(setup)?,
            joints: node.create_publisher(&joints_t, None).map_err(setup)?,
            skeleton: node.create_publisher(&skeleton_t, None).map_err(setup)?,
            image: node.create_publisher(&image_t, None).map_err(setup)?,
            clock: node.create_publisher(&clock_t, None).map_err(setup)?,
            started: node.create_publisher(&started_t, None).map_err(setup)?,
            done: node.create_publisher(&done_t, None).map_err(setup)?,
            cmd_vel: node.create_subscription(&cmd_t, None).map_err(setup)?,
            arm: node.create_subscription(&arm_t, None).map_err(setup)?,
            task: node.create_subscription(&task_t, None).map_err(setup)?,
            next: node.create_subscription(&next_t, None).map_err(setup)?,
            trigger: node.create_subscription(&trigger_t, None).map_err(setup)?,
            tick: node.create_subscription(&tick_t, None).map_err(setup)?,
            _node: node,
            config,
        })
    }
}

fn header(t_s: f64, frame_id: &str) -> Header {
    Header { stamp: Time::from_secs(t_s), frame_id: frame_id.into() }
}

fn yaw_pose(p: &Pose2) -> Pose {
    let half = p.heading_rad / 2.0;
    let mut pose = Pose { orientation: Quaternion { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() }, ..Pose::default() };
    pose.position.x = p.position.x;
    pose.position.y = p.position.y;
    pose
}

/// The commands recell sent for the last tick, as the world applies them.
struct Received {
    out: CellOutput,
}

/// Runs the world of `cell` (its seed and faults in `options`) until
/// `until_s` of simulated time, controlled by `recell ros --use-sim-time`
/// over DDS. The cell's `[ros]` section names the topics; the world needs
/// the operator's start topic, the next-task topic and the camera trigger.
pub fn run_world(cell: &Cell, options: &SimOptions, until_s: f64) -> Result<WorldReport, DriverError> {
    let r = &cell.file.ros;
    for (field, topic) in [
        ("ros.operator_start_topic", &r.operator_start_topic),
        ("ros.operator_next_topic", &r.operator_next_topic),
        ("ros.camera_trigger_topic", &r.camera_trigger_topic),
        ("ros.camera_topic", &r.camera_topic),
        ("ros.operator_done_topic", &r.operator_done_topic),
    ] {
        if topic.is_empty() {
            return Err(DriverError::Config { field, message: "the simulated world needs this topic".into() });
        }
    }
    let node = WorldNode::new(bridge_config(cell)?)?;
    node.wait_matched(MATCH_TIMEOUT)?;
    let mut world =
        SimWorld::new(cell, options).map_err(|e| DriverError::Config { field: "cell", message: e.to_string() })?;
    let inst = &cell.instance;
    let arm_joints = world.joint_positions().len();
    let mut received = Received { out: CellOutput::zero(arm_joints) };
    let start = Instant::now();
    let mut last_pose_t = f64::NEG_INFINITY;
    let mut images = 0;
    let mut ticks = 0;
    let t_topics = &node.config.topics;
    while world.time_s() <= until_s {
        world.sense();
        let t = world.time_s();
        // The sensors of this tick, then the clock.
        if let Some(p) = world.sensed_base_pose().filter(|p| p.t_s > last_pose_t) {
            last_pose_t = p.t_s;
            let msg = PoseWithCovarianceStamped {
                header: header(p.t_s, "map"),
                pose: PoseWithCovariance { pose: yaw_pose(&p.value), ..PoseWithCovariance::default() },
            };
            node.pose.publish(msg).map_err(publish_error(&t_topics.robot_pose))?;
        }
        let joints = JointState {
            header: header(t, ""),
            name: (1..=arm_joints).map(|i| format!("joint{i}")).collect(),
            position: world.joint_positions().to_vec(),
            ..JointState::default()
        };
        node.joints.publish(joints).map_err(publish_error(&t_topics.joint_states))?;
        for f in world.skeleton_frames() {
            let poses = f
                .joints
                .iter()
                .map(|p| {
                    let mut pose = Pose::default();
                    (pose.position.x, pose.position.y, pose.position.z) = (p.x, p.y, p.z);
                    pose
                })
                .collect();
            let msg = PoseArray { header: header(f.time_s, &format!("kinect_{}", f.camera)), poses };
            node.skeleton.publish(msg).map_err(publish_error(&t_topics.skeleton))?;
        }
        if let Some((t_image, image, _)) = world.camera_image() {
            let msg = Image {
                header: header(*t_image, "camera"),
                height: image.height as u32,
                width: image.width as u32,
                encoding: "mono8".into(),
                is_bigendian: 0,
                step: image.width as u32,
                data: image.data.clone(),
            };
            node.image.publish(msg).map_err(publish_error(&t_topics.camera_image))?;
            images += 1;
        }
        for report in world.operator_reports() {
            let (publisher, topic, id) = match report {
                OperatorReport::Started(id) => (&node.started, &t_topics.operator_start, id),
                OperatorReport::Done(id) => (&node.done, &t_topics.operator_done, id),
            };
            publisher.publish(StringMessage { data: id.clone() }).map_err(publish_error(topic))?;
        }
        let stamp = Time::from_secs(t);
        node.clock.publish(Clock { clock: stamp }).map_err(publish_error(CLOCK_TOPIC))?;
        // recell's commands for this tick.
        wait_for_tick(&node, stamp, inst, &mut received)?;
        world.apply(&received.out).map_err(|e| DriverError::Config { field: "cell", message: e.to_string() })?;
        received.out.camera_trigger = false;
        ticks += 1;
    }
    Ok(WorldReport {
        ticks,
        sim_time_s: world.time_s(),
        wall_time_s: start.elapsed().as_secs_f64(),
        images,
        operator_done: world.operator_done(),
    })
}

/// Takes recell's messages until the acknowledgement of `stamp`; keeps the
/// latest command, display and any camera trigger.
fn wait_for_tick(
    node: &WorldNode,
    stamp: Time,
    inst: &recell_plan::Instance,
    received: &mut Received,
) -> Result<(), DriverError> {
    let deadline = Instant::now() + TICK_TIMEOUT;
    loop {
        // The acknowledgement first: recell sends it after the tick's other
        // messages, which are then already received.
        let mut acknowledged = false;
        while let Ok(Some((m, _))) = node.tick.take() {
            acknowledged |= m.clock == stamp;
        }
        while let Ok(Some((m, _))) = node.cmd_vel.take() {
            received.out.base_v_m_s = m.linear.x;
            received.out.base_omega_rad_s = m.angular.z;
        }
        while let Ok(Some((m, _))) = node.arm.take() {
            let n = m.data.len().min(received.out.arm_joint_velocities.len());
            received.out.arm_joint_velocities[..n].copy_from_slice(&m.data[..n]);
        }
        while let Ok(Some((m, _))) = node.task.take() {
            let id = report_id(&m.data);
            received.out.display.current = inst.task_index(id);
        }
        while let Ok(Some((m, _))) = node.next.take() {
            let (id, ready) = match m.data.strip_suffix(" ready") {
                Some(id) => (id, true),
                None => (m.data.as_str(), false),
            };
            received.out.display =
                OperatorDisplay { next: inst.task_index(id), may_start: ready, ..received.out.display };
        }
        while let Ok(Some(_)) = node.trigger.take() {
            received.out.camera_trigger = true;
        }
        if acknowledged {
            return Ok(());
        }
        if Instant::now() > deadline {
            return Err(DriverError::Config {
                field: "ros",
                message: format!(
                    "recell ros did not acknowledge the tick at {:.3} s within {TICK_TIMEOUT:?}",
                    stamp.as_secs()
                ),
            });
        }
        std::thread::sleep(Duration::from_micros(50));
    }
}
