//! Re-planning while the cell runs (beyond the dissertation, which planned
//! once). [`Replanner`] watches the execution for drift from the plan in
//! force: the operator's pace (executed over planned duration of the
//! finished operator tasks) off the planned one by more than
//! `replan.pace_margin`, a robot task that fails to start, a zone's markers
//! not seen after `replan.localisation_attempts`, or a target out of reach.
//! It then builds the *residual* problem from the cell's state — the tasks
//! not done, with done predecessors dropped; a running task kept on its
//! agent with its remaining time; the task each agent is committed to kept
//! on that agent; each agent starting in the zone of its last task; the
//! operator's durations scaled by the observed pace — and asks for a plan
//! ([`PlanRequest`]). The runtime never solves it itself, so the control
//! tick is never delayed: the driver solves it ([`PlanRequest::solve`],
//! inline in the simulator, on a worker thread on ROS 2) and hands the
//! answer back as an input ([`PlanReply`]). The new plan takes effect if
//! its cycle estimate beats the plan in force on the same residual problem
//! (or if the robot cannot do its task at all); precedence and zone
//! exclusion stay enforced by the [`Dispatcher`] whatever the plan.
//!
//! Simplification: the planner's agents hold no tool at the start, so the
//! estimates count one tool change too many per agent.

use recell_plan::sgs::Builder;
use recell_plan::{AgentKind, Instance, OptimizeOptions, Schedule, TaskSpec, optimize};

use crate::cell::{Cell, ReplanSection};
use crate::executive::{Dispatcher, RobotAgent, RobotPhase, TaskState};
use crate::types::{ReplanCause, TaskRecord};

/// Failed approaches to a task (its target out of reach) after which it
/// goes to the operator.
const OUT_OF_REACH_ATTEMPTS: u32 = 2;

/// A residual planning problem for the driver to solve.
#[derive(Debug, Clone)]
pub struct PlanRequest {
    /// Request number (the reply carries it back).
    pub id: u64,
    /// The residual problem.
    pub instance: Instance,
    /// The optimiser's fixed budget (no time limit, so the answer is the
    /// same on every machine).
    pub options: OptimizeOptions,
    /// When it was asked, s.
    pub t_s: f64,
    /// Cycle estimate of the plan in force on the residual problem, s.
    pub old_estimate_s: f64,
    /// Original task index of each residual task.
    task_of: Vec<usize>,
    /// The operator's pace the residual durations assume.
    pace: f64,
    /// The committed tasks, kept at the front of their agent's list.
    committed: [Option<usize>; 2],
    /// The robot's task that goes to the operator (markers lost).
    handed_over: Option<usize>,
}

impl PlanRequest {
    /// Solves the request with its budget.
    pub fn solve(&self) -> PlanReply {
        PlanReply { id: self.id, schedule: optimize(&self.instance, &self.options).best }
    }
}

/// The answer to a [`PlanRequest`].
#[derive(Debug, Clone, PartialEq)]
pub struct PlanReply {
    /// The request's number.
    pub id: u64,
    /// The residual problem's schedule.
    pub schedule: Schedule,
}

/// What applying a reply did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    /// Whether the new plan took effect.
    pub applied: bool,
    /// Cycle estimate of the plan it replaces, s.
    pub old_estimate_s: f64,
    /// Cycle estimate of the new plan, s.
    pub new_estimate_s: f64,
    /// Tasks that changed agent.
    pub reassigned: usize,
    /// The robot must give up the task it was committed to.
    pub abandon_robot_task: bool,
}

/// Drift detection and residual problems (see the module's documentation).
#[derive(Debug, Clone)]
pub struct Replanner {
    settings: ReplanSection,
    enabled: bool,
    pace: f64,
    pace_sum: f64,
    pace_count: usize,
    planned_start_s: Vec<f64>,
    last_zone: [usize; 2],
    cause: Option<ReplanCause>,
    pending: Option<PlanRequest>,
    next_id: u64,
    last_request_s: f64,
    lost: Option<usize>,
    handed_over: Vec<bool>,
}

