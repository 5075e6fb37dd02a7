//! The cell runtime: the one loop that runs the cell, whoever drives it.
//!
//! [`CellRuntime`] owns the robot's executive ([`RobotAgent`]), the
//! [`Dispatcher`], the operator's side (by the plan or by the operator's
//! reports), the skeleton fusion, localisation requests, re-planning, the
//! events, task records, samples, metrics and the optional recorder. One
//! call per control tick, [`CellRuntime::tick`], takes what the robot
//! perceives, with timestamps ([`CellInput`]), and returns what to command
//! ([`CellOutput`]). It reads no clock, starts no thread and opens no file
//! or socket: time comes in with the inputs, a plan it asks for comes back
//! as an input, and the recorder is handed to it open. So the runtime is a
//! deterministic function of its inputs: the simulator
//! ([`crate::run::simulate`]) and the ROS 2 bridge (`recell-ros`) are thin
//! drivers around the same code, and a run's inputs fed back
//! ([`InputRecord`]) reproduce its commands bit for bit.
//!
//! Staleness rules, the same for every driver: a base pose or joint state
//! older than `max_input_age_s` (or missing) holds the robot (every command
//! zero, [`CellOutput::held`]); an operator skeleton older than the
//! supervisor's `max_operator_age_s` makes the supervisors stop the robot;
//! a marker image must be taken after the robot asked for it, and a request
//! that no image answers within `max_image_age_s` is a failed attempt.

use nalgebra::{Isometry3, Point2, Point3};
use recell_arm::Verdict;
use recell_arm::distances::operator_distance;
use recell_core::shapes::Sphere;
use recell_core::skeleton::{BodyProfile, FusionParams, OperatorCapsules, SkeletonFrame, body_capsules, fuse};
use recell_kin::{ChainData, MAX_DOF, forward_kinematics};
use recell_nav::Pose2;
use recell_plan::{AgentKind, Schedule};
use recell_vision::{Detector, DetectorParams, GrayImage};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::cell::{Cell, GazeSection, world_from_base};
use crate::error::{LocaliseError, SetupError};
use crate::executive::{
    Dispatcher, HumanByPlan, HumanByReports, Perception, RobotAgent, RobotPhase, TaskState, base_operator_distance,
};
use crate::localise::localise_in_image;
use crate::log::{CellLog, CellRecorder, RecordingForm, Scene3d, operator_midpoints, top_view};
use crate::replan::{PlanReply, PlanRequest, Replanner};
use crate::ros_outputs::{CellState, RosOutputs};
use crate::separation::SeparationReference;
use crate::types::{
    CellMetrics, CellSample, DetectionRecord, Event, EventKind, NEAR_MISS_M, ReplanCause, verdict_name,
};

/// A value with the time it describes on the driver's clock, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stamped<T> {
    /// When the value was measured, s.
    pub t_s: f64,
    /// The value.
    pub value: T,
}

/// A marker-camera image.
#[derive(Debug, Clone, Copy)]
pub struct CameraImage<'a> {
    /// When it was taken, s.
    pub t_s: f64,
    /// Grey levels at the camera model's size.
    pub image: &'a GrayImage,
    /// The true base pose when it was taken (simulation only; for the
    /// target error in the log, never for control).
    pub true_base_pose: Option<Pose2>,
}

/// What the operator reported through the operator interface.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OperatorReport {
    /// The operator started this task (its id, optionally `id: text`).
    Started(String),
    /// The operator finished this task.
    Done(String),
}

/// The world's truth, which only a simulator has: used for the metrics and
/// the log (true separation, contacts, table clearance), never for control.
#[derive(Debug, Clone, Copy)]
pub struct Truth<'a> {
    /// The true base pose.
    pub base_pose: Pose2,
    /// The operator's true capsules.
    pub operator: &'a OperatorCapsules,
}

/// Everything the robot perceives in one tick.
#[derive(Debug, Clone, Copy)]
pub struct CellInput<'a> {
    /// Now, on the driver's clock, s.
    pub t_s: f64,
    /// The newest base pose estimate.
    pub base_pose: Option<Stamped<Pose2>>,
    /// The arm's joint positions, all joints (the locked one included), rad.
    pub joint_positions: Option<Stamped<&'a [f64]>>,
    /// Skeleton frames that arrived since the last tick (`camera` indexes
    /// the runtime's skeleton cameras).
    pub skeletons: &'a [SkeletonFrame],
    /// A marker image, when one arrived.
    pub image: Option<CameraImage<'a>>,
    /// Operator reports that arrived since the last tick.
    pub reports: &'a [OperatorReport],
    /// The zone the operator looks at, when a gaze source is configured.
    pub gazed_zone: Option<usize>,
    /// The answer to the runtime's last plan request, when it came.
    pub plan: Option<&'a PlanReply>,
    /// The truth (simulation only).
    pub truth: Option<Truth<'a>>,
    /// Why the robot's own driver does not run it normally (a UR protective
    /// stop), when it does not: the runtime holds the robot as on stale
    /// input and logs the stop.
    pub driver_stop: Option<&'a str>,
}

/// What the operator's display shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct OperatorDisplay {
    /// The operator's task in progress.
    pub current: Option<usize>,
    /// The operator's next task.
    pub next: Option<usize>,
    /// Whether the next task may start now (predecessors done, zone free).
    pub may_start: bool,
}

/// What to command this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellOutput {
    /// Base forward speed, m/s.
    pub base_v_m_s: f64,
    /// Base yaw rate, rad/s.
    pub base_omega_rad_s: f64,
    /// Joint velocities of every arm joint (the locked one 0), rad/s.
    pub arm_joint_velocities: [f64; MAX_DOF],
    /// Number of arm joints.
    pub arm_joints: usize,
    /// The operator's display.
    pub display: OperatorDisplay,
    /// A marker image is wanted (a new localisation request started).
    pub camera_trigger: bool,
    /// A plan request is waiting: [`CellRuntime::plan_request`].
    pub plan_request: bool,
    /// The supervisors' verdict.
    pub verdict: Verdict,
    /// The robot holds still because an input is missing or stale.
    pub held: bool,
    /// Every task is done and the robot has nothing left to do.
    pub done: bool,
}

