//! The executive: runs the plan. [`Dispatcher`] keeps the tasks' states and
//! decides when an agent may start its next task (the planner's semantics:
//! each agent in its planned order, a task starts when its predecessors are
//! done and no agent of the other kind works in its zone). [`RobotAgent`] is
//! the robot's side: for each task it drives the base to the zone's station
//! (table field and the operator as a moving repulsor, section 5.3.1 and
//! 5.4.1), changes tools, localises from the marker camera (section 5.1.4),
//! waits for the zone, and does the arm's task cycle (approach, work,
//! retract) with the repulsive control law and the SSM supervisor. The same
//! agent runs in the simulator and over ROS 2: it only sees a [`Perception`]
//! and returns a [`RobotCommand`].

use nalgebra::{Isometry3, Point2, Point3, Vector2};
use recell_arm::{
    ArmController, ArmInput, Decision, SafetySupervisor, SphereModel, TaskCycle, TaskCycleParams, Verdict,
};
use recell_core::planar::PlanarTwist;
use recell_core::skeleton::OperatorCapsules;
use recell_kin::{Chain, ChainData, MAX_DOF, forward_kinematics};
use recell_nav::analysis::gamma_for_gradient_fraction;
use recell_nav::field::{Field, Goal, Repulsor, TableField};
use recell_nav::{Pose2, TrackerParams, Workbench, WorkbenchParams};
use recell_plan::{AgentKind, Instance, Schedule};
use serde::{Deserialize, Serialize};

use crate::cell::{Cell, world_from_base};
use crate::error::{LocaliseError, ReportError, SetupError, TaskStartError};
use crate::types::{Event, EventKind, Localisation, RobotPart, TaskRecord};

/// A task's state during execution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TaskState {
    /// Not started.
    Waiting,
    /// Being done since `start_s`.
    Running {
        /// Who.
        agent: AgentKind,
        /// Since, s.
        start_s: f64,
    },
    /// Finished.
    Done {
        /// Who.
        agent: AgentKind,
        /// Work started, s.
        start_s: f64,
        /// Work ended, s.
        end_s: f64,
    },
}

/// Task states and the agents' remaining task lists.
#[derive(Debug, Clone)]
pub struct Dispatcher {
    /// State per task (instance order).
    pub states: Vec<TaskState>,
    remaining: [Vec<usize>; 2],
    zone_of: Vec<usize>,
    predecessors: Vec<Vec<usize>>,
}

impl Dispatcher {
    /// From a schedule of the instance (one human, one robot agent).
    pub fn new(instance: &Instance, schedule: &Schedule) -> Self {
        let mut remaining = [Vec::new(), Vec::new()];
        for (a, agent) in instance.agents.iter().enumerate() {
            remaining[agent.kind.index()].extend(schedule.agents[a].tasks.iter().map(|t| t.task));
        }
        Self {
            states: vec![TaskState::Waiting; instance.tasks.len()],
            remaining,
            zone_of: instance.tasks.iter().map(|t| t.zone).collect(),
            predecessors: instance.tasks.iter().map(|t| t.predecessors.clone()).collect(),
        }
    }

    /// The agent's remaining tasks in planned order.
    pub fn remaining(&self, kind: AgentKind) -> &[usize] {
        &self.remaining[kind.index()]
    }

    /// Whether `task` may start now for an agent of `kind`.
    pub fn ready(&self, task: usize, kind: AgentKind) -> bool {
        let preds_done = self.predecessors[task].iter().all(|p| matches!(self.states[*p], TaskState::Done { .. }));
        let zone = self.zone_of[task];
        let zone_free =
            !self.states.iter().enumerate().any(|(i, s)| {
                matches!(s, TaskState::Running { agent, .. } if *agent != kind) && self.zone_of[i] == zone
            });
        preds_done && zone_free
    }

    /// Whether the zone is being worked in by the other kind.
    pub fn zone_busy_for(&self, zone: usize, kind: AgentKind) -> bool {
        self.states
            .iter()
            .enumerate()
            .any(|(i, s)| matches!(s, TaskState::Running { agent, .. } if *agent != kind) && self.zone_of[i] == zone)
    }

    /// Takes `task` out of the agent's list and marks it running.
    pub fn start(&mut self, task: usize, kind: AgentKind, now_s: f64) {
        self.remaining[kind.index()].retain(|t| *t != task);
        self.states[task] = TaskState::Running { agent: kind, start_s: now_s };
    }

    /// Marks a running task done.
    pub fn finish(&mut self, task: usize, now_s: f64) {
        if let TaskState::Running { agent, start_s } = self.states[task] {
            self.states[task] = TaskState::Done { agent, start_s, end_s: now_s };
        }
    }

    /// Replaces the agent's remaining tasks by a new plan's order; tasks
    /// that are no longer waiting are left out.
    pub fn set_remaining(&mut self, kind: AgentKind, tasks: &[usize]) {
        let states = &self.states;
        self.remaining[kind.index()] = tasks.iter().copied().filter(|t| states[*t] == TaskState::Waiting).collect();
    }

