//! The schedule builder (serial schedule-generation scheme) that every solver
//! shares: tasks are appended one at a time to an agent's sequence, each at
//! the earliest time that respects the agent's previous task, travel, tool
//! change, predecessors and zone exclusion.
//!
//! Appending in any topological order with any capable assignment yields a
//! feasible schedule; every optimal schedule is produced by some order (its
//! tasks sorted by start time) and its own assignment, so searching orders and
//! assignments loses nothing.

use crate::model::Instance;
use crate::schedule::{AgentSchedule, Schedule, ScheduledTask};

/// Where a task would go on an agent, before it is committed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Start of the work, s.
    pub start_s: f64,
    /// End of the work, s.
    pub end_s: f64,
    /// Travel before it, s.
    pub travel_s: f64,
    /// Tool change before it, s.
    pub tool_change_s: f64,
    /// Waiting for predecessors, s.
    pub wait_s: f64,
    /// Zone-blocked, s.
    pub blocked_s: f64,
}

/// Scratch state of one schedule under construction. Reusable: [`reset`](Self::reset)
/// keeps every buffer, so building many schedules allocates nothing after the first.
#[derive(Debug, Clone)]
pub struct Builder {
    agent_free_s: Vec<f64>,
    agent_zone: Vec<usize>,
    agent_tool: Vec<usize>,
    task_end_s: Vec<f64>,
    /// Per zone and kind: busy intervals, sorted by start.
    zone_busy: Vec<[Vec<(f64, f64)>; 2]>,
    /// (agent, placement) of each task, in commit order.
    committed: Vec<(usize, usize, Placement)>,
    makespan_s: f64,
}

const NO_TOOL: usize = usize::MAX;

impl Builder {
    /// Buffers sized for `inst`.
    pub fn new(inst: &Instance) -> Self {
        let mut b = Builder {
            agent_free_s: vec![0.0; inst.agents.len()],
            agent_zone: vec![0; inst.agents.len()],
            agent_tool: vec![NO_TOOL; inst.agents.len()],
            task_end_s: vec![f64::NAN; inst.tasks.len()],
            zone_busy: (0..inst.zones.len()).map(|_| [Vec::new(), Vec::new()]).collect(),
            committed: Vec::with_capacity(inst.tasks.len()),
            makespan_s: 0.0,
        };
        b.reset(inst);
        b
    }

    /// Empties the schedule (agents at their start zones, holding no tool).
    pub fn reset(&mut self, inst: &Instance) {
        for (a, agent) in inst.agents.iter().enumerate() {
            self.agent_free_s[a] = 0.0;
            self.agent_zone[a] = agent.start_zone;
            self.agent_tool[a] = NO_TOOL;
        }
        self.task_end_s.iter_mut().for_each(|e| *e = f64::NAN);
        for z in &mut self.zone_busy {
            z[0].clear();
            z[1].clear();
        }
        self.committed.clear();
        self.makespan_s = 0.0;
    }

    /// Earliest placement of `task` on `agent`. The task's predecessors must be
    /// committed and the agent must be able to do it (`inst.mode` is `Some`).
    #[inline]
    pub fn place(&self, inst: &Instance, task: usize, agent: usize) -> Placement {
        let t = &inst.tasks[task];
        let kind = inst.agents[agent].kind;
        let mode = t.modes[kind.index()].expect("agent can do the task");
        let travel_s = inst.travel_s(agent, self.agent_zone[agent], t.zone);
        let tool_change_s = if self.agent_tool[agent] == mode.tool { 0.0 } else { inst.agents[agent].tool_change_s };
        let ready_s = self.agent_free_s[agent] + travel_s + tool_change_s;
        let mut preds_done_s: f64 = 0.0;
        for &p in &t.predecessors {
            preds_done_s = preds_done_s.max(self.task_end_s[p]);
        }
        let unblocked_s = ready_s.max(preds_done_s);
        // Earliest gap of length `duration` among the other kind's intervals.
        let duration = mode.duration_s;
        let mut start_s = unblocked_s;
        for &(s, e) in &self.zone_busy[t.zone][1 - kind.index()] {
            if e <= start_s {
                continue;
            }
            if s >= start_s + duration {
                break;
            }
            start_s = e;
        }
        Placement {
            start_s,
            end_s: start_s + duration,
            travel_s,
            tool_change_s,
            wait_s: (preds_done_s - ready_s).max(0.0),
            blocked_s: start_s - unblocked_s,
        }
    }

    /// Commits `task` on `agent` at `placement` (from [`place`](Self::place)).
    #[inline]
    pub fn commit(&mut self, inst: &Instance, task: usize, agent: usize, placement: Placement) {
        let t = &inst.tasks[task];
        let kind = inst.agents[agent].kind;
        let mode = t.modes[kind.index()].expect("agent can do the task");
        self.agent_free_s[agent] = placement.end_s;
        self.agent_zone[agent] = t.zone;
        self.agent_tool[agent] = mode.tool;
        self.task_end_s[task] = placement.end_s;
        let busy = &mut self.zone_busy[t.zone][kind.index()];
        let at = busy.partition_point(|&(s, _)| s <= placement.start_s);
        busy.insert(at, (placement.start_s, placement.end_s));
        self.committed.push((task, agent, placement));
        self.makespan_s = self.makespan_s.max(placement.end_s);
    }

    /// Places and commits at the earliest time; returns the end.
    #[inline]
    pub fn append(&mut self, inst: &Instance, task: usize, agent: usize) -> f64 {
        let p = self.place(inst, task, agent);
        self.commit(inst, task, agent, p);
        p.end_s
    }

    /// Latest end so far, s.
    pub fn makespan_s(&self) -> f64 {
        self.makespan_s
    }

    /// Sum of the ends of the committed tasks (a tie-breaker for searches).
    pub fn sum_of_ends_s(&self) -> f64 {
        self.committed.iter().map(|c| c.2.end_s).sum()
    }

    /// Decodes `order` (a topological order) with `assignment[task] = agent`.
    /// Returns the makespan.
    pub fn decode(&mut self, inst: &Instance, order: &[usize], assignment: &[usize]) -> f64 {
        self.reset(inst);
        for &task in order {
            self.append(inst, task, assignment[task]);
        }
        self.makespan_s
    }

    /// Commit order and assignment of what was built: `(order, assignment)`.
    pub fn genome(&self, n_tasks: usize) -> (Vec<usize>, Vec<usize>) {
        let mut assignment = vec![0; n_tasks];
        let order = self
            .committed
            .iter()
            .map(|&(task, agent, _)| {
                assignment[task] = agent;
                task
            })
            .collect();
        (order, assignment)
    }

    /// The built schedule.
    pub fn schedule(&self, inst: &Instance) -> Schedule {
        let mut agents = vec![AgentSchedule::default(); inst.agents.len()];
        for &(task, agent, p) in &self.committed {
            agents[agent].tasks.push(ScheduledTask {
                task,
                start_s: p.start_s,
                end_s: p.end_s,
                travel_s: p.travel_s,
                tool_change_s: p.tool_change_s,
                wait_s: p.wait_s,
                blocked_s: p.blocked_s,
            });
        }
        Schedule { agents, makespan_s: self.makespan_s }
    }
}