impl CellOutput {
    /// Every command zero.
    pub fn zero(arm_joints: usize) -> Self {
        Self {
            base_v_m_s: 0.0,
            base_omega_rad_s: 0.0,
            arm_joint_velocities: [0.0; MAX_DOF],
            arm_joints,
            display: OperatorDisplay::default(),
            camera_trigger: false,
            plan_request: false,
            verdict: Verdict::Pass,
            held: false,
            done: false,
        }
    }

    /// The arm's joint velocities, rad/s.
    pub fn arm(&self) -> &[f64] {
        &self.arm_joint_velocities[..self.arm_joints]
    }
}

/// How the runtime learns the operator's progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OperatorInterface {
    /// No operator interface: the operator's tasks are taken as done at
    /// their planned times.
    ByPlan,
    /// The operator reports each task done; the next one starts as soon as it may.
    DoneReports,
    /// The operator reports each task started and done.
    StartAndDoneReports,
}

/// How a runtime is set up beyond the cell file.
#[derive(Debug, Clone)]
pub struct RuntimeOptions {
    /// The operator interface.
    pub operator: OperatorInterface,
    /// `world_from_camera` of each skeleton source (the simulator: the
    /// cell's Kinects; a tracker that publishes in the world frame: one
    /// identity).
    pub skeleton_cameras: Vec<Isometry3<f64>>,
    /// The gaze cue, replacing the cell's (None: the cell's).
    pub gaze: Option<GazeSection>,
    /// Keep the samples in the log (off in sweeps).
    pub keep_samples: bool,
    /// Keep every input for an offline replay ([`CellRuntime::inputs`]).
    pub keep_inputs: bool,
    /// Sweep mode: only the metrics read what a tick measures. The
    /// separation is then evaluated exactly only when a lower bound from
    /// the last exact value and how far the robot and the operator moved
    /// since cannot prove it above the running minimum and the near-miss
    /// distance; the metrics are bit for bit those of evaluating it every
    /// tick, and [`CellRuntime::state`] shows the cell as of the last
    /// exact evaluation. Has no effect while samples are kept or a
    /// recorder is set.
    pub metrics_only: bool,
    /// Also measure [`CellMetrics::min_separation_robot_approaching_m`]
    /// (off in the campaign's sweeps: it measures the separation more
    /// often and the robot's closing speed at the close ticks).
    pub approach_metric: bool,
    /// Settings written at the head of the log.
    pub settings: Value,
}

impl RuntimeOptions {
    /// The options for a cell: the cell's Kinects, the given interface.
    pub fn for_cell(cell: &Cell, operator: OperatorInterface) -> Self {
        Self {
            operator,
            skeleton_cameras: cell.file.kinects.iter().map(|k| k.world_from_camera()).collect(),
            gaze: None,
            keep_samples: true,
            keep_inputs: false,
            metrics_only: false,
            approach_metric: false,
            settings: serde_json::json!({ "cell": cell.file, "source": cell.source }),
        }
    }
}

/// One tick's inputs, owned: what [`CellRuntime::inputs`] keeps and
/// [`CellRuntime::replay`] takes.
#[derive(Debug, Clone)]
pub struct InputRecord {
    /// Now, s.
    pub t_s: f64,
    /// Base pose.
    pub base_pose: Option<Stamped<Pose2>>,
    /// Joint positions.
    pub joint_positions: Option<Stamped<Vec<f64>>>,
    /// Skeleton frames.
    pub skeletons: Vec<SkeletonFrame>,
    /// Image, with its time and the true pose when known.
    pub image: Option<(f64, GrayImage, Option<Pose2>)>,
    /// Operator reports.
    pub reports: Vec<OperatorReport>,
    /// Gazed zone.
    pub gazed_zone: Option<usize>,
    /// Plan reply.
    pub plan: Option<PlanReply>,
    /// Truth: base pose and operator capsules.
    pub truth: Option<(Pose2, OperatorCapsules)>,
    /// The driver's stop reason.
    pub driver_stop: Option<String>,
}

impl InputRecord {
    /// An owned copy of `input`.
    pub fn of(input: &CellInput) -> Self {
        Self {
            t_s: input.t_s,
            base_pose: input.base_pose,
            joint_positions: input.joint_positions.map(|j| Stamped { t_s: j.t_s, value: j.value.to_vec() }),
            skeletons: input.skeletons.to_vec(),
            image: input.image.map(|i| (i.t_s, i.image.clone(), i.true_base_pose)),
            reports: input.reports.to_vec(),
            gazed_zone: input.gazed_zone,
            plan: input.plan.cloned(),
            truth: input.truth.map(|t| (t.base_pose, *t.operator)),
            driver_stop: input.driver_stop.map(str::to_string),
        }
    }

    /// The input it holds, borrowed.
    pub fn input(&self) -> CellInput<'_> {
        CellInput {
            t_s: self.t_s,
            base_pose: self.base_pose,
            joint_positions: self.joint_positions.as_ref().map(|j| Stamped { t_s: j.t_s, value: j.value.as_slice() }),
            skeletons: &self.skeletons,
            image: self.image.as_ref().map(|(t_s, image, true_base_pose)| CameraImage {
                t_s: *t_s,
                image,
                true_base_pose: *true_base_pose,
            }),
            reports: &self.reports,
            gazed_zone: self.gazed_zone,
            plan: self.plan.as_ref(),
            truth: self.truth.as_ref().map(|(base_pose, operator)| Truth { base_pose: *base_pose, operator }),
            driver_stop: self.driver_stop.as_deref(),
        }
    }
}

