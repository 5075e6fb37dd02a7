//! The robot's executive: its phases, task selection and the tick.

use nalgebra::{Isometry3, Point2, Point3, Vector2};
use recell_arm::{ArmController, ArmInput, Decision, SafetySupervisor, SphereModel, TaskCycle, Verdict};
use recell_core::planar::PlanarTwist;
use recell_kin::{Chain, ChainData, MAX_DOF};
use recell_nav::analysis::gamma_for_gradient_fraction;
use recell_nav::field::TableField;
use recell_nav::{Pose2, TrackerParams, Workbench};
use recell_plan::AgentKind;

use super::arm::arm_model;
use super::base::{base_operator_distance, operator_center};
use super::{Dispatcher, Perception, RobotCommand, RobotPhase};
use crate::cell::Cell;
use crate::error::{LocaliseError, SetupError};
use crate::types::{Event, EventKind, Localisation, RobotPart};

/// How long to wait between localisation attempts, s.
const LOCALISE_RETRY_S: f64 = 1.0;

/// The robot's executive.
pub struct RobotAgent {
    /// Current phase.
    pub phase: RobotPhase,
    /// The tool held (index into the instance's tools).
    pub tool: Option<usize>,
    /// Events since the last [`RobotAgent::take_events`].
    pub(super) events: Vec<Event>,
    pub(super) task_ids: Vec<String>,
    pub(super) task_zone: Vec<usize>,
    pub(super) task_tool: Vec<Option<usize>>,
    pub(super) task_duration_s: Vec<f64>,
    pub(super) zone_positions: Vec<Point2<f64>>,
    pub(super) tool_change_s: f64,
    pub(super) chain: Chain,
    pub(super) spheres: SphereModel,
    pub(super) cell_params: AgentParams,
    pub(super) arm: Option<(ArmController, TaskCycle)>,
    pub(super) nav: Option<Workbench>,
    pub(super) arm_sup: SafetySupervisor,
    pub(super) base_sup: SafetySupervisor,
    pub(super) localisation: Option<Localisation>,
    pub(super) data: ChainData,
    pub(super) last_pose: Option<(f64, Pose2)>,
    pub(super) last_base_cmd: PlanarTwist,
    pub(super) jump_hold_until_s: f64,
    pub(super) watch: Option<(f64, Pose2, f64, f64)>,
    pub(super) unresponsive: bool,
    pub(super) last_operator_time_s: f64,
    pub(super) last_operator_center: Option<Point2<f64>>,
    pub(super) operator_speed_m_s: f64,
    pub(super) base_in_stop: bool,
    pub(super) arm_in_stop: bool,
    pub(super) stop_events: usize,
}

/// The cell's numbers the agent needs, copied out of the cell.
#[derive(Debug, Clone)]
pub(super) struct AgentParams {
    pub(super) stations: Vec<Option<Pose2>>,
    pub(super) targets_in_pack: Vec<Option<Point3<f64>>>,
    pub(super) base_from_arm: Isometry3<f64>,
    pub(super) tracker: TrackerParams,
    pub(super) table: TableField,
    pub(super) goal_sigma: f64,
    pub(super) operator_beta: f64,
    pub(super) operator_gamma: f64,
    pub(super) base_radius_m: f64,
    pub(super) task: crate::cell::ArmTaskSection,
    pub(super) control: recell_arm::ControllerParams,
    pub(super) pause_task_when_repelled: bool,
    pub(super) pose_jump_m: f64,
    pub(super) pose_jump_hold_s: f64,
    pub(super) v_max_m_s: f64,
    pub(super) gaze: Option<crate::cell::GazeSection>,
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

    pub(super) fn event(&mut self, t_s: f64, kind: EventKind, task: Option<usize>) {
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