    /// Moves `task` to the front of the agent's list (a reorder the gaze cue asked for).
    pub fn prefer(&mut self, task: usize, kind: AgentKind) {
        let list = &mut self.remaining[kind.index()];
        if let Some(i) = list.iter().position(|t| *t == task) {
            let t = list.remove(i);
            list.insert(0, t);
        }
    }

    /// The log record of a finished task, by id.
    pub fn record(&self, instance: &Instance, id: &str) -> Option<TaskRecord> {
        let i = instance.task_index(id)?;
        let TaskState::Done { agent, start_s, end_s } = self.states[i] else { return None };
        Some(TaskRecord {
            task: id.to_string(),
            agent: agent.name().into(),
            zone: instance.zones[instance.tasks[i].zone].id.clone(),
            start_s,
            end_s,
        })
    }

    /// Whether every task is done.
    pub fn all_done(&self) -> bool {
        self.states.iter().all(|s| matches!(s, TaskState::Done { .. }))
    }
}

/// The operator's side when the robot runs for real without an operator
/// interface: each human task is taken as started at its planned start (or
/// as soon as it may start, if later) and done after its planned duration.
/// [`HumanByReports`] is the same with the operator reporting.
#[derive(Debug, Clone)]
pub struct HumanByPlan {
    planned: Vec<(usize, f64, f64)>,
    running: Option<(usize, f64)>,
}

impl HumanByPlan {
    /// The human tasks of `schedule` with their planned start and duration.
    pub fn new(instance: &Instance, schedule: &Schedule) -> Self {
        let mut planned = Vec::new();
        for (a, agent) in instance.agents.iter().enumerate() {
            if agent.kind == AgentKind::Human {
                planned.extend(schedule.agents[a].tasks.iter().map(|t| (t.task, t.start_s, t.end_s - t.start_s)));
            }
        }
        Self { planned, running: None }
    }

    /// Starts and finishes the operator's tasks due by `now_s`; returns the
    /// task ids started and finished (for the log).
    pub fn advance(&mut self, dispatch: &mut Dispatcher, now_s: f64) -> Vec<(bool, usize)> {
        let mut changes = Vec::new();
        loop {
            if let Some((task, end)) = self.running {
                if now_s < end {
                    break;
                }
                dispatch.finish(task, now_s);
                changes.push((false, task));
                self.running = None;
            }
            let Some(&(task, start, duration)) = self.planned.first() else { break };
            if now_s < start || !dispatch.ready(task, AgentKind::Human) {
                break;
            }
            self.planned.remove(0);
            dispatch.start(task, AgentKind::Human, now_s);
            changes.push((true, task));
            self.running = Some((task, now_s + duration));
        }
        changes
    }
}

/// The task id of an operator report: the report's text up to an optional
/// `:` (a tablet may send the task as it was shown, `"D5: remove the cover"`).
pub fn report_id(report: &str) -> &str {
    report.split(':').next().unwrap_or_default().trim()
}

/// The operator's side with an operator interface (a tablet or a button
/// box). The operator's next task in planned order is shown; it is done when
/// the operator reports its id. With a *start* button
/// ([`HumanByReports::with_start_reports`]) the task starts when the
/// operator reports it started, and only if it may (predecessors done, zone
/// free of the robot); without one it starts as soon as it may. Reports of
/// any other task are refused with the reason, never guessed at.
#[derive(Debug, Clone)]
pub struct HumanByReports {
    running: Option<usize>,
    starts_reported: bool,
}

impl Default for HumanByReports {
    fn default() -> Self {
        Self::new()
    }
}

impl HumanByReports {
    /// An interface with a *done* report only: the next task starts when it may.
    pub fn new() -> Self {
        Self { running: None, starts_reported: false }
    }

    /// An interface with *start* and *done* reports.
    pub fn with_start_reports() -> Self {
        Self { running: None, starts_reported: true }
    }

    /// Whether the operator reports starts too.
    pub fn starts_reported(&self) -> bool {
        self.starts_reported
    }

    /// The human task running (the one the operator is shown), if any.
    pub fn running(&self) -> Option<usize> {
        self.running
    }

    /// Takes the operator's report that a task is done (`report`: its id,
    /// optionally followed by `:` and anything, as the task was shown):
    /// finishes it if it is the one running, else says why not.
    pub fn report_done(
        &mut self,
        instance: &Instance,
        dispatch: &mut Dispatcher,
        report: &str,
        now_s: f64,
    ) -> Result<usize, ReportError> {
        let id = report_id(report);
        let task = instance.task_index(id).ok_or_else(|| ReportError::UnknownTask(id.into()))?;
        match self.running {
            Some(r) if r == task => {
                dispatch.finish(task, now_s);
                self.running = None;
                Ok(task)
            }
            Some(r) => Err(ReportError::NotCurrent { reported: id.into(), current: instance.tasks[r].id.clone() }),
            None => Err(ReportError::NoneRunning(id.into())),
        }
    }