impl Replanner {
    /// Watches the execution of `schedule`; `observes_operator`: the
    /// operator reports progress (without reports there is no drift to see).
    pub fn new(cell: &Cell, schedule: &Schedule, observes_operator: bool) -> Self {
        let inst = &cell.instance;
        let mut planned_start_s = vec![0.0; inst.tasks.len()];
        let mut last_zone = [0; 2];
        for (a, agent) in inst.agents.iter().enumerate() {
            last_zone[agent.kind.index()] = agent.start_zone;
            for t in &schedule.agents[a].tasks {
                planned_start_s[t.task] = t.start_s;
            }
        }
        Self {
            settings: cell.file.replan,
            enabled: cell.file.replan.enabled && observes_operator,
            pace: 1.0,
            pace_sum: 0.0,
            pace_count: 0,
            planned_start_s,
            last_zone,
            cause: None,
            pending: None,
            next_id: 1,
            last_request_s: f64::NEG_INFINITY,
            lost: None,
            handed_over: vec![false; inst.tasks.len()],
        }
    }

    /// The request waiting for an answer.
    pub fn pending(&self) -> Option<&PlanRequest> {
        self.pending.as_ref()
    }

    /// A task started: its zone is now the agent's.
    pub fn started(&mut self, kind: AgentKind, task_zone: usize) {
        self.last_zone[kind.index()] = task_zone;
    }

    /// A task finished: the operator's pace, the agent's zone.
    pub fn finished(&mut self, inst: &Instance, record: &TaskRecord) {
        let Some(k) = inst.task_index(&record.task) else { return };
        let task = &inst.tasks[k];
        let kind = if record.agent == AgentKind::Human.name() { AgentKind::Human } else { AgentKind::Robot };
        self.last_zone[kind.index()] = task.zone;
        if kind == AgentKind::Human
            && let Some(mode) = task.mode(AgentKind::Human)
            && mode.duration_s > 0.0
        {
            self.pace_sum += (record.end_s - record.start_s) / mode.duration_s;
            self.pace_count += 1;
        }
    }

    /// Asks for a plan at the next opportunity.
    pub fn request(&mut self, cause: ReplanCause) {
        if self.enabled && self.cause.is_none() {
            self.cause = Some(cause);
        }
    }

    /// The robot has tried `attempts` times to localise for `task`.
    pub fn localisation_attempts(&mut self, task: usize, attempts: u32) {
        if self.enabled && attempts >= self.settings.localisation_attempts && self.lost.is_none() {
            self.lost = Some(task);
            self.cause = Some(ReplanCause::LocalisationLost { attempts });
        }
    }

    /// The arm's approach to `task` has failed `attempts` times (its target
    /// out of reach): from the second, the task goes to the operator.
    pub fn out_of_reach(&mut self, task: usize, attempts: u32) {
        if self.enabled && attempts >= OUT_OF_REACH_ATTEMPTS && self.lost.is_none() {
            self.lost = Some(task);
            self.cause = Some(ReplanCause::OutOfReach { attempts });
        }
    }

    /// Whether a plan should be asked for now, and why.
    pub fn due(&mut self, inst: &Instance, dispatch: &Dispatcher, t_s: f64) -> Option<ReplanCause> {
        if !self.enabled || self.pending.is_some() || dispatch.all_done() {
            return None;
        }
        if let Some(lost) = self.lost
            && inst.tasks[lost].mode(AgentKind::Human).is_none()
        {
            // Nobody else can do it: the robot keeps trying.
            self.lost = None;
            self.cause = None;
        }
        if t_s - self.last_request_s < self.settings.min_interval_s && self.lost.is_none() {
            return None;
        }
        if let Some(cause) = self.cause.take() {
            return Some(cause);
        }
        if self.pace_count >= self.settings.min_observed_tasks {
            let ratio = self.pace_sum / self.pace_count as f64;
            if (ratio - self.pace).abs() > self.settings.pace_margin * self.pace {
                return Some(ReplanCause::OperatorPace { ratio });
            }
        }
        None
    }

