//! The robot's executive: its phases, task selection and the tick.

use nalgebra::Point3;
use recell_arm::{ArmController, ArmInput, Decision, SphereModel, TaskCycle, Verdict};
use recell_core::planar::PlanarTwist;
use recell_kin::{Chain, MAX_DOF};
use recell_plan::AgentKind;

use recell_arm::distances::operator_distance;
use recell_core::skeleton::OperatorCapsules;
use recell_kin::forward_kinematics;
use recell_nav::Pose2;

use super::base::{base_operator_distance, operator_center};
use super::config::AgentConfig;
use super::state::AgentState;
use super::{Dispatcher, Perception, RobotCommand, RobotPhase};
use crate::cell::{Cell, GazeSection, world_from_base};
use crate::error::{LocaliseError, SetupError};
use crate::types::{Event, EventKind, Localisation, RobotPart};

/// How long to wait between localisation attempts, s.
const LOCALISE_RETRY_S: f64 = 1.0;

/// The robot's executive: its configuration (set when it is built from the
/// cell, never changed after) and its state (what changes as it runs).
pub struct RobotAgent {
    pub(super) config: AgentConfig,
    pub(super) state: AgentState,
}

impl RobotAgent {
    /// The robot's executive for a cell, with the cell's gaze cue; the arm
    /// starts at `q_home`.
    pub fn new(cell: &Cell, q_home: &[f64]) -> Result<Self, SetupError> {
        Self::with_gaze(cell, q_home, cell.file.gaze)
    }

    /// The robot's executive for a cell with the gaze cue `gaze` in place
    /// of the cell's (None: no cue); the arm starts at `q_home`.
    pub fn with_gaze(cell: &Cell, q_home: &[f64], gaze: Option<GazeSection>) -> Result<Self, SetupError> {
        let config = AgentConfig::new(cell, q_home, gaze)?;
        let state = AgentState::new(&config)?;
        Ok(Self { config, state })
    }

    /// Where the robot is in its task.
    pub fn phase(&self) -> RobotPhase {
        self.state.phase
    }

    /// The tool held (index into the instance's tools).
    pub fn tool(&self) -> Option<usize> {
        self.state.tool
    }

    /// The reduced arm chain the agent controls.
    pub fn chain(&self) -> &Chain {
        &self.config.chain
    }

    /// The arm's sphere model.
    pub fn sphere_model(&self) -> &SphereModel {
        &self.config.spheres
    }

    /// The arm controller of the current task (for its spheres and distances).
    pub fn arm_controller(&self) -> Option<&ArmController> {
        self.state.arm.as_ref().map(|(c, _)| c)
    }

    /// The current task cycle.
    pub fn task_cycle(&self) -> Option<&TaskCycle> {
        self.state.arm.as_ref().map(|(_, t)| t)
    }

    /// Protective stops (entries into the stopped state) of arm and base.
    pub fn protective_stops(&self) -> usize {
        self.state.arm_sup.protective_stops() + self.state.base_sup.protective_stops()
    }

    /// Ticks the supervisors stopped the robot.
    pub fn stop_ticks(&self) -> usize {
        self.state.arm_sup.stop_ticks() + self.state.base_sup.stop_ticks()
    }

    /// Whether the agent is waiting for the markers to be seen.
    pub fn wants_localisation(&self, now_s: f64) -> Option<usize> {
        match self.state.phase {
            RobotPhase::Localise { task, next_s, .. } if now_s >= next_s => Some(task),
            _ => None,
        }
    }

    /// Hands over the result of a localisation attempt.
    pub fn deliver_localisation(&mut self, now_s: f64, result: Result<Localisation, LocaliseError>) {
        let RobotPhase::Localise { task, attempts, .. } = self.state.phase else { return };
        match result {
            Ok(l) => {
                self.state.localisation = Some(l);
                self.event(
                    now_s,
                    EventKind::Localised { markers: l.markers, rms_px: l.rms_px, attempts: attempts + 1 },
                    Some(task),
                );
                self.state.phase = RobotPhase::WaitZone { task };
            }
            Err(why) => {
                if attempts == 0 || attempts.is_multiple_of(10) {
                    self.event(
                        now_s,
                        EventKind::LocalisationFailed { attempt: attempts + 1, reason: why.to_string() },
                        Some(task),
                    );
                }
                self.state.phase =
                    RobotPhase::Localise { task, attempts: attempts + 1, next_s: now_s + LOCALISE_RETRY_S };
            }
        }
    }

