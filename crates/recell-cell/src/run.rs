//! The whole cell in simulation: the plan from the planner, the executive on
//! the robot, the simulated operator doing the human tasks of the same plan,
//! Kinect skeleton streams and the SLAM pose through their sensor models,
//! the synthetic marker camera, and the faults of [`Faults`]. Metrics are
//! taken against the truth; the robot only sees its sensors.

use std::path::Path;

use nalgebra::{Isometry3, Point2, Point3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use recell_arm::distances::{operator_minima, overall};
use recell_arm::{GroupMinimum, MAX_GROUPS, Verdict};
use recell_core::skeleton::{
    FusedSkeleton, JOINT_COUNT, OperatorCapsules, SkeletonFrame, TrackingState, body_capsules, fuse,
};
use recell_io::report::Polyline;
use recell_kin::{ChainData, forward_kinematics};
use recell_nav::{Command, Pose2};
use recell_plan::{AgentKind, OptimizeOptions, Schedule, optimize};
use recell_sim::Sensor;
use recell_sim::base::{Base, BaseModel};
use recell_sim::camera::occluding_balls;
use recell_vision::{Detector, DetectorParams};
use serde::{Deserialize, Serialize};
use serde_json::json;
use thiserror::Error;

use crate::cell::{Cell, GazeSection, world_from_base};
use crate::executive::{Dispatcher, Event, Perception, RobotAgent, TaskState, base_operator_distance};
use crate::localise::localise_in_image;
use crate::log::{
    CellLog, CellMetrics, CellRecorder, CellSample, DetectionRecord, Scene3d, TaskRecord, operator_midpoints, top_view,
};
use crate::operator::SimOperator;

/// A time window, s.
pub type Window = [f64; 2];

/// A jump of the base pose estimate (a SLAM relocalisation error).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseJump {
    /// From when, s.
    pub t_s: f64,
    /// Offset of the estimate in x, m.
    pub dx_m: f64,
    /// Offset of the estimate in y, m.
    pub dy_m: f64,
    /// How long the offset lasts, s (the estimate then recovers).
    pub duration_s: f64,
}

/// Faults injected into a simulated run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Faults {
    /// No skeleton frames reach the robot in these windows.
    pub skeleton_dropouts: Vec<Window>,
    /// Extra latency of every skeleton stream, s.
    pub skeleton_extra_latency_s: f64,
    /// The marker camera sees no markers (occluded) in these windows.
    pub marker_loss: Vec<Window>,
    /// Jumps of the base pose estimate.
    pub pose_jumps: Vec<PoseJump>,
    /// Nobody reads the base's velocity commands in these windows (the base stands).
    pub base_commands_unread: Vec<Window>,
}

fn inside(windows: &[Window], t: f64) -> bool {
    windows.iter().any(|w| t >= w[0] && t < w[1])
}

/// Options of one simulated run.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimOptions {
    /// Seed of noise, dropouts and gaze misreadings (default: the cell's).
    pub seed: Option<u64>,
    /// Faults.
    pub faults: Faults,
    /// The gaze cue, replacing the cell's (None: the cell's).
    pub gaze: Option<GazeSection>,
    /// The operator's work takes this factor of the planned durations.
    pub operator_work_scale: f64,
    /// The operator's walking speed factor.
    pub operator_speed_scale: f64,
    /// Skeleton noise replacing the cell's, m.
    pub skeleton_noise_m: Option<f64>,
    /// Keep the samples (off in sweeps).
    pub keep_samples: bool,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            seed: None,
            faults: Faults::default(),
            gaze: None,
            operator_work_scale: 1.0,
            operator_speed_scale: 1.0,
            skeleton_noise_m: None,
            keep_samples: true,
        }
    }
}