    /// Builds the residual problem and keeps it as the pending request;
    /// returns the plan in force's cycle estimate, or None when the
    /// residual problem cannot be built (then no request is made).
    pub fn request_plan(
        &mut self,
        cell: &Cell,
        dispatch: &Dispatcher,
        agent: &RobotAgent,
        human_committed: Option<usize>,
        t_s: f64,
        cause: ReplanCause,
    ) -> Option<f64> {
        self.last_request_s = t_s;
        let inst = &cell.instance;
        let pace = match cause {
            ReplanCause::OperatorPace { ratio } => ratio,
            _ => self.pace,
        };
        let robot_committed = match agent.phase() {
            RobotPhase::Arm { .. } => None,
            _ => agent.current_task(),
        };
        let handed_over = self.lost.filter(|l| robot_committed == Some(*l));
        if self.lost.is_some() && handed_over.is_none() {
            // The robot moved on before the request: nothing to hand over.
            self.lost = None;
        }
        let not_done = |k: usize| !matches!(dispatch.states[k], TaskState::Done { .. });
        // A committed task stays first on its agent, so the tasks it still
        // waits for (transitively) must stay with the other agent: on the
        // same agent they would come after it, and both agents would wait.
        let robot_waits_for = committed_predecessors(inst, robot_committed, &not_done);
        let human_waits_for = committed_predecessors(inst, human_committed, &not_done);
        let task_of: Vec<usize> = (0..inst.tasks.len()).filter(|k| not_done(*k)).collect();
        if task_of.is_empty() {
            return None;
        }
        let mut specs: Vec<TaskSpec> = Vec::with_capacity(task_of.len());
        for &k in &task_of {
            let task = &inst.tasks[k];
            let mut spec = cell.task_specs.iter().find(|s| s.id == task.id)?.clone();
            spec.predecessors.retain(|p| inst.task_index(p).is_some_and(not_done));
            if let Some(h) = spec.human.as_mut() {
                h.duration_s *= pace;
            }
            if self.handed_over[k] || handed_over == Some(k) {
                if spec.human.is_some() {
                    spec.robot = None;
                }
            } else if robot_committed == Some(k) {
                spec.human = None;
            }
            if human_committed == Some(k) {
                spec.robot = None;
            }
            if robot_waits_for[k] && spec.human.is_some() {
                spec.robot = None;
            }
            if human_waits_for[k] && spec.robot.is_some() {
                spec.human = None;
            }
            if let TaskState::Running { agent, start_s } = dispatch.states[k] {
                let elapsed = t_s - start_s;
                match agent {
                    AgentKind::Human => spec.robot = None,
                    AgentKind::Robot => spec.human = None,
                }
                for m in [spec.human.as_mut(), spec.robot.as_mut()].into_iter().flatten() {
                    m.duration_s = (m.duration_s - elapsed).max(0.0);
                }
            }
            specs.push(spec);
        }
        // A task left with no mode cannot be planned (cannot happen: the
        // restrictions above keep the mode of the agent that has it).
        if specs.iter().any(|s| s.human.is_none() && s.robot.is_none()) {
            return None;
        }
        let mut plan_cell = cell.plan_cell.clone();
        for a in plan_cell.agents.iter_mut() {
            a.start_zone = inst.zones[self.last_zone[a.kind.index()]].id.clone();
        }
        let residual = Instance::new(&specs, &plan_cell).ok()?;
        // The plan in force on the residual problem: each task on the agent
        // whose list holds it, in the order of their planned starts.
        let agent_of_kind = |kind: AgentKind| residual.agents.iter().position(|a| a.kind == kind);
        let (human_agent, robot_agent) = (agent_of_kind(AgentKind::Human)?, agent_of_kind(AgentKind::Robot)?);
        let mut assignment = vec![0; residual.tasks.len()];
        for (r, &k) in task_of.iter().enumerate() {
            let kind = match dispatch.states[k] {
                TaskState::Running { agent, .. } => agent,
                _ if dispatch.remaining(AgentKind::Human).contains(&k) => AgentKind::Human,
                _ => AgentKind::Robot,
            };
            let kind = if residual.tasks[r].mode(kind).is_some() {
                kind
            } else if kind == AgentKind::Human {
                AgentKind::Robot
            } else {
                AgentKind::Human
            };
            assignment[r] = if kind == AgentKind::Human { human_agent } else { robot_agent };
        }
        let mut order: Vec<usize> = (0..residual.tasks.len()).collect();
        order.sort_by(|a, b| self.planned_start_s[task_of[*a]].total_cmp(&self.planned_start_s[task_of[*b]]));
        let order = topological(&residual, &order);
        let old_estimate_s = t_s + Builder::new(&residual).decode(&residual, &order, &assignment);
        let options = OptimizeOptions {
            seed: self.settings.seed ^ self.next_id,
            chains: 1,
            initial_runs: self.settings.initial_runs,
            iterations: self.settings.iterations,
            time_limit: None,
        };
        let mut committed = [None; 2];
        committed[AgentKind::Human.index()] = human_committed;
        committed[AgentKind::Robot.index()] = robot_committed.filter(|k| handed_over != Some(*k));
        self.pending = Some(PlanRequest {
            id: self.next_id,
            instance: residual,
            options,
            t_s,
            old_estimate_s,
            task_of,
            pace,
            committed,
            handed_over,
        });
        self.next_id += 1;
        Some(old_estimate_s)
    }