    /// Takes the operator's report that a task started: starts it if it is
    /// the operator's next task and may start now, else says why not.
    pub fn report_started(
        &mut self,
        instance: &Instance,
        dispatch: &mut Dispatcher,
        report: &str,
        now_s: f64,
    ) -> Result<usize, ReportError> {
        let id = report_id(report);
        let task = instance.task_index(id).ok_or_else(|| ReportError::UnknownTask(id.into()))?;
        let refuse = |why: String| Err(ReportError::NotStartable { reported: id.into(), why });
        if let Some(r) = self.running {
            return refuse(format!("the operator is doing {}", instance.tasks[r].id));
        }
        match dispatch.remaining(AgentKind::Human).first() {
            Some(&next) if next == task => {}
            Some(&next) => return refuse(format!("the operator's next task is {}", instance.tasks[next].id)),
            None => return refuse("the operator has no tasks left".into()),
        }
        if !dispatch.ready(task, AgentKind::Human) {
            return refuse("its predecessors are not done or the robot works in its zone".into());
        }
        dispatch.start(task, AgentKind::Human, now_s);
        self.running = Some(task);
        Ok(task)
    }

    /// Without start reports, starts the operator's next task when it may
    /// start; returns it.
    pub fn advance(&mut self, dispatch: &mut Dispatcher, now_s: f64) -> Option<usize> {
        if self.running.is_some() || self.starts_reported {
            return None;
        }
        let &task = dispatch.remaining(AgentKind::Human).first()?;
        if !dispatch.ready(task, AgentKind::Human) {
            return None;
        }
        dispatch.start(task, AgentKind::Human, now_s);
        self.running = Some(task);
        Some(task)
    }
}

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

/// Where the robot is in its task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "phase")]
pub enum RobotPhase {
    /// Choosing the next task.
    Select,
    /// Driving to the task's station.
    Drive {
        /// Task index.
        task: usize,
    },
    /// Changing tools.
    ToolChange {
        /// Task index.
        task: usize,
        /// Until, s.
        until_s: f64,
    },
    /// Looking at the markers.
    Localise {
        /// Task index.
        task: usize,
        /// Attempts so far.
        attempts: u32,
        /// Next attempt at, s.
        next_s: f64,
    },
    /// Waiting for predecessors or for the operator to leave the zone.
    WaitZone {
        /// Task index.
        task: usize,
    },
    /// The arm's cycle.
    Arm {
        /// Task index.
        task: usize,
    },
    /// No tasks left.
    Done,
}

/// How long to wait between localisation attempts, s.
const LOCALISE_RETRY_S: f64 = 1.0;
/// The base's response to its commands is checked over this window, s.
const UNRESPONSIVE_S: f64 = 2.0;
/// Commanded travel and turn over the window above which motion must be seen, m and rad.
const UNRESPONSIVE_MIN_M: f64 = 0.05;
const UNRESPONSIVE_MIN_RAD: f64 = 0.3;
/// Station reached when closer than this, m, and turned within this, rad.
const AT_STATION_M: f64 = 0.06;
const AT_STATION_RAD: f64 = 0.05;

/// The robot's executive.
pub struct RobotAgent {
    /// Current phase.
    pub phase: RobotPhase,
    /// The tool held (index into the instance's tools).
    pub tool: Option<usize>,
    /// Events since the last [`RobotAgent::take_events`].
    events: Vec<Event>,
    task_ids: Vec<String>,
    task_zone: Vec<usize>,
    task_tool: Vec<Option<usize>>,
    task_duration_s: Vec<f64>,
    zone_positions: Vec<Point2<f64>>,
    tool_change_s: f64,
    chain: Chain,
    spheres: SphereModel,
    cell_params: AgentParams,
    arm: Option<(ArmController, TaskCycle)>,
    nav: Option<Workbench>,
    arm_sup: SafetySupervisor,
    base_sup: SafetySupervisor,
    localisation: Option<Localisation>,
    data: ChainData,
    last_pose: Option<(f64, Pose2)>,
    last_base_cmd: PlanarTwist,
    jump_hold_until_s: f64,
    watch: Option<(f64, Pose2, f64, f64)>,
    unresponsive: bool,
    last_operator_time_s: f64,
    last_operator_center: Option<Point2<f64>>,
    operator_speed_m_s: f64,
    base_in_stop: bool,
    arm_in_stop: bool,
    stop_events: usize,
}

/// The cell's numbers the agent needs, copied out of the cell.
#[derive(Debug, Clone)]
struct AgentParams {
    stations: Vec<Option<Pose2>>,
    targets_in_pack: Vec<Option<Point3<f64>>>,
    base_from_arm: Isometry3<f64>,
    tracker: TrackerParams,
    table: TableField,
    goal_sigma: f64,
    operator_beta: f64,
    operator_gamma: f64,
    base_radius_m: f64,
    task: crate::cell::ArmTaskSection,
    control: recell_arm::ControllerParams,
    pause_task_when_repelled: bool,
    pose_jump_m: f64,
    pose_jump_hold_s: f64,
    v_max_m_s: f64,
    gaze: Option<crate::cell::GazeSection>,
}