/// Why a run could not start.
#[derive(Debug, Error)]
pub enum RunError {
    /// Set-up failed.
    #[error("{0}")]
    Setup(String),
    /// Writing the recording failed.
    #[error("recording: {0}")]
    Recording(#[from] recell_io::recording::RecordingError),
}

/// The planner's schedule for the cell.
pub fn plan(cell: &Cell) -> Schedule {
    let p = &cell.file.plan;
    let options = OptimizeOptions {
        seed: p.seed,
        chains: p.chains,
        initial_runs: 500,
        iterations: p.iterations,
        time_limit: Some(std::time::Duration::from_secs(5)),
    };
    optimize(&cell.instance, &options).best
}

/// The planned tasks as records.
pub fn planned_records(cell: &Cell, schedule: &Schedule) -> Vec<TaskRecord> {
    let inst = &cell.instance;
    let mut out = Vec::new();
    for (a, agent) in inst.agents.iter().enumerate() {
        for t in &schedule.agents[a].tasks {
            out.push(TaskRecord {
                task: inst.tasks[t.task].id.clone(),
                agent: agent.kind.name().into(),
                zone: inst.zones[inst.tasks[t.task].zone].id.clone(),
                start_s: t.start_s,
                end_s: t.end_s,
            });
        }
    }
    out
}

/// The static top view: table, pack, field isolines, stations, spots.
pub fn static_scene(cell: &Cell) -> Vec<Polyline> {
    let w = &cell.file.workbench;
    let rect = |c: [f64; 2], s: [f64; 2]| {
        vec![
            [c[0] - s[0] / 2.0, c[1] - s[1] / 2.0],
            [c[0] + s[0] / 2.0, c[1] - s[1] / 2.0],
            [c[0] + s[0] / 2.0, c[1] + s[1] / 2.0],
            [c[0] - s[0] / 2.0, c[1] + s[1] / 2.0],
        ]
    };
    let mut out = vec![Polyline {
        label: "table".into(),
        points: rect(w.center_m, w.size_m),
        color: "#444".into(),
        closed: true,
    }];
    let o = cell.world_from_pack() * Point3::origin();
    out.push(Polyline {
        label: "pack".into(),
        points: vec![[o.x, o.y], [o.x + 1.6, o.y], [o.x + 1.6, o.y + 1.0], [o.x, o.y + 1.0]],
        color: "#888".into(),
        closed: true,
    });
    // Isolines of the table field (eq. 5.20) at 0.1, 0.5 and 0.9 of K_t.
    let table = recell_nav::TableField {
        center: Point2::new(w.center_m[0], w.center_m[1]),
        heading_rad: 0.0,
        half_size: nalgebra::Vector2::new(w.field_size_m[0] / 2.0, w.field_size_m[1] / 2.0),
        k: w.field_k,
        gamma: w.field_gamma,
    };
    let (hx, hy) = (w.field_size_m[0] / 2.0 + 0.6, w.field_size_m[1] / 2.0 + 0.6);
    let grid = recell_io::contour::Grid::sample(
        (w.center_m[0] - hx, w.center_m[0] + hx),
        (w.center_m[1] - hy, w.center_m[1] + hy),
        90,
        70,
        |x, y| table.eval(&Point2::new(x, y)).value,
    );
    for level in [0.1, 0.5, 0.9] {
        for seg in grid.isolines(level * w.field_k) {
            out.push(Polyline {
                label: format!("table field {level}"),
                points: vec![[seg[0].0, seg[0].1], [seg[1].0, seg[1].1]],
                color: "#e69f00".into(),
                closed: false,
            });
        }
    }
    let cross = |p: Point2<f64>, label: String, color: &str| Polyline {
        label,
        points: vec![[p.x - 0.05, p.y], [p.x + 0.05, p.y], [p.x, p.y], [p.x, p.y + 0.05], [p.x, p.y - 0.05]],
        color: color.into(),
        closed: false,
    };
    for z in &cell.zones {
        if let Some(s) = z.robot_station {
            out.push(cross(s.position, format!("station {}", z.id), "#0072b2"));
        }
        if let Some(s) = z.operator_spot {
            out.push(cross(s, format!("spot {}", z.id), "#cc79a7"));
        }
    }
    if let Some(b) = cell.file.operator.tool_board {
        out.push(Polyline {
            label: "tool board".into(),
            points: rect(b, [0.3, 0.1]),
            color: "#cc79a7".into(),
            closed: true,
        });
    }
    out
}

/// The human side of the executive in simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
enum HumanPhase {
    Select,
    ToolWalk { task: usize },
    ToolChange { task: usize, until_s: f64 },
    Walk { task: usize },
    WaitZone { task: usize },
    Work { task: usize, until_s: f64 },
    Done,
}

/// A finished simulated run.
#[derive(Debug, Clone)]
pub struct CellRun {
    /// Key figures.
    pub metrics: CellMetrics,
    /// The log (samples only when kept).
    pub log: CellLog,
}

/// Signed distance from the base footprint (disc) to the table's rectangle, m.
fn table_clearance(cell: &Cell, pose: &Pose2, radius: f64) -> f64 {
    let w = &cell.file.workbench;
    let dx = (pose.position.x - w.center_m[0]).abs() - w.size_m[0] / 2.0;
    let dy = (pose.position.y - w.center_m[1]).abs() - w.size_m[1] / 2.0;
    let outside = (dx.max(0.0).powi(2) + dy.max(0.0).powi(2)).sqrt();
    outside + dx.max(dy).min(0.0) - radius
}

/// Runs the cell with `schedule` (from [`plan`]); writes the recording to
/// `recording` when given. The run ends when every task is done or at the
/// cell's `sim.max_time_s`.
pub fn simulate(
    cell: &Cell,
    schedule: &Schedule,
    options: &SimOptions,
    recording: Option<&Path>,
) -> Result<CellRun, RunError> {
    let f = &cell.file;
    let inst = &cell.instance;
    let setup = RunError::Setup;
    let seed = options.seed.unwrap_or(f.sim.seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dt = 1.0 / f.robot.task.rate_hz;

    // The robot.
    let mut q = cell.arm_home().map_err(setup)?;
    let mut robot = RobotAgent::new(cell, &q).map_err(setup)?;
    let base_model = BaseModel::by_name(&f.robot.base).ok_or_else(|| setup("robot.base".into()))?;
    let mut base = Base::new(base_model, cell.robot_start());
    let mut pose_sensor: Sensor<Pose2> = Sensor::new(f.robot.nav.pose_sensor).map_err(|e| setup(e.to_string()))?;
    let chain = robot.chain().clone();
    let spheres = robot.sphere_model().clone();
    let mut data = ChainData::new(&chain);
    let base_from_arm = cell.base_from_arm();
    let world_from_pack = cell.world_from_pack();

    // Marker camera and detector.
    let camera = cell.marker_camera(seed ^ 0x5eed);
    let mut blind_camera = camera.clone();
    blind_camera.map.markers.clear();
    let mut detector =
        Detector::new(cell.markers.dictionary, DetectorParams::default()).map_err(|e| setup(e.to_string()))?;
    let mut frame_no = 0u64;

    // The operator and the skeleton cameras.
    let o = &f.operator;
    let mut operator = SimOperator::new(
        Point2::new(o.start[0], o.start[1]),
        o.walk_speed_m_s * options.operator_speed_scale,
        o.corners.iter().map(|c| Point2::new(c[0], c[1])).collect(),
        Point2::new(f.workbench.center_m[0], f.workbench.center_m[1]),
        f.workbench.size_m,
    );
    let world_from_kinect: Vec<Isometry3<f64>> = f.kinects.iter().map(|k| k.world_from_camera()).collect();
    let mut kinects: Vec<Sensor<[Point3<f64>; JOINT_COUNT]>> = f
        .kinects
        .iter()
        .map(|k| {
            let mut spec = k.sensor;
            spec.latency_s += options.faults.skeleton_extra_latency_s;
            if let Some(n) = options.skeleton_noise_m {
                spec.noise_std = n;
            }
            Sensor::new(spec)
        })
        .collect::<Result<_, _>>()
        .map_err(|e| setup(format!("kinect sensor: {e}")))?;
    let mut latest: Vec<Option<SkeletonFrame>> = vec![None; kinects.len()];
    let mut sensed = OperatorCapsules::none(f64::NEG_INFINITY);
    let human_agent =
        inst.agents.iter().find(|a| a.kind == AgentKind::Human).ok_or_else(|| setup("no human".into()))?;
    let mut human_tool: Option<usize> = None;
    let mut human = HumanPhase::Select;
    let gaze = options.gaze.or(f.gaze).filter(|g| g.enabled);
    robot.set_gaze(gaze);
    let mut gaze_misread: Vec<Option<usize>> = vec![None; inst.tasks.len()];
    for m in gaze_misread.iter_mut() {
        if let Some(g) = gaze
            && rng.random::<f64>() >= g.accuracy
        {
            *m = Some(rng.random_range(0..inst.zones.len()));
        }
    }

    let mut dispatch = Dispatcher::new(inst, schedule);
    let planned = planned_records(cell, schedule);
    let scene = static_scene(cell);
    let settings = json!({ "cell": f, "source": cell.source, "options": options, "seed": seed });
    let mut recorder = match recording {
        Some(p) => Some(CellRecorder::create(p, &settings, &scene, &planned)?),
        None => None,
    };
    let mut log = CellLog { settings, scene, planned, ..CellLog::default() };

    let mut metrics = CellMetrics::start(&f.name, schedule.makespan_s, inst.tasks.len());
    let mut true_min = [GroupMinimum::NONE; MAX_GROUPS];
    let mut placed = vec![recell_core::shapes::Sphere::new(Point3::origin(), 0.0); spheres.spheres().len()];
    let (mut in_contact, mut in_near) = (false, false);
    let record_every = (f.sim.record_every_s / dt).round().max(1.0) as u64;
    let max_ticks = (f.sim.max_time_s / dt).ceil() as u64;
    let mut events: Vec<Event> = Vec::new();
    let mut last_verdict = Verdict::Pass;
    let mut last_protective = 0.0;

    // The sensors run for a while before t = 0 so that the streams are up
    // when the robot starts: their clocks run WARMUP_S ahead.
    let warmup_ticks = (WARMUP_S / dt).ceil() as i64;
    for k in -warmup_ticks..0 {
        let t = k as f64 * dt;
        let truth = operator.skeleton_at(t);
        for (c, sensor) in kinects.iter_mut().enumerate() {
            let camera_from_world = world_from_kinect[c].inverse();
            sensor.update(t + WARMUP_S, &truth.joints.map(|p| camera_from_world * p), &mut rng);
        }
        pose_sensor.update(t + WARMUP_S, &base.pose, &mut rng);
    }
    let mut slam_bias = Pose2::new(0.0, 0.0, 0.0);
    let mut driving = false;

    let mut tick: u64 = 0;
    let mut t = 0.0;
    while tick <= max_ticks {
        t = tick as f64 * dt;
        // The operator moves; the cameras see it.
        operator.step(dt);
        let truth = operator.skeleton_at(t);
        let dropout = inside(&options.faults.skeleton_dropouts, t);
        let mut new_data = false;
        for (c, k) in kinects.iter_mut().enumerate() {
            let camera_from_world = world_from_kinect[c].inverse();
            let truth_cam = truth.joints.map(|p| camera_from_world * p);
            k.update(t + WARMUP_S, &truth_cam, &mut rng);
            if dropout {
                continue;
            }
            if let Some(r) = k.latest(t + WARMUP_S)
                && latest[c].is_none_or(|f| f.time_s != r.sampled_at_s - WARMUP_S)
            {
                latest[c] = Some(SkeletonFrame {
                    time_s: r.sampled_at_s - WARMUP_S,
                    camera: c as u32,
                    joints: r.value,
                    states: [TrackingState::Tracked; JOINT_COUNT],
                });
                new_data = true;
            }
        }
        if new_data && let Ok(fused) = fuse(&world_from_kinect, &latest, t, &f.safety.fusion) {
            sensed = body_capsules(&fused, &o.body);
        }
        let truth_caps = body_capsules(&FusedSkeleton::from_single(&truth), &o.body);

        // The base pose estimate: a localisation bias drawn anew for every
        // drive (AMCL-class error), plus any injected jump.
        let is_driving = matches!(robot.phase, crate::executive::RobotPhase::Drive { .. });
        if is_driving && !driving {
            let s = f.sim.slam_bias_std_m;
            let a = f.sim.slam_bias_std_rad;
            slam_bias = Pose2::new(gauss(&mut rng) * s, gauss(&mut rng) * s, gauss(&mut rng) * a);
        }
        driving = is_driving;
        let mut pose_truth = base.pose;
        pose_truth.position += slam_bias.position.coords;
        pose_truth.heading_rad += slam_bias.heading_rad;
        for j in &options.faults.pose_jumps {
            if t >= j.t_s && t < j.t_s + j.duration_s {
                pose_truth.position.x += j.dx_m;
                pose_truth.position.y += j.dy_m;
            }
        }
        pose_sensor.update(t + WARMUP_S, &pose_truth, &mut rng);
        let base_pose = pose_sensor.latest(t + WARMUP_S).map(|r| r.value);

        // Gaze: the operator looks at where it will work next.
        let gazed_zone = gaze.and_then(|g| {
            let looking_at = match human {
                HumanPhase::Work { until_s, .. } if until_s - t <= g.lead_s => {
                    dispatch.remaining(AgentKind::Human).first().copied()
                }
                HumanPhase::ToolWalk { task }
                | HumanPhase::ToolChange { task, .. }
                | HumanPhase::Walk { task }
                | HumanPhase::WaitZone { task } => Some(task),
                _ => None,
            }?;
            Some(gaze_misread[looking_at].unwrap_or(inst.tasks[looking_at].zone))
        });

        // The robot.
        let perception = Perception { now_s: t, base_pose, q: Some(&q), operator: &sensed, gazed_zone };
        let cmd = robot.step(&perception, &mut dispatch, dt);
        if let Some(task) = robot.wants_localisation(t) {
            let world_from_base_true = world_from_base(&base.pose);
            let cam = if inside(&options.faults.marker_loss, t) { &blind_camera } else { &camera };
            frame_no += 1;
            // The arm's links and the operator hide the markers they cover.
            let operator: Vec<_> = truth_caps.iter_valid().map(|(_, c)| *c).collect();
            let in_the_way = occluding_balls(&placed, &operator);
            let result = cam
                .capture_occluded(&world_from_base_true, &in_the_way, frame_no)
                .map_err(|e| e.to_string())
                .and_then(|image| localise_in_image(cell, &mut detector, &image));
            // Errors of the arm's target: vision vs the pose estimate alone.
            let zone = inst.tasks[task].zone;
            let target = cell.zones[zone].robot_target_in_pack.unwrap_or(Point3::origin());
            let true_in_base = world_from_base_true.inverse() * world_from_pack * target;
            let odometry_in_base = base_pose
                .map(|p| world_from_base(&p).inverse() * world_from_pack * target)
                .unwrap_or(Point3::new(f64::NAN, f64::NAN, f64::NAN));
            let odometry_error_mm = (odometry_in_base - true_in_base).norm() * 1e3;
            let record = match &result {
                Ok(found) => {
                    let l = &found.localisation;
                    let err = ((l.base_from_pack * target) - true_in_base).norm() * 1e3;
                    metrics.localisations += 1;
                    metrics.max_target_error_mm = metrics.max_target_error_mm.max(err);
                    if odometry_error_mm.is_finite() {
                        metrics.max_odometry_error_mm = metrics.max_odometry_error_mm.max(odometry_error_mm);
                    }
                    DetectionRecord::found(t, &inst.tasks[task].id, found, Some(err), odometry_error_mm)
                }
                Err(_) => {
                    metrics.localisation_failures += 1;
                    DetectionRecord::failed(t, &inst.tasks[task].id, odometry_error_mm)
                }
            };
            if let Some(r) = recorder.as_mut() {
                r.detection(&record)?;
            }
            log.detections.push(record);
            robot.deliver_localisation(t, result.map(|found| found.localisation));
        }

        // The operator's side of the plan.
        loop {
            match human {
                HumanPhase::Select => match dispatch.remaining(AgentKind::Human).first().copied() {
                    None => {
                        human = HumanPhase::Done;
                        operator.stand();
                    }
                    Some(task) => {
                        let tool = inst.tasks[task].mode(AgentKind::Human).map(|m| m.tool);
                        human = if tool.is_some() && tool != human_tool {
                            human_tool = tool;
                            match o.tool_board {
                                Some(b) => {
                                    operator.walk_to(Point2::new(b[0], b[1]));
                                    HumanPhase::ToolWalk { task }
                                }
                                None => HumanPhase::ToolChange { task, until_s: t + human_agent.tool_change_s },
                            }
                        } else {
                            walk_to_spot(cell, &mut operator, task);
                            HumanPhase::Walk { task }
                        };
                    }
                },
                HumanPhase::ToolWalk { task } if operator.arrived() => {
                    human = HumanPhase::ToolChange { task, until_s: t + human_agent.tool_change_s };
                }
                HumanPhase::ToolChange { task, until_s } if t >= until_s => {
                    walk_to_spot(cell, &mut operator, task);
                    human = HumanPhase::Walk { task };
                }
                HumanPhase::Walk { task } if operator.arrived() => human = HumanPhase::WaitZone { task },
                HumanPhase::WaitZone { task } if dispatch.ready(task, AgentKind::Human) => {
                    dispatch.start(task, AgentKind::Human, t);
                    events.push(Event {
                        t_s: t,
                        kind: "task_start".into(),
                        task: Some(inst.tasks[task].id.clone()),
                        detail: "human".into(),
                    });
                    let target = world_from_pack
                        * cell.zones[inst.tasks[task].zone].operator_target_in_pack.unwrap_or(Point3::origin());
                    operator.start_work(target, t, o.reach_period_s);
                    let d = inst.tasks[task].mode(AgentKind::Human).map_or(0.0, |m| m.duration_s);
                    human = HumanPhase::Work { task, until_s: t + d * options.operator_work_scale };
                }
                HumanPhase::Work { task, until_s } if t >= until_s => {
                    dispatch.finish(task, t);
                    events.push(Event {
                        t_s: t,
                        kind: "task_end".into(),
                        task: Some(inst.tasks[task].id.clone()),
                        detail: "human".into(),
                    });
                    operator.stand();
                    human = HumanPhase::Select;
                }
                _ => break,
            }
        }

        // Apply the commands.
        let unread = inside(&options.faults.base_commands_unread, t);
        let base_cmd = if unread { Command::STOP } else { Command { v: cmd.base.v_m_s, omega: cmd.base.omega_rad_s } };
        base.step(&base_cmd, dt);
        for (qi, v) in q.iter_mut().zip(&cmd.arm_qdot[..cmd.dof]) {
            *qi += v * dt;
        }

        // Metrics against the truth.
        forward_kinematics(&chain, &mut data, &q).map_err(|e| setup(e.to_string()))?;
        let world_from_arm = world_from_base(&base.pose) * base_from_arm;
        spheres.place(&data, &world_from_arm, &mut placed);
        operator_minima(&spheres, &placed, &truth_caps, &mut true_min).map_err(|e| setup(e.to_string()))?;
        let arm_sep = overall(&true_min[..spheres.group_count()]).distance_m;
        let base_sep = base_operator_distance(&base.pose, base_model.radius_m, &truth_caps);
        let separation = arm_sep.min(base_sep);
        metrics.min_separation_m = metrics.min_separation_m.min(separation);
        let contact = separation <= 0.0;
        if contact && !in_contact {
            metrics.contacts += 1;
            events.push(Event {
                t_s: t,
                kind: "contact".into(),
                task: None,
                detail: format!("separation {separation:.3} m"),
            });
        }
        in_contact = contact;
        let near = separation < NEAR_MISS_M && !contact;
        if near && !in_near {
            metrics.near_misses += 1;
        }
        in_near = near;
        let clearance = table_clearance(cell, &base.pose, base_model.radius_m);
        metrics.min_table_clearance_m = metrics.min_table_clearance_m.min(clearance);
        if cmd.verdict == Verdict::ProtectiveStop {
            metrics.stop_time_s += dt;
        }
        if cmd.protective_distance_m > 0.0 {
            last_protective = cmd.protective_distance_m;
        }

        // Events and samples.
        events.extend(robot.take_events());
        for e in events.drain(..) {
            match e.kind.as_str() {
                "pose_jump" => metrics.pose_jumps += 1,
                "base_unresponsive" => metrics.base_unresponsive += 1,
                "gaze_reorder" => metrics.gaze_reorders += 1,
                "task_end" => {
                    if let Some(rec) = e.task.as_ref().and_then(|id| dispatch.record(inst, id)) {
                        if let Some(r) = recorder.as_mut() {
                            r.task(&rec)?;
                        }
                        log.executed.push(rec);
                    }
                }
                _ => {}
            }
            if let Some(r) = recorder.as_mut() {
                r.event(&e)?;
            }
            log.events.push(e);
        }
        let verdict_changed = cmd.verdict != last_verdict;
        last_verdict = cmd.verdict;
        if tick.is_multiple_of(record_every) || verdict_changed {
            let tcp = world_from_arm * Point3::from(data.base_from_tcp().translation.vector);
            let sample = CellSample {
                t_s: t,
                base: [base.pose.position.x, base.pose.position.y, base.pose.heading_rad],
                base_sensed: base_pose.map(|p| [p.position.x, p.position.y, p.heading_rad]),
                tcp: [tcp.x, tcp.y, tcp.z],
                operator: operator_midpoints(&truth_caps),
                operator_capsules: top_view(&truth_caps),
                separation_m: separation,
                arm_separation_m: arm_sep,
                base_separation_m: base_sep,
                protective_m: last_protective,
                table_clearance_m: clearance,
                verdict: verdict_name(cmd.verdict).into(),
                repulsion_ratio: cmd.repulsion_ratio,
                status: format!("{}; {}", robot.status(), human_status(&human, inst)),
            };
            if let Some(r) = recorder.as_mut() {
                let scene = (tick / record_every).is_multiple_of(2).then(|| Scene3d {
                    spheres: placed.iter().map(|s| [s.center.x, s.center.y, s.center.z, s.radius]).collect(),
                    capsules: truth_caps
                        .capsules
                        .iter()
                        .zip(truth_caps.valid.iter())
                        .filter(|(_, v)| **v)
                        .map(|(c, _)| ([c.a.x, c.a.y, c.a.z], [c.b.x, c.b.y, c.b.z], c.radius_a.max(c.radius_b)))
                        .collect(),
                    base: sample.base,
                    base_radius_m: base_model.radius_m,
                });
                r.sample(&sample, scene.as_ref())?;
            }
            if options.keep_samples {
                log.samples.push(sample);
            }
        }
        if dispatch.all_done() && human == HumanPhase::Done && robot.phase == crate::executive::RobotPhase::Done {
            break;
        }
        tick += 1;
    }
    metrics.sim_time_s = t;
    metrics.protective_stops = robot.protective_stops();
    metrics.completed = dispatch.all_done();
    metrics.tasks_done = dispatch.states.iter().filter(|s| matches!(s, TaskState::Done { .. })).count();
    metrics.executed_makespan_s = dispatch
        .states
        .iter()
        .filter_map(|s| match s {
            TaskState::Done { end_s, .. } => Some(*end_s),
            _ => None,
        })
        .fold(0.0, f64::max);
    if let Some(r) = recorder {
        r.finish(&metrics)?;
    }
    log.metrics = Some(metrics.clone());
    Ok(CellRun { metrics, log })
}

/// How long the sensors run before the robot starts, s.
pub const WARMUP_S: f64 = 0.5;

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller.
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Below this separation without contact a moment counts as a near miss, m.
pub const NEAR_MISS_M: f64 = 0.05;

/// The verdict as written in samples: `pass`, `limited`, `protective_stop`.
pub fn verdict_name(v: Verdict) -> &'static str {
    match v {
        Verdict::Pass => "pass",
        Verdict::Limited => "limited",
        Verdict::ProtectiveStop => "protective_stop",
    }
}

fn human_status(h: &HumanPhase, inst: &recell_plan::Instance) -> String {
    let id = |t: &usize| inst.tasks[*t].id.as_str();
    match h {
        HumanPhase::Select => "operator: choosing".into(),
        HumanPhase::ToolWalk { task } => format!("operator: to the tool board for {}", id(task)),
        HumanPhase::ToolChange { task, .. } => format!("operator: tool change for {}", id(task)),
        HumanPhase::Walk { task } => format!("operator: walking to {}", id(task)),
        HumanPhase::WaitZone { task } => format!("operator: waiting for {}", id(task)),
        HumanPhase::Work { task, .. } => format!("operator: {}", id(task)),
        HumanPhase::Done => "operator: done".into(),
    }
}

fn walk_to_spot(cell: &Cell, operator: &mut SimOperator, task: usize) {
    let zone = cell.instance.tasks[task].zone;
    if let Some(spot) = cell.zones[zone].operator_spot {
        operator.walk_to(spot);
    }
}
