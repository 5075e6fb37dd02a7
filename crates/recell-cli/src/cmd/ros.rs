//! `recell ros --cell cell.toml`: the cell's executive on real robots over
//! ROS 2 (DDS through RustDDS; no ROS installation). It subscribes to the
//! base pose, the arm's joint states and the operator's skeleton, runs the
//! same robot agent (navigation, arm control law, SSM supervisors) as the
//! simulator, and publishes `/cmd_vel` and the arm's joint velocities; zero
//! on stale input, on a supervisor stop and on SIGINT/SIGTERM.
//!
//! The arm localises on the pack from the marker camera's images
//! (`ros.camera_topic`, `sensor_msgs/Image`): the first image that arrives
//! after the robot asked, through the same detector and pose estimate as in
//! the simulator. Without a camera topic it localises from the base pose and
//! the cell's calibrated `world_from_pack`. The operator's interface shows
//! the operator's current task (`ros.operator_task_topic`) and reports it
//! done (`ros.operator_done_topic`, [`HumanByReports`]); without one the
//! operator's tasks count as done at their planned times ([`HumanByPlan`]).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use nalgebra::Point3;
use recell_arm::Verdict;
use recell_cell::cell::world_from_base;
use recell_cell::executive::base_operator_distance;
use recell_cell::localise::localise_in_image;
use recell_cell::log::{CellMetrics, CellRecorder, CellSample, DetectionRecord, TaskRecord};
use recell_cell::run::{planned_records, static_scene};
use recell_cell::{Dispatcher, HumanByPlan, HumanByReports, Localisation, Perception, RobotAgent, plan};
use recell_core::skeleton::{
    FusedSkeleton, JOINT_COUNT, OperatorCapsules, SkeletonFrame, TrackingState, body_capsules,
};
use recell_nav::Pose2;
use recell_ros::msg::{Twist, Vector3};
use recell_ros::{BridgeConfig, Commands, Freshness, Inputs, RosBridge, run_loop, stop_on_signals};
use recell_vision::{Detector, DetectorParams, GrayImage};
use serde_json::json;

use super::cell::load_cell;
use crate::output::{Output, bad_input};

/// Arguments of `recell ros`.
#[derive(Debug, Args)]
pub struct RosArgs {
    /// The cell file (default: the bundled Chevrolet Bolt cell).
    #[arg(long)]
    pub cell: Option<PathBuf>,
    /// Stop after this many seconds (default: until SIGINT/SIGTERM or the plan is done).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Record the run to this MCAP file.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Only the first N tasks of the plan.
    #[arg(long)]
    pub tasks: Option<usize>,
}

/// The operator from a skeleton `PoseArray` (one pose per Kinect joint, in
/// `JointType` order, world frame), aged by its arrival time.
fn operator_from(
    inputs: &Inputs,
    now: Instant,
    t_s: f64,
    body: &recell_core::skeleton::BodyProfile,
) -> OperatorCapsules {
    let Some(s) = &inputs.skeleton else { return OperatorCapsules::none(f64::NEG_INFINITY) };
    if s.message.poses.len() != JOINT_COUNT {
        return OperatorCapsules::none(f64::NEG_INFINITY);
    }
    let mut joints = [Point3::origin(); JOINT_COUNT];
    for (j, p) in joints.iter_mut().zip(&s.message.poses) {
        *j = Point3::new(p.position.x, p.position.y, p.position.z);
    }
    let frame = SkeletonFrame {
        time_s: t_s - s.age(now).as_secs_f64(),
        camera: 0,
        joints,
        states: [TrackingState::Tracked; JOINT_COUNT],
    };
    body_capsules(&FusedSkeleton::from_single(&frame), body)
}

/// The camera image for a localisation the robot asked for at `asked`: the
/// newest image if it arrived since then and is at most `max_age` old, in
/// grey levels; None while one may still come (up to `max_age` after the
/// request); an error once none did.
fn camera_image(
    inputs: &Inputs,
    asked: Instant,
    now: Instant,
    max_age: Duration,
    topic: &str,
) -> Option<Result<GrayImage, String>> {
    match &inputs.camera_image {
        Some(image) if image.received >= asked && image.age(now) <= max_age => {
            let m = &image.message;
            Some(match m.to_gray() {
                Some(data) => Ok(GrayImage { width: m.width as usize, height: m.height as usize, data }),
                None => Err(format!("unreadable image on {topic}: {}", m.problem().unwrap_or_default())),
            })
        }
        _ if now.saturating_duration_since(asked) < max_age => None,
        Some(_) => Some(Err(format!("no camera image on {topic} since the robot asked"))),
        None => Some(Err(format!("no camera image on {topic}"))),
    }
}