/// Center of the operator as the base sees it: the torso capsule's midpoint.
fn operator_center(op: &OperatorCapsules) -> Option<Point2<f64>> {
    let k = recell_core::skeleton::Limb::Torso as usize;
    if !op.valid[k] {
        return None;
    }
    let c = &op.capsules[k];
    let m = nalgebra::center(&c.a, &c.b);
    Some(Point2::new(m.x, m.y))
}

/// Horizontal distance from the base footprint (a disc) to the operator's
/// capsules, m (∞ without an operator).
pub fn base_operator_distance(pose: &Pose2, radius_m: f64, op: &OperatorCapsules) -> f64 {
    let mut best = f64::INFINITY;
    for (c, v) in op.capsules.iter().zip(op.valid.iter()) {
        if !*v {
            continue;
        }
        let a = Vector2::new(c.a.x, c.a.y);
        let b = Vector2::new(c.b.x, c.b.y);
        let p = pose.position.coords;
        let ab = b - a;
        let t = if ab.norm_squared() > 1e-12 { ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0) } else { 0.0 };
        let d = (p - (a + ab * t)).norm() - radius_m - c.radius_a.max(c.radius_b);
        best = best.min(d);
    }
    best
}

/// The arm the robot controls: its chain with the cell's locked joint held,
/// and its collision spheres (the bundled set, or the cell's file as read
/// when the cell was loaded).
pub fn arm_model(cell: &Cell) -> Result<(Chain, SphereModel), SetupError> {
    let f = &cell.file;
    let robot: recell_kin::Robot = f.robot.arm.parse().map_err(|e| SetupError::field("robot.arm", e))?;
    let full = robot.chain();
    let chain = if f.robot.lock_joint > 0 {
        full.lock(f.robot.lock_joint, f.robot.lock_value_rad).map_err(|e| SetupError::field("robot.lock_joint", e))?
    } else {
        full.clone()
    };
    let spheres = match &cell.spheres_toml {
        None => SphereModel::bundled(robot, &full),
        Some(text) => SphereModel::from_toml(text, &full),
    }
    .map_err(|e| SetupError::field("robot.spheres", e))?;
    Ok((chain, spheres))
}

impl RobotAgent {
    /// The robot's executive for a cell; the arm starts at `q_home`.
    pub fn new(cell: &Cell, q_home: &[f64]) -> Result<Self, SetupError> {
        let f = &cell.file;
        let (chain, spheres) = arm_model(cell)?;
        chain.check_q(q_home, true).map_err(|e| SetupError::field("robot.home", e))?;
        let base = recell_sim::base::BaseModel::by_name(&f.robot.base)
            .ok_or_else(|| SetupError::field("robot.base", format!("unknown base '{}'", f.robot.base)))?;
        let w = &f.workbench;
        let n = &f.robot.nav;
        let inst = &cell.instance;
        let params = AgentParams {
            stations: cell.zones.iter().map(|z| z.robot_station).collect(),
            targets_in_pack: cell.zones.iter().map(|z| z.robot_target_in_pack).collect(),
            base_from_arm: cell.base_from_arm(),
            tracker: TrackerParams {
                gain: n.gain,
                accel_m_s2: n.accel_m_s2,
                v_max_m_s: n.v_max_m_s,
                omega_max_rad_s: n.omega_max_rad_s,
                goal_tolerance_m: n.goal_tolerance_m,
            },
            table: TableField {
                center: Point2::new(w.center_m[0], w.center_m[1]),
                heading_rad: 0.0,
                half_size: Vector2::new(w.field_size_m[0] / 2.0, w.field_size_m[1] / 2.0),
                k: w.field_k,
                gamma: w.field_gamma,
            },
            goal_sigma: n.goal_sigma,
            operator_beta: n.operator_beta,
            operator_gamma: gamma_for_gradient_fraction(n.operator_field_radius_m, 0.3).unwrap_or(1.0),
            base_radius_m: base.radius_m,
            task: f.robot.task,
            control: f.robot.control,
            pause_task_when_repelled: f.safety.pause_task_when_repelled,
            pose_jump_m: n.pose_jump_m,
            pose_jump_hold_s: n.pose_jump_hold_s,
            v_max_m_s: n.v_max_m_s,
            gaze: f.gaze.filter(|g| g.enabled),
        };
        let robot_agent =
            inst.agents.iter().find(|a| a.kind == AgentKind::Robot).ok_or(SetupError::NoAgent("robot"))?;
        let mut supervisor = f.safety.supervisor;
        supervisor.log_capacity = supervisor.log_capacity.min(1024);
        let data = ChainData::new(&chain);
        Ok(Self {
            phase: RobotPhase::Select,
            tool: None,
            events: Vec::new(),
            task_ids: inst.tasks.iter().map(|t| t.id.clone()).collect(),
            task_zone: inst.tasks.iter().map(|t| t.zone).collect(),
            task_tool: inst.tasks.iter().map(|t| t.mode(AgentKind::Robot).map(|m| m.tool)).collect(),
            task_duration_s: inst
                .tasks
                .iter()
                .map(|t| t.mode(AgentKind::Robot).map_or(0.0, |m| m.duration_s))
                .collect(),
            zone_positions: inst
                .zones
                .iter()
                .map(|z| z.position_m.map_or(Point2::origin(), |p| Point2::new(p[0], p[1])))
                .collect(),
            tool_change_s: robot_agent.tool_change_s,
            chain,
            spheres,
            cell_params: params,
            arm: None,
            nav: None,
            arm_sup: SafetySupervisor::new(supervisor).map_err(|e| SetupError::field("safety.supervisor", e))?,
            base_sup: SafetySupervisor::new(supervisor).map_err(|e| SetupError::field("safety.supervisor", e))?,
            localisation: None,
            data,
            last_pose: None,
            last_base_cmd: PlanarTwist::default(),
            jump_hold_until_s: f64::NEG_INFINITY,
            watch: None,
            unresponsive: false,
            last_operator_time_s: f64::NEG_INFINITY,
            last_operator_center: None,
            operator_speed_m_s: 0.0,
            base_in_stop: false,
            arm_in_stop: false,
            stop_events: 0,
        })
    }