/// The operator's side.
#[derive(Debug, Clone)]
enum HumanSide {
    ByPlan(HumanByPlan),
    Reports(HumanByReports),
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct CellRun {
    /// Key figures.
    pub metrics: CellMetrics,
    /// The log (samples only when kept).
    pub log: CellLog,
    /// Every tick's inputs and the runtime's outputs, when kept.
    pub trace: Option<(Vec<InputRecord>, Vec<CellOutput>)>,
}

/// The cell runtime (see the module's documentation).
pub struct CellRuntime<'c> {
    cell: &'c Cell,
    agent: RobotAgent,
    dispatch: Dispatcher,
    human: HumanSide,
    replanner: Replanner,
    detector: Detector,
    // The arm's geometry for the separation: FK workspace and placed spheres.
    data: ChainData,
    placed: Vec<Sphere>,
    q_free: Vec<f64>,
    have_q: bool,
    // The robot as last measured (free joints, base pose, time), to tell a
    // contact the robot moved into from one the operator walked into.
    previous_q_free: Vec<f64>,
    previous_robot: Option<(Pose2, f64)>,
    approach_tolerance_m_s: f64,
    locked_joint: usize,
    arm_joints: usize,
    // Each joint's range of believable readings, rad: its limits widened by
    // JOINT_READING_TOLERANCE_RAD.
    joint_readings_rad: Vec<(f64, f64)>,
    // The floor a believable base pose lies on (world, m): lowest x and y,
    // highest x and y.
    floor_m: [f64; 4],
    base_radius_m: f64,
    // Skeletons.
    skeleton_cameras: Vec<Isometry3<f64>>,
    latest: Vec<Option<SkeletonFrame>>,
    sensed: OperatorCapsules,
    body: BodyProfile,
    fusion: FusionParams,
    // Staleness and localisation.
    max_input_age_s: f64,
    max_image_age_s: f64,
    stale: bool,
    localise_asked: Option<(usize, f64)>,
    // Time and the log.
    last_t_s: Option<f64>,
    nominal_dt_s: f64,
    record_every_s: f64,
    next_record_s: f64,
    last_verdict: Verdict,
    last_protective_m: f64,
    in_contact: bool,
    in_near: bool,
    keep_samples: bool,
    metrics_only: bool,
    reference: SeparationReference,
    log: CellLog,
    metrics: CellMetrics,
    recorder: Option<CellRecorder>,
    record_error: Option<recell_io::recording::RecordingError>,
    inputs: Option<Vec<InputRecord>>,
    new_events: usize,
    // The state the ROS outputs are built from (`state`), as of the last measure.
    view_pose: Option<Pose2>,
    view_operator: OperatorCapsules,
    last_separation_m: f64,
    last_repulsion: f64,
    last_stop: Option<Event>,
    stale_inputs: Option<String>,
    max_operator_age_s: f64,
    /// The robot driver's stop reason, as last logged.
    driver_stop: Option<String>,
}

impl<'c> CellRuntime<'c> {
    /// A runtime for `cell` executing `schedule` (from [`crate::run::plan`]).
    pub fn new(cell: &'c Cell, schedule: &Schedule, options: RuntimeOptions) -> Result<Self, SetupError> {
        let f = &cell.file;
        let q_home = cell.arm_home()?;
        let agent = RobotAgent::with_gaze(cell, &q_home, options.gaze.or(f.gaze))?;
        let detector = Detector::new(cell.markers.dictionary, DetectorParams::default())
            .map_err(|e| SetupError::field("markers.dictionary", e))?;
        let human = match options.operator {
            OperatorInterface::ByPlan => HumanSide::ByPlan(HumanByPlan::new(&cell.instance, schedule)),
            OperatorInterface::DoneReports => HumanSide::Reports(HumanByReports::new()),
            OperatorInterface::StartAndDoneReports => HumanSide::Reports(HumanByReports::with_start_reports()),
        };
        let base = recell_sim::base::BaseModel::by_name(&f.robot.base)
            .ok_or_else(|| SetupError::field("robot.base", format!("unknown base '{}'", f.robot.base)))?;
        let arm: recell_kin::Robot = f.robot.arm.parse().map_err(|e| SetupError::field("robot.arm", e))?;
        let data = ChainData::new(agent.chain());
        let n_spheres = agent.sphere_model().spheres().len();
        let placed = vec![Sphere::new(Point3::origin(), 0.0); n_spheres];
        let planned = crate::run::planned_records(cell, schedule);
        let scene = crate::run::static_scene(cell);
        let log = CellLog { settings: options.settings.clone(), scene, planned, ..CellLog::default() };
        Ok(Self {
            cell,
            dispatch: Dispatcher::new(&cell.instance, schedule),
            replanner: Replanner::new(cell, schedule, options.operator != OperatorInterface::ByPlan),
            agent,
            human,
            detector,
            data,
            placed,
            have_q: false,
            previous_q_free: q_home.clone(),
            previous_robot: None,
            approach_tolerance_m_s: f.safety.supervisor.approach_tolerance_m_s,
            q_free: q_home,
            locked_joint: f.robot.lock_joint,
            arm_joints: arm.home().len(),
            joint_readings_rad: arm
                .chain()
                .joints()
                .iter()
                .map(|j| (j.limits.lower - JOINT_READING_TOLERANCE_RAD, j.limits.upper + JOINT_READING_TOLERANCE_RAD))
                .collect(),
            floor_m: believable_floor_m(cell),
            base_radius_m: base.radius_m,
            latest: vec![None; options.skeleton_cameras.len()],
            skeleton_cameras: options.skeleton_cameras,
            sensed: OperatorCapsules::none(f64::NEG_INFINITY),
            body: f.operator.body,
            fusion: f.safety.fusion,
            max_input_age_s: f.ros.max_input_age_s,
            max_image_age_s: f.ros.max_image_age_s,
            stale: false,
            localise_asked: None,
            last_t_s: None,
            nominal_dt_s: 1.0 / f.robot.task.rate_hz,
            record_every_s: f.sim.record_every_s,
            next_record_s: f64::NEG_INFINITY,
            last_verdict: Verdict::Pass,
            last_protective_m: 0.0,
            in_contact: false,
            in_near: false,
            keep_samples: options.keep_samples,
            metrics_only: options.metrics_only,
            reference: SeparationReference::new(n_spheres),
            metrics: CellMetrics {
                min_separation_robot_approaching_m: options.approach_metric.then_some(f64::INFINITY),
                ..CellMetrics::start(&f.name, schedule.makespan_s, cell.instance.tasks.len())
            },
            log,
            recorder: None,
            record_error: None,
            inputs: options.keep_inputs.then(Vec::new),
            new_events: 0,
            view_pose: None,
            view_operator: OperatorCapsules::none(f64::NEG_INFINITY),
            last_separation_m: f64::INFINITY,
            last_repulsion: 0.0,
            last_stop: None,
            stale_inputs: None,
            driver_stop: None,
            max_operator_age_s: f.safety.supervisor.max_operator_age_s,
        })
    }