    /// Gives up the task the robot is driving to, localising or waiting for
    /// (not one the arm works on): the robot chooses again. Used when a new
    /// plan takes the task away from the robot.
    pub fn abandon_task(&mut self) -> Option<usize> {
        let task = match self.state.phase {
            RobotPhase::Drive { task }
            | RobotPhase::ToolChange { task, .. }
            | RobotPhase::Localise { task, .. }
            | RobotPhase::WaitZone { task } => task,
            _ => return None,
        };
        self.state.nav = None;
        self.state.localisation = None;
        self.state.phase = RobotPhase::Select;
        Some(task)
    }

    /// The localisation used by the current task.
    pub fn localisation(&self) -> Option<Localisation> {
        self.state.localisation
    }

    /// Events since the last call.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.state.events)
    }

    pub(super) fn event(&mut self, t_s: f64, kind: EventKind, task: Option<usize>) {
        self.state.events.push(Event { t_s, task: task.map(|t| self.config.task_ids[t].clone()), kind });
    }

    /// The task being worked on (any phase but select/done).
    pub fn current_task(&self) -> Option<usize> {
        match self.state.phase {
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
        let id = |t: usize| self.config.task_ids[t].as_str();
        match self.state.phase {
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
        if let (Some(g), Some(zone)) = (self.config.gaze, gazed_zone) {
            let gazed = self.config.zone_positions[zone];
            let far =
                |t: usize| (self.config.zone_positions[self.config.task_zone[t]] - gazed).norm() > g.avoid_radius_m;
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
                        EventKind::GazeReorder { zone, instead_of: self.config.task_ids[first].clone() },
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
        let dof = self.config.chain.dof();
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
            match self.state.phase {
                RobotPhase::Select => match self.choose(dispatch, p.gazed_zone, now) {
                    None => {
                        self.state.phase = RobotPhase::Done;
                        self.event(now, EventKind::RobotDone, None);
                    }
                    Some(task) => {
                        self.state.localisation = None;
                        let Some(pose) = p.base_pose else { break };
                        if self.start_drive(task, &pose) {
                            self.event(now, EventKind::DriveStart { zone: self.config.task_zone[task] }, Some(task));
                            self.state.phase = RobotPhase::Drive { task };
                        } else {
                            self.state.phase = self.after_drive(task, now);
                        }
                    }
                },
                // A re-plan gave the robot work after it had run out of it.
                RobotPhase::Done if !dispatch.remaining(AgentKind::Robot).is_empty() => {
                    self.state.phase = RobotPhase::Select;
                }
                RobotPhase::ToolChange { task, until_s } if now >= until_s => {
                    self.state.tool = self.config.task_tool[task];
                    self.state.phase = RobotPhase::Localise { task, attempts: 0, next_s: now };
                }
                RobotPhase::WaitZone { task } if dispatch.ready(task, AgentKind::Robot) => {
                    let (Some(pose), Some(q)) = (p.base_pose, p.q) else { break };
                    match self.start_arm(task, &pose, q) {
                        Ok(()) => {
                            dispatch.start(task, AgentKind::Robot, now);
                            self.event(now, EventKind::TaskStart { agent: AgentKind::Robot }, Some(task));
                            self.state.phase = RobotPhase::Arm { task };
                        }
                        Err(e) => {
                            self.event(now, EventKind::TaskError { reason: e.to_string() }, Some(task));
                            self.state.phase =
                                RobotPhase::Localise { task, attempts: 0, next_s: now + LOCALISE_RETRY_S };
                        }
                    }
                }
                _ => break,
            }
        }

        match self.state.phase {
            RobotPhase::Drive { task } => {
                let Some(pose) = p.base_pose.filter(|_| may_move) else {
                    self.state.last_base_cmd = PlanarTwist::default();
                    return out;
                };
                if self.state.nav.is_none() && !self.start_drive(task, &pose) {
                    self.state.phase = self.after_drive(task, now);
                    return out;
                }
                let nav = self.state.nav.as_mut().expect("drive has a controller");
                if let Some(c) = operator_center(p.operator) {
                    nav.tracker.field.repulsors[0].center = c;
                }
                let cmd = nav.step(Some(&pose), dt);
                if nav.reached() {
                    self.state.nav = None;
                    self.event(now, EventKind::DriveEnd { position_m: [pose.position.x, pose.position.y] }, Some(task));
                    self.state.phase = self.after_drive(task, now);
                    self.state.last_base_cmd = PlanarTwist::default();
                    return out;
                }
                let mut base = cmd;
                // SSM on the base: the separation of the whole robot (its
                // footprint and the arm's spheres, the arm carried as it is,
                // which reach beyond the footprint), and how fast this
                // command closes it: the separation one tick along the
                // command, less this one.
                let separation = self.robot_separation(&pose, p.q, p.operator);
                let ahead = pose_after(&pose, &base, dt);
                let closing = if dt > 0.0 && separation.is_finite() {
                    (separation - self.robot_separation(&ahead, None, p.operator)) / dt
                } else {
                    0.0
                };
                let d = self.state.base_sup.check_base(
                    now,
                    p.operator.time_s,
                    separation,
                    closing,
                    self.state.operator_speed_m_s,
                    false,
                    &mut base,
                );
                self.note_decision(&d, true, now);
                out.verdict = d.verdict;
                out.protective_distance_m = d.terms.protective_m;
                if self.state.unresponsive {
                    // Keep commanding (so a recovered base goes on) but slowly.
                    base.v_m_s *= 0.5;
                }
                out.base = base;
                self.state.last_base_cmd = base;
            }
            RobotPhase::Arm { task } => {
                self.state.last_base_cmd = PlanarTwist::default();
                let Some(q) = p.q else { return out };
                let Some((ctl, cycle)) = self.state.arm.as_mut() else { return out };
                let rate = 1.0;
                let (target, ff) = cycle.reference(rate);
                let input =
                    ArmInput { q, target_in_base: target, feedforward_in_base: ff, operator: p.operator, others: &[] };
                let mut cmd = match ctl.step(&input, dt) {
                    Ok(c) => c,
                    Err(e) => {
                        // The arm holds still for as long as its controller
                        // fails (a clock that does not advance, a skeleton
                        // that breaks the distance arithmetic); the fault is
                        // told once, when it begins, not on every tick.
                        if self.state.arm_fault_since_s.is_none() {
                            self.state.arm_fault_since_s = Some(now);
                            self.event(now, EventKind::ArmError { reason: e.to_string() }, Some(task));
                        }
                        return out;
                    }
                };
                if let Some(since) = self.state.arm_fault_since_s.take() {
                    // (`self.event` would borrow the controller's owner too.)
                    let kind = EventKind::ArmRecovered { after_s: now - since };
                    self.state.events.push(Event { t_s: now, task: Some(self.config.task_ids[task].clone()), kind });
                }
                let d = self.state.arm_sup.check_arm(ctl, p.operator, now, q, &mut cmd);
                out.verdict = d.verdict;
                out.protective_distance_m = d.terms.protective_m;
                out.repulsion_ratio = cmd.max_repulsion_ratio;
                let clock = if self.config.pause_task_when_repelled {
                    ((1.0 - cmd.max_repulsion_ratio) * d.scale).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let tcp = Point3::from(ctl.data().base_from_tcp().translation.vector);
                let lifting = cycle.phase() == recell_arm::Phase::Lift;
                cycle.advance(dt, &tcp, clock);
                out.arm_qdot[..dof].copy_from_slice(&cmd.qdot[..dof]);
                let done = cycle.phase() == recell_arm::Phase::Done;
                let abandoned = cycle.approach_short_by_m();
                let cut_short = cycle.lift_short_by_m().filter(|_| lifting && cycle.phase() != recell_arm::Phase::Lift);
                self.note_decision(&d, false, now);
                if let Some(short_m) = cut_short {
                    self.event(now, EventKind::LiftCutShort { short_m }, Some(task));
                }
                if done && let Some(short_m) = abandoned {
                    // The target is out of reach from where the base
                    // stands: the task is not done. The robot localises
                    // again; after two attempts a re-plan gives the task
                    // to the operator.
                    dispatch.release(task, AgentKind::Robot);
                    self.state.approach_failures[task] += 1;
                    let attempt = self.state.approach_failures[task];
                    self.event(now, EventKind::ApproachAbandoned { short_m, attempt }, Some(task));
                    self.state.arm = None;
                    self.state.localisation = None;
                    self.state.phase = RobotPhase::Localise { task, attempts: 0, next_s: now + LOCALISE_RETRY_S };
                } else if done {
                    dispatch.finish(task, now);
                    self.event(now, EventKind::TaskEnd { agent: AgentKind::Robot }, Some(task));
                    self.state.arm = None;
                    self.state.phase = RobotPhase::Select;
                }
            }
            _ => {
                self.state.last_base_cmd = PlanarTwist::default();
            }
        }
        out
    }

    fn after_drive(&mut self, task: usize, now: f64) -> RobotPhase {
        let tool = self.config.task_tool[task];
        if tool.is_some() && tool != self.state.tool {
            self.event(now, EventKind::ToolChange { duration_s: self.config.tool_change_s }, Some(task));
            RobotPhase::ToolChange { task, until_s: now + self.config.tool_change_s }
        } else {
            RobotPhase::Localise { task, attempts: 0, next_s: now }
        }
    }

    fn note_decision(&mut self, d: &Decision, base: bool, now: f64) {
        let stopped = d.verdict == Verdict::ProtectiveStop;
        let was = if base { &mut self.state.base_in_stop } else { &mut self.state.arm_in_stop };
        let entered = stopped && !*was;
        *was = stopped;
        if entered {
            self.state.stop_events += 1;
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

impl RobotAgent {
    /// The whole robot's separation from `operator` at base pose `pose`, m:
    /// the footprint's, and the arm spheres' with the arm at `q` (FK is
    /// evaluated when `q` is given; None reuses the last FK, for the same
    /// joints at another pose). Without joints ever given, the footprint's.
    fn robot_separation(&mut self, pose: &Pose2, q: Option<&[f64]>, operator: &OperatorCapsules) -> f64 {
        let footprint = base_operator_distance(pose, self.config.base_radius_m, operator);
        if let Some(q) = q {
            // While the base drives the arm holds still: FK at bit for bit
            // the joints of the last FK gives what `data` already holds.
            let same =
                self.state.drive_fk_q.as_ref().is_some_and(|(n, last)| {
                    *n == q.len() && q.iter().zip(last).all(|(a, b)| a.to_bits() == b.to_bits())
                });
            if !same {
                self.state.drive_arm_known = forward_kinematics(&self.config.chain, &mut self.state.data, q).is_ok();
                self.state.drive_fk_q = (q.len() <= MAX_DOF).then(|| {
                    let mut last = [0.0; MAX_DOF];
                    last[..q.len()].copy_from_slice(q);
                    (q.len(), last)
                });
            }
        }
        if !self.state.drive_arm_known {
            return footprint;
        }
        let world_from_arm = world_from_base(pose) * self.config.base_from_arm;
        self.config.spheres.place(&self.state.data, &world_from_arm, &mut self.state.drive_spheres);
        let arm = operator_distance(&self.state.drive_spheres, operator).unwrap_or(f64::INFINITY);
        footprint.min(arm)
    }
}

/// Where a unicycle base at `pose` is after `dt` s of `cmd`.
fn pose_after(pose: &Pose2, cmd: &PlanarTwist, dt: f64) -> Pose2 {
    let heading = pose.heading_rad + 0.5 * cmd.omega_rad_s * dt;
    Pose2::new(
        pose.position.x + cmd.v_m_s * dt * heading.cos(),
        pose.position.y + cmd.v_m_s * dt * heading.sin(),
        pose.heading_rad + cmd.omega_rad_s * dt,
    )
}