/// How the executive learns the operator's progress.
enum OperatorSide {
    /// No operator interface: by the plan's times.
    ByPlan(HumanByPlan),
    /// The operator reports; `read` reports taken so far.
    ByReports { human: HumanByReports, read: usize },
}

/// Runs `recell ros`.
pub fn run(args: RosArgs, out: &Output) -> anyhow::Result<()> {
    let mut cell = load_cell(args.cell.as_deref())?;
    if let Some(n) = args.tasks {
        cell = cell.with_first_tasks(n).map_err(super::cell::cell_error)?;
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(bad_input(format!("--duration: expected a positive number of seconds, got {d}")));
    }
    let f = &cell.file;
    let networks = f
        .ros
        .interfaces
        .iter()
        .map(|a| a.parse().map_err(|_| bad_input(format!("ros.interfaces: '{a}' is not an IP address"))))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut config = BridgeConfig { domain_id: f.ros.domain_id, networks, ..BridgeConfig::default() };
    config.topics.camera_image = f.ros.camera_topic.clone();
    if !f.ros.operator_done_topic.is_empty() {
        config.topics.operator_done = f.ros.operator_done_topic.clone();
        config.topics.operator_task = f.ros.operator_task_topic.clone();
    }
    out.status(&format!("ros: joining domain {} on {:?}", config.domain_id, config.networks));
    let mut bridge = RosBridge::new(config).context("joining the ROS 2 graph")?;
    let stop = stop_on_signals().context("installing the signal handlers")?;
    if let Some(d) = args.duration {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_secs_f64(d));
            stop.store(true, Ordering::Relaxed);
        });
    }
    let schedule = plan(&cell);
    let arm: recell_kin::Robot = f.robot.arm.parse().map_err(|e| bad_input(format!("robot.arm: {e}")))?;
    let full_dof = arm.home().len();
    let locked = f.robot.lock_joint;
    let q_home = cell.arm_home().map_err(bad_input)?;
    let mut agent = RobotAgent::new(&cell, &q_home).map_err(|e| anyhow::anyhow!(e))?;
    let mut dispatch = Dispatcher::new(&cell.instance, &schedule);
    let mut operator_side = if f.ros.operator_done_topic.is_empty() {
        OperatorSide::ByPlan(HumanByPlan::new(&cell.instance, &schedule))
    } else {
        OperatorSide::ByReports { human: HumanByReports::new(), read: 0 }
    };
    let mut refused_reports = 0usize;
    let planned = planned_records(&cell, &schedule);
    let settings = json!({ "cell": f, "source": cell.source, "mode": "ros" });
    let mut recorder = match &args.record {
        Some(p) => Some(
            CellRecorder::create(p, &settings, &static_scene(&cell), &planned)
                .with_context(|| format!("creating {}", p.display()))?,
        ),
        None => None,
    };
    let world_from_pack = cell.world_from_pack();
    let mut detector = Detector::new(cell.markers.dictionary, DetectorParams::default())
        .map_err(|e| bad_input(format!("markers.dictionary: {e}")))?;
    let max_image_age = Duration::from_secs_f64(f.ros.max_image_age_s);
    // The task the robot asked to localise for, and when it first asked.
    let mut localise_asked: Option<(usize, Instant)> = None;
    let (mut localisations, mut localisation_failures) = (0usize, 0usize);
    let base_radius = recell_sim::base::BaseModel::by_name(&f.robot.base).map_or(0.3, |b| b.radius_m);
    let inst = &cell.instance;
    let freshness = Freshness {
        max_age: Duration::from_secs_f64(f.ros.max_input_age_s),
        base_pose: true,
        joint_state: true,
        skeleton: true,
    };
    let start = Instant::now();
    let mut last_t = 0.0;
    let mut next_sample = 0.0;
    let mut q = vec![0.0; q_home.len()];
    let mut events = Vec::new();
    let mut executed: Vec<TaskRecord> = Vec::new();
    let mut min_separation = f64::INFINITY;
    let mut record_error: Option<anyhow::Error> = None;
    let stats = run_loop(&mut bridge, f.ros.rate_hz, freshness, full_dof, &stop, |inputs, now| {
        let t = now.duration_since(start).as_secs_f64();
        let dt = (t - last_t).clamp(1e-3, 0.05);
        last_t = t;
        let pose = inputs.base_pose.as_ref().map(|p| {
            let pose = &p.message.pose.pose;
            Pose2::new(pose.position.x, pose.position.y, pose.yaw())
        })?;
        let joints = &inputs.joint_state.as_ref()?.message.position;
        if joints.len() < full_dof {
            return None;
        }
        let mut k = 0;
        for (i, v) in joints.iter().take(full_dof).enumerate() {
            if i + 1 != locked {
                q[k] = *v;
                k += 1;
            }
        }
        let operator = operator_from(inputs, now, t, &f.operator.body);
        let event = |kind: &str, task: Option<usize>, detail: String| recell_cell::Event {
            t_s: t,
            kind: kind.into(),
            task: task.map(|k| inst.tasks[k].id.clone()),
            detail,
        };
        let operator_task = match &mut operator_side {
            OperatorSide::ByPlan(human) => {
                for (started, task) in human.advance(&mut dispatch, t) {
                    let kind = if started { "task_start" } else { "task_end" };
                    events.push(event(kind, Some(task), "human (by plan)".into()));
                }
                None
            }
            OperatorSide::ByReports { human, read } => {
                for report in inputs.operator_reports.iter().skip(*read) {
                    match human.report_done(inst, &mut dispatch, &report.message, t) {
                        Ok(task) => events.push(event("task_end", Some(task), "human (reported)".into())),
                        Err(why) => {
                            refused_reports += 1;
                            events.push(event("operator_report_refused", None, why));
                        }
                    }
                }
                *read = inputs.operator_reports.len();
                if let Some(task) = human.advance(&mut dispatch, t) {
                    events.push(event("task_start", Some(task), "human (shown to the operator)".into()));
                }
                human.running().map(|k| format!("{}: {}", inst.tasks[k].id, inst.tasks[k].description))
            }
        };
        let perception =
            Perception { now_s: t, base_pose: Some(pose), q: Some(&q), operator: &operator, gazed_zone: None };
        let cmd = agent.step(&perception, &mut dispatch, dt);
        if let Some(task) = agent.wants_localisation(t) {
            // The pack from the base pose and the cell's calibration.
            let from_pose = world_from_base(&pose).inverse() * world_from_pack;
            let result = if f.ros.camera_topic.is_empty() {
                Some(Ok(Localisation { base_from_pack: from_pose, markers: 0, rms_px: 0.0 }))
            } else {
                let asked = match localise_asked {
                    Some((k, at)) if k == task => at,
                    _ => localise_asked.insert((task, now)).1,
                };
                camera_image(inputs, asked, now, max_image_age, &f.ros.camera_topic).map(|image| {
                    let found = image.and_then(|gray| localise_in_image(&cell, &mut detector, &gray));
                    let id = &inst.tasks[task].id;
                    let record = match &found {
                        // Over ROS there is no truth: how far the base pose
                        // alone would put the arm's target from where the
                        // markers put it.
                        Ok(found) => {
                            let target =
                                cell.zones[inst.tasks[task].zone].robot_target_in_pack.unwrap_or(Point3::origin());
                            let pose_alone_mm =
                                ((from_pose * target) - (found.localisation.base_from_pack * target)).norm() * 1e3;
                            DetectionRecord::found(t, id, found, None, pose_alone_mm)
                        }
                        Err(_) => DetectionRecord::failed(t, id, 0.0),
                    };
                    if let Some(rec) = recorder.as_mut()
                        && let Err(err) = rec.detection(&record)
                    {
                        record_error.get_or_insert(err.into());
                    }
                    found.map(|found| found.localisation)
                })
            };
            if let Some(result) = result {
                match &result {
                    Ok(_) => localisations += 1,
                    Err(_) => localisation_failures += 1,
                }
                localise_asked = None;
                agent.deliver_localisation(t, result);
            }
        }
        events.extend(agent.take_events());
        for e in events.drain(..) {
            eprintln!("ros: {:9.3} s {} {} {}", e.t_s, e.kind, e.task.as_deref().unwrap_or(""), e.detail);
            if e.kind == "task_end"
                && let Some(rec) = e.task.as_ref().and_then(|id| dispatch.record(inst, id))
            {
                if let Some(r) = recorder.as_mut()
                    && let Err(err) = r.task(&rec)
                {
                    record_error.get_or_insert(err.into());
                }
                executed.push(rec);
            }
            if let Some(r) = recorder.as_mut()
                && let Err(err) = r.event(&e)
            {
                record_error.get_or_insert(err.into());
            }
        }
        let base_sep = base_operator_distance(&pose, base_radius, &operator);
        let arm_sep = agent
            .arm_controller()
            .map_or(f64::INFINITY, |c| recell_arm::distances::overall(c.operator_minima()).distance_m);
        let separation = base_sep.min(arm_sep);
        min_separation = min_separation.min(separation);
        if t >= next_sample {
            next_sample = t + f.sim.record_every_s;
            if let Some(r) = recorder.as_mut() {
                let sample = CellSample {
                    t_s: t,
                    base: [pose.position.x, pose.position.y, pose.heading_rad],
                    base_sensed: Some([pose.position.x, pose.position.y, pose.heading_rad]),
                    tcp: agent.arm_controller().map_or([pose.position.x, pose.position.y, 0.0], |c| {
                        let p = c.world_from_base() * Point3::from(c.data().base_from_tcp().translation.vector);
                        [p.x, p.y, p.z]
                    }),
                    operator: recell_cell::log::operator_midpoints(&operator),
                    operator_capsules: recell_cell::log::top_view(&operator),
                    separation_m: separation,
                    arm_separation_m: arm_sep,
                    base_separation_m: base_sep,
                    protective_m: cmd.protective_distance_m,
                    table_clearance_m: f64::NAN,
                    verdict: recell_cell::run::verdict_name(cmd.verdict).into(),
                    repulsion_ratio: cmd.repulsion_ratio,
                    status: agent.status(),
                };
                if let Err(err) = r.sample(&sample, None) {
                    record_error.get_or_insert(err.into());
                }
            }
        }
        if cmd.verdict == Verdict::ProtectiveStop {
            return None;
        }
        let mut arm_qdot = vec![0.0; full_dof];
        let mut k = 0;
        for (i, v) in arm_qdot.iter_mut().enumerate() {
            if i + 1 != locked {
                *v = cmd.arm_qdot[k];
                k += 1;
            }
        }
        Some(Commands {
            base: Twist {
                linear: Vector3 { x: cmd.base.v_m_s, y: 0.0, z: 0.0 },
                angular: Vector3 { x: 0.0, y: 0.0, z: cmd.base.omega_rad_s },
            },
            arm_joint_velocities: arm_qdot,
            operator_task,
        })
    })
    .context("the ROS 2 control loop")?;
    let elapsed = start.elapsed().as_secs_f64();
    let metrics = CellMetrics {
        executed_makespan_s: executed.iter().map(|t| t.end_s).fold(0.0, f64::max),
        completed: dispatch.all_done(),
        tasks_done: executed.len(),
        protective_stops: agent.protective_stops(),
        min_separation_m: min_separation,
        min_table_clearance_m: f64::NAN,
        sim_time_s: elapsed,
        localisations,
        localisation_failures,
        ..CellMetrics::start(&f.name, schedule.makespan_s, inst.tasks.len())
    };
    if let Some(r) = recorder {
        r.finish(&metrics).context("closing the recording")?;
    }
    if let Some(e) = record_error {
        return Err(e.context("writing the recording"));
    }
    let doc = json!({
        "published": stats.published,
        "stale_stops": stats.stale_stops,
        "controller_stops": stats.controller_stops,
        "rejected": stats.rejected,
        "protective_stops": agent.protective_stops(),
        "tasks_done": executed.len(),
        "localisations": localisations,
        "localisation_failures": localisation_failures,
        "operator_reports_refused": refused_reports,
        "phase": agent.phase,
        "duration_s": elapsed,
        "recording": args.record.as_ref().map(|p| p.display().to_string()),
    });
    out.emit(&doc, || {
        format!(
            "ros: {:.1} s, {} commands published ({} zero for stale input, {} supervisor stops), {} messages rejected, {} tasks done; {}\n",
            elapsed,
            stats.published,
            stats.stale_stops,
            stats.controller_stops,
            stats.rejected,
            executed.len(),
            agent.status()
        )
    })
}
