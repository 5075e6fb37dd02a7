//! The ROS 2 driver of the cell runtime: the bridge's inputs become the
//! runtime's [`CellInput`], its [`CellOutput`] becomes the bridge's
//! commands. Nothing of the cell's logic is here: the same
//! [`CellRuntime`] runs in the simulator.
//!
//! Times: on the wall clock an input's time is its arrival; with
//! `ros.use_sim_time` the simulator's `/clock` drives the ticks and the
//! messages' header stamps are the inputs' times, so that DDS latency on a
//! loaded machine cannot turn into stale inputs. Skeletons come as one
//! `PoseArray` per camera and frame, their `header.frame_id` naming the
//! camera (`kinect_<i>`, the cell's i-th Kinect) or, for anything else, the
//! world frame. A plan the runtime asks for is solved on a worker thread on
//! the wall clock and inline with a simulated clock (which waits for it).

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::mpsc;
use std::time::Instant;

use nalgebra::{Isometry3, Point3};
use recell_cell::cell::{CameraTransport, PoseDriver, SkeletonDriver};
use recell_cell::log::{CellLog, CellRecorder, RecordingForm};
use recell_cell::replan::PlanReply;
use recell_cell::ros_outputs::{RosOutputs, tf_static};
use recell_cell::runtime::{CameraImage, CellInput, OperatorInterface, OperatorReport, RuntimeOptions, Stamped};
use recell_cell::{Cell, CellMetrics, CellOutput, CellRuntime, RobotPhase};
use recell_core::skeleton::{JOINT_COUNT, SkeletonFrame, TrackingState};
use recell_nav::Pose2;
use recell_plan::Schedule;
use recell_vision::{CameraModel, GrayImage};
use serde::Serialize;
use thiserror::Error;

use crate::body_tracking::OperatorTracker;
use crate::bridge::{BridgeConfig, BridgeError, Commands, Freshness, Inputs, LoopStats, RosBridge, run_loop};
use crate::msg::{Header, Twist, Vector3};
use crate::outputs::{OutputPublishers, shift, shift_outputs};
use crate::pose_source::StandingRule;
use crate::ros4hri::HriOperator;