    /// Replaces the cell's gaze cue (None: no cue).
    pub fn set_gaze(&mut self, gaze: Option<crate::cell::GazeSection>) {
        self.cell_params.gaze = gaze.filter(|g| g.enabled);
    }

    /// The reduced arm chain the agent controls.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The arm's sphere model.
    pub fn sphere_model(&self) -> &SphereModel {
        &self.spheres
    }

    /// The arm controller of the current task (for its spheres and distances).
    pub fn arm_controller(&self) -> Option<&ArmController> {
        self.arm.as_ref().map(|(c, _)| c)
    }

    /// The current task cycle.
    pub fn task_cycle(&self) -> Option<&TaskCycle> {
        self.arm.as_ref().map(|(_, t)| t)
    }

    /// Protective stops (entries into the stopped state) of arm and base.
    pub fn protective_stops(&self) -> usize {
        self.arm_sup.protective_stops() + self.base_sup.protective_stops()
    }

    /// Ticks the supervisors stopped the robot.
    pub fn stop_ticks(&self) -> usize {
        self.arm_sup.stop_ticks() + self.base_sup.stop_ticks()
    }

    /// Whether the agent is waiting for the markers to be seen.
    pub fn wants_localisation(&self, now_s: f64) -> Option<usize> {
        match self.phase {
            RobotPhase::Localise { task, next_s, .. } if now_s >= next_s => Some(task),
            _ => None,
        }
    }

    /// Hands over the result of a localisation attempt.
    pub fn deliver_localisation(&mut self, now_s: f64, result: Result<Localisation, LocaliseError>) {
        let RobotPhase::Localise { task, attempts, .. } = self.phase else { return };
        match result {
            Ok(l) => {
                self.localisation = Some(l);
                self.event(
                    now_s,
                    EventKind::Localised { markers: l.markers, rms_px: l.rms_px, attempts: attempts + 1 },
                    Some(task),
                );
                self.phase = RobotPhase::WaitZone { task };
            }
            Err(why) => {
                if attempts == 0 || attempts.is_multiple_of(10) {
                    self.event(
                        now_s,
                        EventKind::LocalisationFailed { attempt: attempts + 1, reason: why.to_string() },
                        Some(task),
                    );
                }
                self.phase = RobotPhase::Localise { task, attempts: attempts + 1, next_s: now_s + LOCALISE_RETRY_S };
            }
        }
    }

    /// Gives up the task the robot is driving to, localising or waiting for
    /// (not one the arm works on): the robot chooses again. Used when a new
    /// plan takes the task away from the robot.
    pub fn abandon_task(&mut self) -> Option<usize> {
        let task = match self.phase {
            RobotPhase::Drive { task }
            | RobotPhase::ToolChange { task, .. }
            | RobotPhase::Localise { task, .. }
            | RobotPhase::WaitZone { task } => task,
            _ => return None,
        };
        self.nav = None;
        self.localisation = None;
        self.phase = RobotPhase::Select;
        Some(task)
    }

    /// The localisation used by the current task.
    pub fn localisation(&self) -> Option<Localisation> {
        self.localisation
    }