    /// Records the run into `recorder` (already open, with the settings,
    /// scene and plan written: [`CellRecorder::create`]).
    pub fn record_to(&mut self, recorder: CellRecorder) {
        self.recorder = Some(recorder);
    }

    /// The cell's state now, for the ROS 2 outputs
    /// ([`crate::ros_outputs::RosOutputs::of`]): the base, arm and operator
    /// as the last tick measured them (the truth in simulation), and the
    /// supervisors' state.
    pub fn state(&self) -> CellState<'_> {
        let t_s = self.last_t_s.unwrap_or(0.0);
        CellState {
            t_s,
            base_pose: self.view_pose,
            base_radius_m: self.base_radius_m,
            arm: self.have_q.then_some(&self.data),
            arm_joints: self.agent.chain().joint_count(),
            base_from_arm: self.cell.base_from_arm(),
            spheres: if self.view_pose.is_some() { &self.placed } else { &[] },
            operator: &self.view_operator,
            verdict: self.last_verdict,
            protective_m: self.last_protective_m,
            separation_m: self.last_separation_m,
            repulsion_ratio: self.last_repulsion,
            last_stop: self.last_stop.as_ref(),
            stale_inputs: self.stale_inputs.as_deref(),
            operator_age_s: t_s - self.sensed.time_s,
            max_operator_age_s: self.max_operator_age_s,
            last_localisation: self.log.detections.last().map(|d| (d.inliers, d.rms_px, d.task.as_str())),
            status: format!("{}; {}", self.agent.status(), self.operator_status()),
        }
    }

    /// The log so far (settings, scene and plan to put in a recording).
    pub fn log(&self) -> &CellLog {
        &self.log
    }

    /// Whether a tick has measured the cell yet: the first sample (kept,
    /// recorded or neither) falls on that tick, and then one every
    /// `sim.record_every_s`.
    pub fn sampled(&self) -> bool {
        self.next_record_s.is_finite()
    }

    /// The robot's executive.
    pub fn agent(&self) -> &RobotAgent {
        &self.agent
    }

    /// The dispatcher (task states).
    pub fn dispatcher(&self) -> &Dispatcher {
        &self.dispatch
    }

    /// The plan request waiting for an answer, if any.
    pub fn plan_request(&self) -> Option<&PlanRequest> {
        self.replanner.pending()
    }

    /// The figures so far.
    pub fn metrics(&self) -> &CellMetrics {
        &self.metrics
    }

    /// Events logged since the last call (for a live console).
    pub fn take_new_events(&mut self) -> &[Event] {
        let from = self.log.events.len() - self.new_events;
        self.new_events = 0;
        &self.log.events[from..]
    }

    /// The inputs kept so far (with `keep_inputs`).
    pub fn inputs(&self) -> Option<&[InputRecord]> {
        self.inputs.as_deref()
    }

    /// The text the operator's display shows: the current task, or the next.
    pub fn display_text(&self, display: &OperatorDisplay) -> Option<String> {
        let inst = &self.cell.instance;
        display.current.map(|k| format!("{}: {}", inst.tasks[k].id, inst.tasks[k].description))
    }

    fn event(&mut self, t_s: f64, kind: EventKind, task: Option<usize>) {
        let cell = self.cell;
        let task = task.map(|k| cell.instance.tasks[k].id.clone());
        self.log_event(Event { t_s, task, kind });
    }

    fn log_event(&mut self, e: Event) {
        let cell = self.cell;
        let inst = &cell.instance;
        match &e.kind {
            EventKind::PoseJump { .. } => self.metrics.pose_jumps += 1,
            EventKind::BaseUnresponsive { .. } => self.metrics.base_unresponsive += 1,
            EventKind::GazeReorder { .. } => self.metrics.gaze_reorders += 1,
            EventKind::TaskStart { agent } => {
                if let Some(k) = e.task.as_deref().and_then(|id| inst.task_index(id)) {
                    self.replanner.started(*agent, inst.tasks[k].zone);
                }
            }
            EventKind::TaskEnd { .. } => {
                if let Some(rec) = e.task.as_ref().and_then(|id| self.dispatch.record(inst, id)) {
                    self.replanner.finished(inst, &rec);
                    if let Some(r) = self.recorder.as_mut()
                        && let Err(err) = r.task(&rec)
                    {
                        self.record_error.get_or_insert(err);
                    }
                    self.log.executed.push(rec);
                }
            }
            EventKind::TaskError { .. } => {
                self.replanner.request(ReplanCause::RobotTaskFailed);
            }
            EventKind::ApproachAbandoned { attempt, .. } => {
                if let Some(k) = e.task.as_deref().and_then(|id| inst.task_index(id)) {
                    self.replanner.out_of_reach(k, *attempt);
                }
            }
            EventKind::ProtectiveStop { .. } => self.last_stop = Some(e.clone()),
            _ => {}
        }
        if let Some(r) = self.recorder.as_mut()
            && let Err(err) = r.event(&e)
        {
            self.record_error.get_or_insert(err);
        }
        self.log.events.push(e);
        self.new_events += 1;
    }

    /// One control tick.
    pub fn tick(&mut self, input: &CellInput) -> CellOutput {
        if let Some(inputs) = self.inputs.as_mut() {
            inputs.push(InputRecord::of(input));
        }
        let t = input.t_s;
        let dt = match self.last_t_s {
            Some(last) => (t - last).clamp(0.0, 10.0 * self.nominal_dt_s),
            None => self.nominal_dt_s,
        };
        self.last_t_s = Some(t);
        let cell = self.cell;
        let inst = &cell.instance;

        // Staleness of the base pose and the joints.
        let fresh = |stamp: f64| t - stamp <= self.max_input_age_s && stamp <= t + 1e-9;
        let base_pose =
            input.base_pose.filter(|p| fresh(p.t_s) && pose_on_floor(&p.value, &self.floor_m)).map(|p| p.value);
        let joints = input.joint_positions.filter(|j| {
            fresh(j.t_s) && j.value.len() == self.arm_joints && believable(j.value, &self.joint_readings_rad)
        });
        if let Some(j) = joints {
            let mut k = 0;
            for (i, v) in j.value.iter().enumerate() {
                if i + 1 != self.locked_joint {
                    self.q_free[k] = *v;
                    k += 1;
                }
            }
            self.have_q = true;
        }
        let stale = base_pose.is_none() || joints.is_none();
        if stale != self.stale {
            self.stale = stale;
            let kind = if stale {
                let mut missing = Vec::new();
                if base_pose.is_none() {
                    missing.push("base pose");
                }
                if joints.is_none() {
                    missing.push("joint states");
                }
                let inputs = missing.join(" and ");
                self.stale_inputs = Some(inputs.clone());
                EventKind::InputsStale { inputs }
            } else {
                self.stale_inputs = None;
                EventKind::InputsFresh
            };
            let task = self.agent.current_task();
            self.event(t, kind, task);
        }
        // The robot's own driver (a UR protective stop) holds it too.
        if input.driver_stop != self.driver_stop.as_deref() {
            self.driver_stop = input.driver_stop.map(str::to_string);
            let kind = match input.driver_stop {
                Some(reason) => EventKind::DriverStop { reason: reason.to_string() },
                None => EventKind::DriverRunning,
            };
            let task = self.agent.current_task();
            self.event(t, kind, task);
        }
        let hold = stale || input.driver_stop.is_some();

        // The operator as the skeleton cameras see it.
        let mut new_frames = false;
        for frame in input.skeletons {
            let c = frame.camera as usize;
            if c < self.latest.len() && self.latest[c].is_none_or(|f| f.time_s < frame.time_s) {
                self.latest[c] = Some(*frame);
                new_frames = true;
            }
        }
        if new_frames && let Ok(fused) = fuse(&self.skeleton_cameras, &self.latest, t, &self.fusion) {
            self.sensed = body_capsules(&fused, &self.body);
        }

        // The operator's side.
        self.operator_side(input.reports, t);

        // A new plan.
        if let Some(reply) = input.plan
            && let Some(applied) = self.replanner.apply(reply, &mut self.dispatch)
        {
            if applied.abandon_robot_task {
                self.agent.abandon_task();
                self.localise_asked = None;
            }
            self.metrics.replans += usize::from(applied.applied);
            self.event(
                t,
                EventKind::Replanned {
                    old_estimate_s: applied.old_estimate_s,
                    new_estimate_s: applied.new_estimate_s,
                    reassigned: applied.reassigned,
                },
                None,
            );
        }

        // The image the robot asked for.
        if let Some((task, asked)) = self.localise_asked {
            if let Some(image) = input.image.filter(|i| i.t_s >= asked) {
                self.localise_asked = None;
                self.localise(task, &image, base_pose, t);
            } else if t - asked > self.max_image_age_s {
                self.localise_asked = None;
                self.metrics.localisation_failures += 1;
                let record = DetectionRecord::failed(t, &inst.tasks[task].id, f64::NAN);
                self.detection(record);
                let why =
                    LocaliseError::NoImage(format!("no camera image within {} s of the request", self.max_image_age_s));
                self.agent.deliver_localisation(t, Err(why));
            }
        }

        // The robot.
        let perception = Perception {
            now_s: t,
            base_pose,
            q: joints.map(|_| self.q_free.as_slice()),
            operator: &self.sensed,
            gazed_zone: input.gazed_zone,
        };
        let cmd = self.agent.step(&perception, &mut self.dispatch, dt);
        let mut camera_trigger = false;
        if self.localise_asked.is_none()
            && let Some(task) = self.agent.wants_localisation(t)
        {
            self.localise_asked = Some((task, t));
            camera_trigger = true;
        }
        if let RobotPhase::Localise { task, attempts, .. } = self.agent.phase() {
            self.replanner.localisation_attempts(task, attempts);
        }
        let events = self.agent.take_events();
        for e in events {
            self.log_event(e);
        }
        // Drift from the plan: ask for a new one (the driver answers in a later tick).
        if let Some(cause) = self.replanner.due(inst, &self.dispatch, t) {
            let committed = self.human_committed();
            let old = self.replanner.request_plan(cell, &self.dispatch, &self.agent, committed, t, cause.clone());
            if let Some(old_estimate_s) = old {
                self.event(t, EventKind::ReplanRequested { cause, old_estimate_s }, None);
            }
        }

        // Commands, held on stale input.
        let mut out = CellOutput::zero(self.arm_joints);
        out.verdict = cmd.verdict;
        out.camera_trigger = camera_trigger;
        out.plan_request = self.replanner.pending().is_some();
        out.display = self.display();
        out.held = hold;
        if !hold {
            out.base_v_m_s = cmd.base.v_m_s;
            out.base_omega_rad_s = cmd.base.omega_rad_s;
            let mut k = 0;
            for (i, v) in out.arm_joint_velocities[..self.arm_joints].iter_mut().enumerate() {
                if i + 1 != self.locked_joint {
                    *v = cmd.arm_qdot[k];
                    k += 1;
                }
            }
        } else if stale {
            self.metrics.stale_ticks += 1;
        }
        out.done = self.dispatch.all_done() && self.agent.phase() == RobotPhase::Done;

        // Metrics and the log.
        if cmd.verdict == Verdict::ProtectiveStop {
            self.metrics.stop_time_s += dt;
        }
        if cmd.protective_distance_m > 0.0 {
            self.last_protective_m = cmd.protective_distance_m;
        }
        self.measure(input, base_pose, t, cmd.verdict, cmd.repulsion_ratio);
        self.metrics.sim_time_s = t;
        out
    }

    /// Reports in, then the operator's next task when it may start.
    fn operator_side(&mut self, reports: &[OperatorReport], t: f64) {
        let cell = self.cell;
        let inst = &cell.instance;
        let mut changes: Vec<(EventKind, Option<usize>)> = Vec::new();
        match &mut self.human {
            HumanSide::ByPlan(human) => {
                for (started, task) in human.advance(&mut self.dispatch, t) {
                    let agent = AgentKind::Human;
                    let kind = if started { EventKind::TaskStart { agent } } else { EventKind::TaskEnd { agent } };
                    changes.push((kind, Some(task)));
                }
            }
            HumanSide::Reports(human) => {
                for report in reports {
                    let result = match report {
                        OperatorReport::Started(id) if human.starts_reported() => human
                            .report_started(inst, &mut self.dispatch, id, t)
                            .map(|k| (EventKind::TaskStart { agent: AgentKind::Human }, k)),
                        OperatorReport::Started(id) => Err(crate::error::ReportError::NotStartable {
                            reported: id.clone(),
                            why: "this operator interface takes no start reports".into(),
                        }),
                        OperatorReport::Done(id) => human
                            .report_done(inst, &mut self.dispatch, id, t)
                            .map(|k| (EventKind::TaskEnd { agent: AgentKind::Human }, k)),
                    };
                    match result {
                        Ok((kind, k)) => changes.push((kind, Some(k))),
                        Err(why) => {
                            self.metrics.refused_reports += 1;
                            changes.push((EventKind::OperatorReportRefused { reason: why.to_string() }, None));
                        }
                    }
                }
                if let Some(task) = human.advance(&mut self.dispatch, t) {
                    changes.push((EventKind::TaskStart { agent: AgentKind::Human }, Some(task)));
                }
            }
        }
        for (kind, task) in changes {
            self.event(t, kind, task);
        }
    }

    /// The operator's task that is committed though not started: the next
    /// one, which an operator with start reports may be walking to.
    fn human_committed(&self) -> Option<usize> {
        match &self.human {
            HumanSide::Reports(h) if h.starts_reported() && h.running().is_none() => {
                self.dispatch.remaining(AgentKind::Human).first().copied()
            }
            _ => None,
        }
    }

    fn display(&self) -> OperatorDisplay {
        let current = match &self.human {
            HumanSide::Reports(h) => h.running(),
            HumanSide::ByPlan(_) => self
                .dispatch
                .states
                .iter()
                .position(|s| matches!(s, TaskState::Running { agent: AgentKind::Human, .. })),
        };
        let next = self.dispatch.remaining(AgentKind::Human).first().copied();
        OperatorDisplay {
            current,
            next,
            may_start: current.is_none() && next.is_some_and(|k| self.dispatch.ready(k, AgentKind::Human)),
        }
    }

    fn localise(&mut self, task: usize, image: &CameraImage, base_pose: Option<Pose2>, t: f64) {
        let cell = self.cell;
        let result = localise_in_image(cell, &mut self.detector, image.image);
        let zone = cell.instance.tasks[task].zone;
        let target = cell.zones[zone].robot_target_in_pack.unwrap_or(Point3::origin());
        let world_from_pack = cell.world_from_pack();
        let pose_alone = base_pose.map(|p| world_from_base(&p).inverse() * world_from_pack * target);
        let truth = image.true_base_pose.map(|p| world_from_base(&p).inverse() * world_from_pack * target);
        let id = &cell.instance.tasks[task].id;
        let record = match &result {
            Ok(found) => {
                let by_markers = found.localisation.base_from_pack * target;
                let target_error_mm = truth.map(|tr| (by_markers - tr).norm() * 1e3);
                // Against the truth in simulation; without one, how far the
                // base pose alone puts the target from where the markers do.
                let reference = truth.unwrap_or(by_markers);
                let odometry_error_mm = pose_alone.map_or(f64::NAN, |p| (p - reference).norm() * 1e3);
                self.metrics.localisations += 1;
                if let Some(e) = target_error_mm {
                    self.metrics.max_target_error_mm = self.metrics.max_target_error_mm.max(e);
                }
                if odometry_error_mm.is_finite() {
                    self.metrics.max_odometry_error_mm = self.metrics.max_odometry_error_mm.max(odometry_error_mm);
                }
                DetectionRecord::found(t, id, found, target_error_mm, odometry_error_mm)
            }
            Err(_) => {
                self.metrics.localisation_failures += 1;
                let odometry_error_mm = match (pose_alone, truth) {
                    (Some(p), Some(tr)) => (p - tr).norm() * 1e3,
                    _ => f64::NAN,
                };
                DetectionRecord::failed(t, id, odometry_error_mm)
            }
        };
        self.detection(record);
        self.agent.deliver_localisation(t, result.map(|found| found.localisation));
    }

    fn detection(&mut self, record: DetectionRecord) {
        if let Some(r) = self.recorder.as_mut()
            && let Err(err) = r.detection(&record)
        {
            self.record_error.get_or_insert(err);
        }
        self.log.detections.push(record);
    }

    /// Separation, contacts, clearance and the sample: against the truth
    /// when the driver has one, else as the robot perceives the cell.
    fn measure(&mut self, input: &CellInput, base_pose: Option<Pose2>, t: f64, verdict: Verdict, repulsion: f64) {
        let pose = input.truth.map(|tr| tr.base_pose).or(base_pose);
        let sensed;
        let operator = match input.truth {
            Some(tr) => tr.operator,
            None => {
                sensed = self.sensed;
                &sensed
            }
        };
        let Some(pose) = pose.filter(|_| self.have_q) else { return };
        // Nothing but the metrics reads this tick's view: the separation is
        // needed only when it may change them (crate::separation).
        let lazy = self.metrics_only && !self.keep_samples && self.recorder.is_none();
        let placed_now = if lazy && self.reference.same_joints(&self.q_free) {
            false
        } else if self.place_arm(&pose) {
            true
        } else {
            return;
        };
        let measured = if lazy {
            let bound = self.reference.lower_bound(&pose, placed_now.then_some(&self.placed[..]), operator);
            // Above the running minimum and the near-miss distance (so above
            // contact too), the separation changes no metric; with the
            // approach metric, none above its running minimum either.
            let mut threshold = self.metrics.min_separation_m.max(NEAR_MISS_M);
            if let Some(approaching) = self.metrics.min_separation_robot_approaching_m {
                threshold = threshold.max(approaching);
            }
            (bound <= threshold).then(|| {
                let placed = placed_now.then_some(&self.placed[..]);
                if let Some(same) = self.reference.unchanged(&pose, placed, operator) {
                    return Some(same);
                }
                if !placed_now && !self.place_arm(&pose) {
                    return None;
                }
                let (arm_sep, base_sep) = self.separations(&pose, operator);
                self.reference.keep(&self.q_free, &pose, &self.placed, operator, arm_sep, base_sep);
                Some((arm_sep, base_sep))
            })
        } else {
            Some(Some(self.separations(&pose, operator)))
        };
        let (arm_sep, base_sep) = match measured {
            Some(Some(seps)) => seps,
            Some(None) => return,
            None => (f64::INFINITY, f64::INFINITY),
        };
        let separation = arm_sep.min(base_sep);
        if measured.is_some() {
            self.view_pose = Some(pose);
            self.view_operator = *operator;
            self.last_separation_m = separation;
        }
        self.last_repulsion = repulsion;
        let m = &mut self.metrics;
        m.min_separation_m = m.min_separation_m.min(separation);
        let contact = separation <= 0.0;
        let new_contact = contact && !self.in_contact;
        if new_contact {
            m.contacts += 1;
        }
        self.in_contact = contact;
        // The closing speed at a new contact classifies it; below the
        // approach metric's running minimum it may lower that.
        let below_approaching = m.min_separation_robot_approaching_m.is_some_and(|a| separation < a);
        let closing_m_s = if new_contact || below_approaching {
            self.robot_closing_speed(&pose, operator, separation, t)
        } else {
            0.0
        };
        let robot_towards_m_s = if new_contact { closing_m_s } else { 0.0 };
        let m = &mut self.metrics;
        if robot_towards_m_s > self.approach_tolerance_m_s {
            m.contacts_robot_approaching += 1;
        }
        if below_approaching && closing_m_s > self.approach_tolerance_m_s {
            m.min_separation_robot_approaching_m = Some(separation);
        }
        self.previous_q_free.copy_from_slice(&self.q_free);
        self.previous_robot = Some((pose, t));
        let near = separation < NEAR_MISS_M && !contact;
        if near && !self.in_near {
            m.near_misses += 1;
        }
        self.in_near = near;
        let clearance = table_clearance(self.cell, &pose, self.base_radius_m);
        m.min_table_clearance_m = m.min_table_clearance_m.min(clearance);
        if new_contact {
            self.event(t, EventKind::Contact { separation_m: separation, robot_towards_m_s }, None);
        }
        let verdict_changed = verdict != self.last_verdict;
        self.last_verdict = verdict;
        if t < self.next_record_s && !verdict_changed {
            return;
        }
        let on_schedule = t >= self.next_record_s;
        if on_schedule {
            self.next_record_s = if self.next_record_s.is_finite() {
                self.next_record_s
                    + self.record_every_s * ((t - self.next_record_s) / self.record_every_s).floor().max(0.0)
                    + self.record_every_s
            } else {
                t + self.record_every_s
            };
        }
        if !self.keep_samples && self.recorder.is_none() {
            return;
        }
        let world_from_arm = world_from_base(&pose) * self.cell.base_from_arm();
        let tcp = world_from_arm * Point3::from(self.data.base_from_tcp().translation.vector);
        let sample = CellSample {
            t_s: t,
            base: [pose.position.x, pose.position.y, pose.heading_rad],
            base_sensed: base_pose.map(|p| [p.position.x, p.position.y, p.heading_rad]),
            tcp: [tcp.x, tcp.y, tcp.z],
            operator: operator_midpoints(operator),
            operator_capsules: top_view(operator),
            separation_m: separation,
            arm_separation_m: arm_sep,
            base_separation_m: base_sep,
            protective_m: self.last_protective_m,
            table_clearance_m: clearance,
            verdict: verdict_name(verdict).into(),
            repulsion_ratio: repulsion,
            status: format!("{}; {}", self.agent.status(), self.operator_status()),
        };
        let form = self.recorder.as_ref().map(|r| r.form());
        if form == Some(RecordingForm::Ros2) {
            let outputs = on_schedule.then(|| RosOutputs::of(&self.state()));
            if let Some(r) = self.recorder.as_mut()
                && let Err(err) = r.sample_ros(&sample, outputs.as_ref())
            {
                self.record_error.get_or_insert(err);
            }
        } else if let Some(r) = self.recorder.as_mut() {
            let scene = on_schedule.then(|| Scene3d {
                spheres: self.placed.iter().map(|s| [s.center.x, s.center.y, s.center.z, s.radius]).collect(),
                capsules: operator
                    .capsules
                    .iter()
                    .zip(operator.valid.iter())
                    .filter(|(_, v)| **v)
                    .map(|(c, _)| ([c.a.x, c.a.y, c.a.z], [c.b.x, c.b.y, c.b.z], c.radius_a.max(c.radius_b)))
                    .collect(),
                base: sample.base,
                base_radius_m: self.base_radius_m,
            });
            if let Err(err) = r.sample(&sample, scene.as_ref()) {
                self.record_error.get_or_insert(err);
            }
        }
        if self.keep_samples {
            self.log.samples.push(sample);
        }
    }

    /// FK at the free joints and the arm spheres placed at `pose`; false
    /// when the kinematics fail (then nothing is measured this tick).
    fn place_arm(&mut self, pose: &Pose2) -> bool {
        // The arm controller (built on the agent's chain) did FK at these
        // very joints this tick when it stepped: take its results.
        if let Some(data) = self.agent.arm_controller().and_then(|c| c.kinematics_at(&self.q_free)) {
            self.data.clone_from(data);
        } else if forward_kinematics(self.agent.chain(), &mut self.data, &self.q_free).is_err() {
            return false;
        }
        let world_from_arm = world_from_base(pose) * self.cell.base_from_arm();
        self.agent.sphere_model().place(&self.data, &world_from_arm, &mut self.placed);
        true
    }

    /// How fast the robot's own motion since the last measured tick closed
    /// its `separation` from `operator` (this tick's), m/s: the separation
    /// of the robot as it was from the operator as it is, minus this one,
    /// over the time between. Zero at the first tick. Leaves the arm's
    /// spheres placed as they are now.
    fn robot_closing_speed(&mut self, pose: &Pose2, operator: &OperatorCapsules, separation: f64, t: f64) -> f64 {
        let Some((previous_pose, previous_t)) = self.previous_robot.filter(|(_, t0)| t > *t0) else { return 0.0 };
        std::mem::swap(&mut self.q_free, &mut self.previous_q_free);
        let before = if self.place_arm(&previous_pose) {
            let (arm, base) = self.separations(&previous_pose, operator);
            Some(arm.min(base))
        } else {
            None
        };
        std::mem::swap(&mut self.q_free, &mut self.previous_q_free);
        self.place_arm(pose);
        before.map_or(0.0, |b| (b - separation) / (t - previous_t))
    }

    /// The arm's (placed spheres) and the base's separation from `operator`, m.
    fn separations(&self, pose: &Pose2, operator: &OperatorCapsules) -> (f64, f64) {
        let arm_sep = operator_distance(&self.placed, operator).unwrap_or(f64::INFINITY);
        (arm_sep, base_operator_distance(pose, self.base_radius_m, operator))
    }

    fn operator_status(&self) -> String {
        let inst = &self.cell.instance;
        let d = self.display();
        match (d.current, d.next) {
            (Some(k), _) => format!("operator: {}", inst.tasks[k].id),
            (None, Some(k)) if d.may_start => format!("operator: may start {}", inst.tasks[k].id),
            (None, Some(k)) => format!("operator: waiting for {}", inst.tasks[k].id),
            (None, None) => "operator: done".into(),
        }
    }

    /// Ends the run: the final figures, the recording closed.
    pub fn finish(mut self) -> Result<CellRun, recell_io::recording::RecordingError> {
        let m = &mut self.metrics;
        m.protective_stops = self.agent.protective_stops();
        m.completed = self.dispatch.all_done();
        m.tasks_done = self.dispatch.states.iter().filter(|s| matches!(s, TaskState::Done { .. })).count();
        m.executed_makespan_s = self
            .dispatch
            .states
            .iter()
            .filter_map(|s| match s {
                TaskState::Done { end_s, .. } => Some(*end_s),
                _ => None,
            })
            .fold(0.0, f64::max);
        if let Some(e) = self.record_error {
            return Err(e);
        }
        if let Some(r) = self.recorder {
            r.finish(&self.metrics)?;
        }
        self.log.metrics = Some(self.metrics.clone());
        Ok(CellRun { metrics: self.metrics, log: self.log, trace: None })
    }

    /// Feeds recorded inputs into a fresh runtime of the same cell, plan and
    /// options, and returns its commands: the same as the run's, bit for bit.
    pub fn replay(
        cell: &'c Cell,
        schedule: &Schedule,
        options: RuntimeOptions,
        inputs: &[InputRecord],
    ) -> Result<Vec<CellOutput>, SetupError> {
        let mut runtime = CellRuntime::new(cell, schedule, RuntimeOptions { keep_inputs: false, ..options })?;
        Ok(inputs.iter().map(|r| runtime.tick(&r.input())).collect())
    }
}