/// Why the cell could not run over ROS 2.
#[derive(Debug, Error)]
pub enum DriverError {
    /// A cell setting the bridge cannot use.
    #[error("{field}: {message}")]
    Config {
        /// The cell field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The runtime could not be built.
    #[error(transparent)]
    Setup(#[from] recell_cell::SetupError),
    /// DDS failed.
    #[error(transparent)]
    Bridge(#[from] BridgeError),
    /// The recording could not be written.
    #[error("recording: {0}")]
    Recording(#[from] recell_io::recording::RecordingError),
}

/// The topics prefix of the simulator's clock and of the tick acknowledgement.
pub const CLOCK_TOPIC: &str = "/clock";
/// Where each finished tick is acknowledged with `ros.use_sim_time`.
pub const TICK_TOPIC: &str = "/recell/tick";

/// The bridge configuration of a cell's `[ros]` section.
pub fn bridge_config(cell: &Cell) -> Result<BridgeConfig, DriverError> {
    let r = &cell.file.ros;
    let networks = r
        .interfaces
        .iter()
        .map(|a| {
            a.parse().map_err(|_| DriverError::Config {
                field: "ros.interfaces",
                message: format!("'{a}' is not an IP address"),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let peers = r
        .peers
        .iter()
        .map(|a| {
            a.parse().map_err(|_| DriverError::Config {
                field: "ros.peers",
                message: format!("'{a}' is not an IPv4 address"),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut config = BridgeConfig { domain_id: r.domain_id, networks, peers, ..BridgeConfig::default() };
    crate::profile::apply(&mut config, r, &cell.file.robot.arm)?;
    let body_tracker = matches!(r.skeleton, SkeletonDriver::AzureKinect | SkeletonDriver::Ros4hri);
    if body_tracker && r.body_frames.len() > cell.file.kinects.len() {
        return Err(DriverError::Config {
            field: "ros.body_frames",
            message: format!(
                "names {} cameras, but the cell has {} [[kinect]] to place them",
                r.body_frames.len(),
                cell.file.kinects.len()
            ),
        });
    }
    let t = &mut config.topics;
    match r.camera_transport {
        CameraTransport::Raw => t.camera_image = r.camera_topic.clone(),
        CameraTransport::Compressed if !r.camera_topic.is_empty() => {
            t.camera_compressed = format!("{}/compressed", r.camera_topic.trim_end_matches('/'));
        }
        CameraTransport::Compressed => {}
    }
    if !r.camera_info_topic.is_empty() {
        let refuse = |message: String| DriverError::Config { field: "ros.camera_info_topic", message };
        if r.camera_topic.is_empty() {
            return Err(refuse("there is no camera: camera_topic is empty".into()));
        }
        if cell.file.robot.camera.model != "bundled" {
            let model = &cell.file.robot.camera.model;
            return Err(refuse(format!(
                "the cell gives the camera model (robot.camera.model = '{model}'): one or the other"
            )));
        }
        t.camera_info = r.camera_info_topic.clone();
    }
    t.camera_trigger = r.camera_trigger_topic.clone();
    if !r.operator_done_topic.is_empty() {
        t.operator_done = r.operator_done_topic.clone();
        t.operator_task = r.operator_task_topic.clone();
        t.operator_start = r.operator_start_topic.clone();
        t.operator_next = r.operator_next_topic.clone();
    }
    if r.use_sim_time {
        t.clock = CLOCK_TOPIC.into();
        t.tick = TICK_TOPIC.into();
    }
    Ok(config)
}

/// The operator interface a cell's `[ros]` section describes.
pub fn operator_interface(cell: &Cell) -> OperatorInterface {
    let r = &cell.file.ros;
    if r.operator_done_topic.is_empty() {
        OperatorInterface::ByPlan
    } else if r.operator_start_topic.is_empty() {
        OperatorInterface::DoneReports
    } else {
        OperatorInterface::StartAndDoneReports
    }
}

/// What a run over ROS 2 did.
#[derive(Debug, Clone, Serialize)]
pub struct RosRunReport {
    /// The bridge loop's counts.
    pub stats: LoopStats,
    /// The runtime's figures.
    pub metrics: CellMetrics,
    /// Where the robot was in the plan at the end.
    pub phase: RobotPhase,
    /// The robot's status text.
    pub status: String,
    /// Wall time of the run, s.
    pub wall_time_s: f64,
    /// Why the arm's driver held the robot at the end, if it did.
    pub driver_stop: Option<String>,
    /// The log: events, tasks and detections (the samples are only in the
    /// recording).
    #[serde(skip)]
    pub log: CellLog,
}

/// The skeleton camera a `frame_id` names: `kinect_<i>`, else the world
/// frame (index `kinects`).
fn camera_index(frame_id: &str, kinects: usize) -> usize {
    frame_id.strip_prefix("kinect_").and_then(|i| i.parse::<usize>().ok()).filter(|i| *i < kinects).unwrap_or(kinects)
}

/// Waits until the camera's `camera_info` arrives (or `stop` is raised:
/// None) and returns its camera model; a `camera_info` that does not fit
/// is an error naming the field.
fn wait_camera_info(bridge: &mut RosBridge, stop: &AtomicBool) -> Result<Option<CameraModel>, DriverError> {
    let topic = bridge.config().topics.camera_info.clone();
    eprintln!("recell-ros: waiting for the camera's intrinsics on {topic}");
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        bridge.poll_inputs();
        if let Some(info) = bridge.inputs_mut().camera_info.take() {
            let model = crate::camera_in::camera_model(&info.message).map_err(|e| DriverError::Config {
                field: "ros.camera_info_topic",
                message: format!("{topic}: {e}"),
            })?;
            return Ok(Some(model));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    Ok(None)
}

/// How often the cell's state goes out on `/tf`, `/diagnostics` and the
/// safety markers, Hz.
pub const OUTPUT_RATE_HZ: f64 = 10.0;

/// Runs the cell's `schedule` on ROS 2 until `stop` is raised. Writes the
/// recording (path and form) to `recording` when given; `on_tick` sees the
/// runtime after every tick, with the tick's commands (its new events:
/// [`CellRuntime::take_new_events`]). Publishes the cell's state
/// ([`crate::outputs`]) at [`OUTPUT_RATE_HZ`], stamped on the wall clock's
/// epoch (on the simulator's clock with `use_sim_time`).
pub fn run_cell(
    cell: &Cell,
    schedule: &Schedule,
    recording: Option<(&Path, RecordingForm)>,
    stop: &AtomicBool,
    mut on_tick: impl FnMut(&mut CellRuntime, &CellOutput),
) -> Result<RosRunReport, DriverError> {
    let config = bridge_config(cell)?;
    let sim_time = cell.file.ros.use_sim_time;
    let mut bridge = RosBridge::new(config)?;
    // The camera's intrinsics from its camera_info, before the cell starts.
    let with_camera_info;
    let cell = if cell.file.ros.camera_info_topic.is_empty() {
        cell
    } else {
        let Some(model) = wait_camera_info(&mut bridge, stop)? else {
            return Err(DriverError::Config {
                field: "ros.camera_info_topic",
                message: "stopped before any arrived".into(),
            });
        };
        with_camera_info = Cell { camera: model, ..cell.clone() };
        &with_camera_info
    };
    let mut options = RuntimeOptions::for_cell(cell, operator_interface(cell));
    // A shift on the robot lasts hours: the samples go to the recording
    // (`--record`), not into memory, where the log would grow all day and
    // each growth of its buffer would copy it within one tick.
    options.keep_samples = false;
    // The cell's Kinects, then the world frame for trackers that publish in it.
    options.skeleton_cameras.push(Isometry3::identity());
    let kinects = cell.file.kinects.len();
    options.settings = serde_json::json!({ "cell": cell.file, "source": cell.source, "mode": "ros" });
    let mut runtime = CellRuntime::new(cell, schedule, options)?;
    if let Some((path, form)) = recording {
        let log = runtime.log();
        let tf_static = tf_static(cell, 0.0);
        runtime.record_to(CellRecorder::create(path, form, &log.settings, &log.scene, &log.planned, &tf_static)?);
    }
    // The runtime's clock starts at zero; ROS tools want the epoch's.
    let epoch_offset_ns = if sim_time {
        0
    } else {
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64)
    };
    let mut publishers = OutputPublishers::new(bridge.node_mut(), OUTPUT_RATE_HZ)?;
    let mut fixed = tf_static(cell, 0.0);
    for t in &mut fixed.transforms {
        shift(&mut t.header.stamp, epoch_offset_ns);
    }
    publishers.publish_static(fixed)?;
    let mut output_error: Option<BridgeError> = None;
    let arm_joints = runtime.agent().chain().dof() + usize::from(cell.file.robot.lock_joint > 0);
    let start = Instant::now();
    let wall_s = |at: Instant| at.saturating_duration_since(start).as_secs_f64();
    let stamp_s = |header: &Header, received: Instant| {
        if sim_time { header.stamp.as_secs() } else { wall_s(received) }
    };
    let mut joints: Vec<f64> = Vec::new();
    let mut frames: Vec<SkeletonFrame> = Vec::new();
    let mut reports: Vec<OperatorReport> = Vec::new();
    let (mut read_done, mut read_starts) = (0usize, 0usize);
    let mut last_image: Option<Instant> = None;
    let mut image_wanted: Option<Instant> = None;
    let compressed_topic = bridge.config().topics.camera_compressed.clone();
    let mut gray = GrayImage { width: 0, height: 0, data: Vec::new() };
    let mut reply: Option<PlanReply> = None;
    let mut solving: Option<mpsc::Receiver<PlanReply>> = None;
    // A pose published on change (AMCL) ages from the base's first motion after it.
    let mut standing = (cell.file.ros.pose == PoseDriver::Amcl).then(StandingRule::default);
    let body_cameras = cell.file.kinects.iter().take(cell.file.ros.body_frames.len());
    let bench = &cell.file.workbench;
    let workstation = Point3::new(bench.center_m[0], bench.center_m[1], bench.height_m);
    let world_from_body_cameras: Vec<Isometry3<f64>> = body_cameras.map(|k| k.world_from_camera()).collect();
    let mut hri_operator = HriOperator::new(world_from_body_cameras.clone(), workstation);
    let mut tracker = OperatorTracker::new(world_from_body_cameras, workstation);
    let stats = run_loop(
        &mut bridge,
        cell.file.ros.rate_hz,
        Freshness::none(),
        arm_joints,
        stop,
        |inputs: &mut Inputs, now| {
            let t = match (&inputs.clock, sim_time) {
                (Some(c), true) => c.message.clock.as_secs(),
                _ => wall_s(now),
            };
            let base_pose = inputs.base_pose.as_ref().map(|p| {
                let pose = &p.message.pose.pose;
                let taken_s = stamp_s(&p.message.header, p.received);
                Stamped {
                    t_s: standing.as_mut().map_or(taken_s, |rule| rule.pose_time(taken_s, t)),
                    value: Pose2::new(pose.position.x, pose.position.y, pose.yaw()),
                }
            });
            let joint_positions = inputs.joint_state.as_ref().map(|j| {
                joints.clear();
                joints.extend_from_slice(&j.message.position);
                stamp_s(&j.message.header, j.received)
            });
            frames.clear();
            for s in inputs.skeletons.drain(..) {
                if s.message.poses.len() != JOINT_COUNT {
                    continue;
                }
                let mut points = [Point3::origin(); JOINT_COUNT];
                for (p, pose) in points.iter_mut().zip(&s.message.poses) {
                    *p = Point3::new(pose.position.x, pose.position.y, pose.position.z);
                }
                frames.push(SkeletonFrame {
                    time_s: stamp_s(&s.message.header, s.received),
                    camera: camera_index(&s.message.header.frame_id, kinects) as u32,
                    joints: points,
                    states: [TrackingState::Tracked; JOINT_COUNT],
                });
            }
            for b in inputs.bodies.drain(..) {
                let time_s = if sim_time { b.message.stamp.as_secs() } else { wall_s(b.received) };
                frames.extend(tracker.frames(&b.message, time_s));
            }
            if let Some(hri) = inputs.hri.as_ref() {
                let time_of = |stamp: crate::msg::Time, received| {
                    if sim_time { stamp.as_secs() } else { wall_s(received) }
                };
                hri_operator.frames(hri, time_of, &mut frames);
            }
            let mut image_t = None;
            // A compressed image is decoded only while the runtime waits for
            // one, and only one that arrived after it asked.
            if let Some(image) = inputs
                .camera_compressed
                .as_ref()
                .filter(|i| image_wanted.is_some_and(|asked| i.received >= asked) && Some(i.received) != last_image)
            {
                last_image = Some(image.received);
                let (w, h) = (cell.camera.width, cell.camera.height);
                match crate::camera_in::decode(&image.message, w, h) {
                    Ok(decoded) => {
                        gray = decoded;
                        image_t = Some(stamp_s(&image.message.header, image.received));
                        image_wanted = None;
                    }
                    Err(e) => eprintln!("recell-ros: dropped an image on {compressed_topic}: {e}"),
                }
            }
            if let Some(image) = inputs.camera_image.as_ref().filter(|i| Some(i.received) != last_image) {
                last_image = Some(image.received);
                if let Some(data) = image.message.to_gray() {
                    gray =
                        GrayImage { width: image.message.width as usize, height: image.message.height as usize, data };
                    image_t = Some(stamp_s(&image.message.header, image.received));
                }
            }
            reports.clear();
            for s in inputs.operator_starts.iter().skip(read_starts) {
                reports.push(OperatorReport::Started(s.message.clone()));
            }
            read_starts = inputs.operator_starts.len();
            for r in inputs.operator_reports.iter().skip(read_done) {
                reports.push(OperatorReport::Done(r.message.clone()));
            }
            read_done = inputs.operator_reports.len();
            if let Some(rx) = &solving
                && let Ok(r) = rx.try_recv()
            {
                reply = Some(r);
                solving = None;
            }
            let input = CellInput {
                t_s: t,
                base_pose,
                joint_positions: joint_positions.map(|t_s| Stamped { t_s, value: joints.as_slice() }),
                skeletons: &frames,
                image: image_t.map(|t_s| CameraImage { t_s, image: &gray, true_base_pose: None }),
                reports: &reports,
                gazed_zone: None,
                plan: reply.as_ref(),
                truth: None,
                driver_stop: inputs.driver_stop.as_deref(),
            };
            let out = runtime.tick(&input);
            if out.camera_trigger {
                image_wanted = Some(now);
            }
            if let Some(rule) = standing.as_mut() {
                rule.commanded(t, out.base_v_m_s, out.base_omega_rad_s);
            }
            reply = None;
            if publishers.due(now) {
                let mut outputs = RosOutputs::of(&runtime.state());
                shift_outputs(&mut outputs, epoch_offset_ns);
                if let Err(e) = publishers.publish(outputs, now) {
                    output_error.get_or_insert(e);
                }
            }
            if out.plan_request
                && solving.is_none()
                && let Some(request) = runtime.plan_request()
            {
                if sim_time {
                    reply = Some(request.solve());
                } else {
                    let request = request.clone();
                    let (tx, rx) = mpsc::channel();
                    std::thread::spawn(move || {
                        let _ = tx.send(request.solve());
                    });
                    solving = Some(rx);
                }
            }
            on_tick(&mut runtime, &out);
            let inst = &cell.instance;
            let next = out.display.next.map_or(String::new(), |k| {
                if out.display.may_start { format!("{} ready", inst.tasks[k].id) } else { inst.tasks[k].id.clone() }
            });
            Some(Commands {
                base: Twist {
                    linear: Vector3 { x: out.base_v_m_s, y: 0.0, z: 0.0 },
                    angular: Vector3 { x: 0.0, y: 0.0, z: out.base_omega_rad_s },
                },
                arm_joint_velocities: out.arm().to_vec(),
                operator_task: Some(runtime.display_text(&out.display).unwrap_or_default()),
                operator_next: Some(next),
                camera_trigger: out.camera_trigger,
                tick: None,
            })
        },
    )?;
    if let Some(e) = output_error {
        return Err(e.into());
    }
    let phase = runtime.agent().phase();
    let status = runtime.agent().status();
    let run = runtime.finish()?;
    Ok(RosRunReport {
        stats,
        metrics: run.metrics,
        phase,
        status,
        wall_time_s: wall_s(Instant::now()),
        driver_stop: bridge.driver_stop().map(str::to_string),
        log: run.log,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skeleton_frames_name_their_camera() {
        assert_eq!(camera_index("kinect_0", 2), 0);
        assert_eq!(camera_index("kinect_1", 2), 1);
        // Unknown cameras and the world frame map to the world source.
        assert_eq!(camera_index("kinect_2", 2), 2);
        assert_eq!(camera_index("world", 2), 2);
        assert_eq!(camera_index("", 2), 2);
    }

    #[test]
    fn the_cells_ros_section_sets_the_bridge() {
        let mut cell = Cell::bundled().unwrap();
        let c = bridge_config(&cell).unwrap();
        assert_eq!(c.topics.operator_done, "/cell/operator_done");
        assert!(c.topics.clock.is_empty() && c.topics.tick.is_empty());
        assert_eq!(operator_interface(&cell), OperatorInterface::DoneReports);
        cell.file.ros.use_sim_time = true;
        cell.file.ros.operator_start_topic = "/cell/operator_start".into();
        let c = bridge_config(&cell).unwrap();
        assert_eq!((c.topics.clock.as_str(), c.topics.tick.as_str()), (CLOCK_TOPIC, TICK_TOPIC));
        assert_eq!(operator_interface(&cell), OperatorInterface::StartAndDoneReports);
        cell.file.ros.operator_done_topic.clear();
        assert_eq!(operator_interface(&cell), OperatorInterface::ByPlan);
        cell.file.ros.interfaces = vec!["lo".into()];
        assert!(bridge_config(&cell).unwrap_err().to_string().contains("ros.interfaces"));
    }

    #[test]
    fn a_ros4hri_tracker_needs_a_kinect_per_camera_frame() {
        let mut cell = Cell::bundled().unwrap();
        cell.file.ros.skeleton = SkeletonDriver::Ros4hri;
        let kinects = cell.file.kinects.len();
        cell.file.ros.body_frames = (0..kinects).map(|k| format!("camera_{k}_color_optical_frame")).collect();
        let c = bridge_config(&cell).unwrap();
        assert_eq!((c.topics.hri_tracked.as_str(), c.body_frames.len()), ("/humans/bodies/tracked", kinects));
        cell.file.ros.body_frames.push("one_too_many".into());
        let e = bridge_config(&cell).unwrap_err().to_string();
        assert!(e.starts_with("ros.body_frames") && e.contains(&format!("{kinects} [[kinect]]")), "{e}");
    }
}