    /// Applies the answer to the pending request (a reply to another
    /// request is ignored): the new plan takes effect when it is better, or
    /// when the robot hands a task over.
    pub fn apply(&mut self, reply: &PlanReply, dispatch: &mut Dispatcher) -> Option<Applied> {
        if self.pending.as_ref().is_none_or(|p| p.id != reply.id) {
            return None;
        }
        let req = self.pending.take()?;
        self.pace = req.pace;
        let schedule = &reply.schedule;
        if schedule.agents.len() != req.instance.agents.len() {
            return None;
        }
        let new_estimate_s = req.t_s + schedule.makespan_s;
        let better = new_estimate_s < req.old_estimate_s - 0.5;
        let applied = better || req.handed_over.is_some();
        let mut reassigned = 0;
        if applied {
            for (a, agent) in req.instance.agents.iter().enumerate() {
                let kind = agent.kind;
                let mut tasks: Vec<usize> = schedule.agents[a].tasks.iter().map(|st| req.task_of[st.task]).collect();
                if let Some(c) = req.committed[kind.index()]
                    && let Some(i) = tasks.iter().position(|k| *k == c)
                {
                    let c = tasks.remove(i);
                    tasks.insert(0, c);
                }
                for st in &schedule.agents[a].tasks {
                    self.planned_start_s[req.task_of[st.task]] = req.t_s + st.start_s;
                }
                reassigned += tasks
                    .iter()
                    .filter(|k| {
                        matches!(dispatch.states[**k], TaskState::Waiting) && !dispatch.remaining(kind).contains(k)
                    })
                    .count();
                dispatch.set_remaining(kind, &tasks);
            }
            if let Some(k) = req.handed_over {
                self.handed_over[k] = true;
            }
        }
        self.lost = None;
        Some(Applied {
            applied,
            old_estimate_s: req.old_estimate_s,
            new_estimate_s,
            reassigned,
            abandon_robot_task: applied && req.handed_over.is_some(),
        })
    }
}

/// Which tasks `committed` still waits for, directly or through others
/// (`pending` tells a task not done), by task index.
fn committed_predecessors(inst: &Instance, committed: Option<usize>, pending: &dyn Fn(usize) -> bool) -> Vec<bool> {
    let mut waits_for = vec![false; inst.tasks.len()];
    let mut stack: Vec<usize> = committed.into_iter().collect();
    while let Some(k) = stack.pop() {
        for &p in &inst.tasks[k].predecessors {
            if pending(p) && !waits_for[p] {
                waits_for[p] = true;
                stack.push(p);
            }
        }
    }
    waits_for
}

/// `order` made topological: each task after its predecessors, otherwise
/// as close to its place in `order` as that allows.
fn topological(inst: &Instance, order: &[usize]) -> Vec<usize> {
    let n = inst.tasks.len();
    let mut placed = vec![false; n];
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let before = out.len();
        for &k in order {
            if !placed[k] && inst.tasks[k].predecessors.iter().all(|p| placed[*p]) {
                placed[k] = true;
                out.push(k);
                break;
            }
        }
        if out.len() == before {
            break;
        }
    }
    out
}