/// How far past its limits a joint's reading may be and still be believed,
/// rad (encoders and drivers report a little past the limits; much more is
/// a broken reading, on which the robot holds).
const JOINT_READING_TOLERANCE_RAD: f64 = 0.05;

/// Whether every joint reading is within its believable range (a range
/// holds no NaN or infinity).
fn believable(q: &[f64], ranges: &[(f64, f64)]) -> bool {
    q.iter().zip(ranges).all(|(v, (lo, hi))| (*lo..=*hi).contains(v))
}

/// How far outside everything the cell file places a base pose may be and
/// still be believed, m.
const POSE_OUTSIDE_CELL_M: f64 = 10.0;

/// The floor of believable base poses (lowest x, y, highest x, y; world,
/// m): the box around the robot's start, the stations, the table, and the
/// operator's start, spots, corners and tool board, widened by
/// [`POSE_OUTSIDE_CELL_M`]. A pose beyond it is a broken reading (a
/// localisation gone wild), on which the robot holds.
fn believable_floor_m(cell: &Cell) -> [f64; 4] {
    let f = &cell.file;
    let start = cell.robot_start().position;
    let (w, c) = (&f.workbench.size_m, &f.workbench.center_m);
    let mut points = vec![
        [start.x, start.y],
        [c[0] - w[0] / 2.0, c[1] - w[1] / 2.0],
        [c[0] + w[0] / 2.0, c[1] + w[1] / 2.0],
        f.operator.start,
    ];
    for z in &cell.zones {
        points.extend(z.robot_station.map(|s| [s.position.x, s.position.y]));
        points.extend(z.operator_spot.map(|p| [p.x, p.y]));
    }
    points.extend(f.operator.corners.iter().copied());
    points.extend(f.operator.tool_board);
    let mut floor = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for [x, y] in points {
        floor = [floor[0].min(x), floor[1].min(y), floor[2].max(x), floor[3].max(y)];
    }
    let m = POSE_OUTSIDE_CELL_M;
    [floor[0] - m, floor[1] - m, floor[2] + m, floor[3] + m]
}

/// Whether `p` is a believable base pose: a finite heading and a position
/// on `floor_m` (see [`believable_floor_m`]).
fn pose_on_floor(p: &Pose2, floor_m: &[f64; 4]) -> bool {
    p.heading_rad.is_finite()
        && (floor_m[0]..=floor_m[2]).contains(&p.position.x)
        && (floor_m[1]..=floor_m[3]).contains(&p.position.y)
}

/// Signed distance from the base footprint (disc) to the table's rectangle, m.
pub fn table_clearance(cell: &Cell, pose: &Pose2, radius: f64) -> f64 {
    let w = &cell.file.workbench;
    let c = Point2::new(w.center_m[0], w.center_m[1]);
    let dx = (pose.position.x - c.x).abs() - w.size_m[0] / 2.0;
    let dy = (pose.position.y - c.y).abs() - w.size_m[1] / 2.0;
    let outside = (dx.max(0.0).powi(2) + dy.max(0.0).powi(2)).sqrt();
    outside + dx.max(dy).min(0.0) - radius
}