    /// Events since the last call.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    fn event(&mut self, t_s: f64, kind: EventKind, task: Option<usize>) {
        self.events.push(Event { t_s, task: task.map(|t| self.task_ids[t].clone()), kind });
    }

    /// The task being worked on (any phase but select/done).
    pub fn current_task(&self) -> Option<usize> {
        match self.phase {
            RobotPhase::Drive { task }
            | RobotPhase::ToolChange { task, .. }
            | RobotPhase::Localise { task, .. }
            | RobotPhase::WaitZone { task }
            | RobotPhase::Arm { task } => Some(task),
            RobotPhase::Select | RobotPhase::Done => None,
        }
    }

    /// A short status text.
    pub fn status(&self) -> String {
        let id = |t: usize| self.task_ids[t].as_str();
        match self.phase {
            RobotPhase::Select => "robot: choosing".into(),
            RobotPhase::Drive { task } => format!("robot: driving to {}", id(task)),
            RobotPhase::ToolChange { task, .. } => format!("robot: tool change for {}", id(task)),
            RobotPhase::Localise { task, attempts, .. } if attempts > 0 => {
                format!("robot: markers not seen ({attempts} attempts), {} waits", id(task))
            }
            RobotPhase::Localise { task, .. } => format!("robot: localising for {}", id(task)),
            RobotPhase::WaitZone { task } => format!("robot: waiting for {}", id(task)),
            RobotPhase::Arm { task } => format!("robot: {}", id(task)),
            RobotPhase::Done => "robot: done".into(),
        }
    }

    fn choose(&mut self, dispatch: &mut Dispatcher, gazed_zone: Option<usize>, now_s: f64) -> Option<usize> {
        let remaining = dispatch.remaining(AgentKind::Robot);
        let first = *remaining.first()?;
        if let (Some(g), Some(zone)) = (self.cell_params.gaze, gazed_zone) {
            let gazed = self.zone_positions[zone];
            let far = |t: usize| (self.zone_positions[self.task_zone[t]] - gazed).norm() > g.avoid_radius_m;
            if !far(first) {
                let pick = remaining
                    .iter()
                    .take(g.lookahead)
                    .copied()
                    .find(|t| far(*t) && dispatch.ready(*t, AgentKind::Robot));
                if let Some(t) = pick {
                    dispatch.prefer(t, AgentKind::Robot);
                    self.event(
                        now_s,
                        EventKind::GazeReorder { zone, instead_of: self.task_ids[first].clone() },
                        Some(t),
                    );
                    return Some(t);
                }
            }
        }
        Some(first)
    }

    fn track_operator(&mut self, op: &OperatorCapsules) {
        if op.time_s > self.last_operator_time_s {
            if let Some(c) = operator_center(op) {
                if let Some(prev) = self.last_operator_center {
                    let dt = op.time_s - self.last_operator_time_s;
                    if dt > 1e-6 && dt < 0.5 {
                        let v = (c - prev).norm() / dt;
                        self.operator_speed_m_s = 0.7 * self.operator_speed_m_s + 0.3 * v;
                    }
                }
                self.last_operator_center = Some(c);
            }
            self.last_operator_time_s = op.time_s;
        }
    }

    /// Checks the pose stream for jumps and the base for not following its
    /// commands. Returns whether the base may move.
    fn base_may_move(&mut self, p: &Perception, now_s: f64, dt: f64) -> bool {
        let Some(pose) = p.base_pose else {
            self.last_pose = None;
            return false;
        };
        if let Some((t0, before)) = self.last_pose {
            let elapsed = (now_s - t0).max(dt);
            let moved = (pose.position - before.position).norm();
            let possible = self.cell_params.v_max_m_s * elapsed + 0.05;
            if moved > possible.max(self.cell_params.pose_jump_m) {
                self.jump_hold_until_s = now_s + self.cell_params.pose_jump_hold_s;
                self.event(
                    now_s,
                    EventKind::PoseJump {
                        moved_m: moved,
                        elapsed_s: elapsed,
                        hold_s: self.cell_params.pose_jump_hold_s,
                    },
                    self.current_task(),
                );
                // A new drive plan from the new pose.
                if let RobotPhase::Drive { .. } = self.phase {
                    self.nav = None;
                }
            }
        }
        // Not following commands: over UNRESPONSIVE_S of commanded motion the
        // pose moved less than a quarter of what was commanded.
        let cmd = self.last_base_cmd;
        if cmd.v_m_s.abs() > 1e-3 || cmd.omega_rad_s.abs() > 1e-3 {
            let w = self.watch.get_or_insert((now_s, pose, 0.0, 0.0));
            w.2 += cmd.v_m_s * dt;
            w.3 += cmd.omega_rad_s * dt;
            if now_s - w.0 >= UNRESPONSIVE_S {
                let (_, start, lin, ang) = *w;
                let moved = (pose.position - start.position).norm();
                let turned = recell_nav::control::wrap_angle(pose.heading_rad - start.heading_rad);
                let stuck = (lin.abs() > UNRESPONSIVE_MIN_M && moved < 0.25 * lin.abs())
                    || (ang.abs() > UNRESPONSIVE_MIN_RAD && (turned * ang.signum()) < 0.25 * ang.abs());
                if stuck && !self.unresponsive {
                    self.unresponsive = true;
                    self.event(
                        now_s,
                        EventKind::BaseUnresponsive {
                            commanded_m: lin,
                            commanded_rad: ang,
                            moved_m: moved,
                            turned_rad: turned,
                        },
                        self.current_task(),
                    );
                } else if !stuck && self.unresponsive {
                    self.unresponsive = false;
                    self.event(now_s, EventKind::BaseResponding, self.current_task());
                }
                self.watch = Some((now_s, pose, 0.0, 0.0));
            }
        } else {
            self.watch = None;
        }
        self.last_pose = Some((now_s, pose));
        now_s >= self.jump_hold_until_s
    }

    fn start_drive(&mut self, task: usize, pose: &Pose2) -> bool {
        let Some(station) = self.cell_params.stations[self.task_zone[task]] else { return false };
        let heading_err = recell_nav::control::wrap_angle(station.heading_rad - pose.heading_rad).abs();
        if (station.position - pose.position).norm() < AT_STATION_M && heading_err < AT_STATION_RAD {
            return false;
        }
        let mut field = Field::new(Goal { position: station.position, sigma: self.cell_params.goal_sigma });
        field.tables.push(self.cell_params.table);
        field.repulsors.push(Repulsor {
            center: Point2::new(1e6, 1e6),
            beta: self.cell_params.operator_beta,
            gamma: self.cell_params.operator_gamma,
        });
        // Eq. 4.19's speed profile alone orbits a goal that lies inside the
        // turning radius v₀/ω_max (a station next to the start): the speed
        // is scaled by the alignment with the field's direction, so the base
        // turns before it drives.
        let params = WorkbenchParams {
            goal_heading_rad: Some(station.heading_rad),
            align_speed: true,
            ..WorkbenchParams::default()
        };
        self.nav = Some(Workbench::new(self.cell_params.tracker, field, params));
        true
    }

    fn start_arm(&mut self, task: usize, pose: &Pose2, q: &[f64]) -> Result<(), TaskStartError> {
        let arm_error = |e: &dyn std::fmt::Display| TaskStartError::Arm(e.to_string());
        let loc = self.localisation.ok_or(TaskStartError::NotLocalised)?;
        let target = self.cell_params.targets_in_pack[self.task_zone[task]].ok_or(TaskStartError::NoTarget)?;
        let arm_from_base = self.cell_params.base_from_arm.inverse();
        let mut above = arm_from_base * loc.base_from_pack * target;
        above.z += self.cell_params.task.hover_m;
        forward_kinematics(&self.chain, &mut self.data, q).map_err(|e| arm_error(&e))?;
        let home = self.data.base_from_tcp();
        let t = &self.cell_params.task;
        let work_s = (self.task_duration_s[task] - t.approach_s - t.lift_s - t.return_s).max(1.0);
        let params = TaskCycleParams {
            above_bolt_m: [above.x, above.y, above.z],
            approach_s: t.approach_s,
            wait_s: work_s,
            lift_m: t.lift_m,
            lift_s: t.lift_s,
            return_s: t.return_s,
            position_tolerance_m: 0.01,
        };
        let cycle = TaskCycle::new(params, home).map_err(|e| arm_error(&e))?;
        let world_from_arm = world_from_base(pose) * self.cell_params.base_from_arm;
        let ctl = ArmController::new(
            self.chain.clone(),
            self.spheres.clone(),
            self.cell_params.control,
            world_from_arm,
            None,
        )
        .map_err(|e| arm_error(&e))?;
        self.arm = Some((ctl, cycle));
        Ok(())
    }

    /// One tick: advances the phase, returns the commands. `dispatch` is
    /// shared with the operator's side.
    pub fn step(&mut self, p: &Perception, dispatch: &mut Dispatcher, dt: f64) -> RobotCommand {
        let now = p.now_s;
        let dof = self.chain.dof();
        let mut out = RobotCommand {
            base: PlanarTwist::default(),
            arm_qdot: [0.0; MAX_DOF],
            dof,
            verdict: Verdict::Pass,
            protective_distance_m: 0.0,
            repulsion_ratio: 0.0,
        };
        self.track_operator(p.operator);
        let may_move = self.base_may_move(p, now, dt);
        // Phase transitions that need no motion.
        loop {
            match self.phase {
                RobotPhase::Select => match self.choose(dispatch, p.gazed_zone, now) {
                    None => {
                        self.phase = RobotPhase::Done;
                        self.event(now, EventKind::RobotDone, None);
                    }
                    Some(task) => {
                        self.localisation = None;
                        let Some(pose) = p.base_pose else { break };
                        if self.start_drive(task, &pose) {
                            self.event(now, EventKind::DriveStart { zone: self.task_zone[task] }, Some(task));
                            self.phase = RobotPhase::Drive { task };
                        } else {
                            self.phase = self.after_drive(task, now);
                        }
                    }
                },
                RobotPhase::ToolChange { task, until_s } if now >= until_s => {
                    self.tool = self.task_tool[task];
                    self.phase = RobotPhase::Localise { task, attempts: 0, next_s: now };
                }
                RobotPhase::WaitZone { task } if dispatch.ready(task, AgentKind::Robot) => {
                    let (Some(pose), Some(q)) = (p.base_pose, p.q) else { break };
                    match self.start_arm(task, &pose, q) {
                        Ok(()) => {
                            dispatch.start(task, AgentKind::Robot, now);
                            self.event(now, EventKind::TaskStart { agent: AgentKind::Robot }, Some(task));
                            self.phase = RobotPhase::Arm { task };
                        }
                        Err(e) => {
                            self.event(now, EventKind::TaskError { reason: e.to_string() }, Some(task));
                            self.phase = RobotPhase::Localise { task, attempts: 0, next_s: now + LOCALISE_RETRY_S };
                        }
                    }
                }
                _ => break,
            }
        }

        match self.phase {
            RobotPhase::Drive { task } => {
                let Some(pose) = p.base_pose.filter(|_| may_move) else {
                    self.last_base_cmd = PlanarTwist::default();
                    return out;
                };
                if self.nav.is_none() && !self.start_drive(task, &pose) {
                    self.phase = self.after_drive(task, now);
                    return out;
                }
                let nav = self.nav.as_mut().expect("drive has a controller");
                if let Some(c) = operator_center(p.operator) {
                    nav.tracker.field.repulsors[0].center = c;
                }
                let cmd = nav.step(Some(&pose), dt);
                if nav.reached() {
                    self.nav = None;
                    self.event(now, EventKind::DriveEnd { position_m: [pose.position.x, pose.position.y] }, Some(task));
                    self.phase = self.after_drive(task, now);
                    self.last_base_cmd = PlanarTwist::default();
                    return out;
                }
                let mut base = cmd;
                // SSM on the base: separation from the footprint, closing speed along the heading.
                let separation = base_operator_distance(&pose, self.cell_params.base_radius_m, p.operator);
                let closing = match operator_center(p.operator) {
                    Some(c) => {
                        let to = c - pose.position;
                        let n = to.norm();
                        if n > 1e-9 { base.v_m_s * pose.direction().dot(&(to / n)) } else { 0.0 }
                    }
                    None => 0.0,
                };
                let d = self.base_sup.check_base(
                    now,
                    p.operator.time_s,
                    separation,
                    closing,
                    self.operator_speed_m_s,
                    false,
                    &mut base,
                );
                self.note_decision(&d, true, now);
                out.verdict = d.verdict;
                out.protective_distance_m = d.terms.protective_m;
                if self.unresponsive {
                    // Keep commanding (so a recovered base goes on) but slowly.
                    base.v_m_s *= 0.5;
                }
                out.base = base;
                self.last_base_cmd = base;
            }
            RobotPhase::Arm { task } => {
                self.last_base_cmd = PlanarTwist::default();
                let Some(q) = p.q else { return out };
                let Some((ctl, cycle)) = self.arm.as_mut() else { return out };
                let rate = 1.0;
                let (target, ff) = cycle.reference(rate);
                let input =
                    ArmInput { q, target_in_base: target, feedforward_in_base: ff, operator: p.operator, others: &[] };
                let mut cmd = match ctl.step(&input, dt) {
                    Ok(c) => c,
                    Err(e) => {
                        self.event(now, EventKind::ArmError { reason: e.to_string() }, Some(task));
                        return out;
                    }
                };
                let d = self.arm_sup.check_arm(ctl, p.operator, now, q, &mut cmd);
                out.verdict = d.verdict;
                out.protective_distance_m = d.terms.protective_m;
                out.repulsion_ratio = cmd.max_repulsion_ratio;
                let clock = if self.cell_params.pause_task_when_repelled {
                    ((1.0 - cmd.max_repulsion_ratio) * d.scale).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let tcp = Point3::from(ctl.data().base_from_tcp().translation.vector);
                cycle.advance(dt, &tcp, clock);
                out.arm_qdot[..dof].copy_from_slice(&cmd.qdot[..dof]);
                let done = cycle.phase() == recell_arm::Phase::Done;
                self.note_decision(&d, false, now);
                if done {
                    dispatch.finish(task, now);
                    self.event(now, EventKind::TaskEnd { agent: AgentKind::Robot }, Some(task));
                    self.arm = None;
                    self.phase = RobotPhase::Select;
                }
            }
            _ => {
                self.last_base_cmd = PlanarTwist::default();
            }
        }
        out
    }

    fn after_drive(&mut self, task: usize, now: f64) -> RobotPhase {
        let tool = self.task_tool[task];
        if tool.is_some() && tool != self.tool {
            self.event(now, EventKind::ToolChange { duration_s: self.tool_change_s }, Some(task));
            RobotPhase::ToolChange { task, until_s: now + self.tool_change_s }
        } else {
            RobotPhase::Localise { task, attempts: 0, next_s: now }
        }
    }

    fn note_decision(&mut self, d: &Decision, base: bool, now: f64) {
        let stopped = d.verdict == Verdict::ProtectiveStop;
        let was = if base { &mut self.base_in_stop } else { &mut self.arm_in_stop };
        let entered = stopped && !*was;
        *was = stopped;
        if entered {
            self.stop_events += 1;
            let task = self.current_task();
            let part = if base { RobotPart::Base } else { RobotPart::Arm };
            self.event(
                now,
                EventKind::ProtectiveStop { part, reason: format!("{:?}", d.reason), separation_m: d.separation_m },
                task,
            );
        }
    }
}
