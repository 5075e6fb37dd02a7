//! Schedules: per agent, the ordered tasks with their times, the totals, and
//! a serialisable report with ids.

use serde::{Deserialize, Serialize};

use crate::model::Instance;

/// One task in an agent's sequence, with the time that went before it.
///
/// Between the end of the agent's previous task (or time 0) and `start_s`
/// the agent spends, in this order, `travel_s` moving to the task's zone,
/// `tool_change_s` changing tool, `wait_s` waiting for predecessors (held by
/// other agents) to finish, and `blocked_s` stopped because an agent of the
/// other kind works in the zone. The four add up to the gap exactly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScheduledTask {
    /// Task index.
    pub task: usize,
    /// Start of the work, s.
    pub start_s: f64,
    /// End of the work, s.
    pub end_s: f64,
    /// Travel from the previous zone (or the start zone), s.
    pub travel_s: f64,
    /// Tool change before the task (first tool pick-up included), s.
    pub tool_change_s: f64,
    /// Waiting for predecessors to finish, s.
    pub wait_s: f64,
    /// Stopped by zone exclusion, s.
    pub blocked_s: f64,
}

/// One agent's ordered work.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct AgentSchedule {
    /// Tasks in execution order.
    pub tasks: Vec<ScheduledTask>,
}

/// Totals of one agent over `[0, makespan]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AgentTotals {
    /// Working on tasks, s.
    pub busy_s: f64,
    /// Neither working, travelling, changing tools nor stopped: waiting for
    /// predecessors or done before the makespan, s.
    pub idle_s: f64,
    /// Travelling, s.
    pub travel_s: f64,
    /// Changing tools, s.
    pub tool_change_s: f64,
    /// Stopped by zone exclusion, s.
    pub blocked_s: f64,
    /// Waiting for predecessors (part of `idle_s`), s.
    pub wait_s: f64,
}

/// A complete schedule: `agents[a]` is agent `a`'s sequence.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Schedule {
    /// One entry per agent of the instance, in the instance's order.
    pub agents: Vec<AgentSchedule>,
    /// Latest end over all tasks, s.
    pub makespan_s: f64,
}

impl Schedule {
    /// Totals of agent `a`.
    pub fn totals(&self, a: usize) -> AgentTotals {
        let mut t =
            AgentTotals { busy_s: 0.0, idle_s: 0.0, travel_s: 0.0, tool_change_s: 0.0, blocked_s: 0.0, wait_s: 0.0 };
        for s in &self.agents[a].tasks {
            t.busy_s += s.end_s - s.start_s;
            t.travel_s += s.travel_s;
            t.tool_change_s += s.tool_change_s;
            t.blocked_s += s.blocked_s;
            t.wait_s += s.wait_s;
        }
        t.idle_s = (self.makespan_s - t.busy_s - t.travel_s - t.tool_change_s - t.blocked_s).max(0.0);
        t
    }

    /// The agent and position of every task: `(agent, index in its sequence)`.
    pub fn placement_of(&self, task: usize) -> Option<(usize, usize)> {
        self.agents.iter().enumerate().find_map(|(a, s)| s.tasks.iter().position(|t| t.task == task).map(|k| (a, k)))
    }

    /// The report with ids (the JSON of `recell plan`).
    pub fn report(&self, inst: &Instance, method: &str, lower_bound_s: f64) -> ScheduleReport {
        let agents = self
            .agents
            .iter()
            .enumerate()
            .map(|(a, s)| {
                let totals = self.totals(a);
                AgentReport {
                    id: inst.agents[a].id.clone(),
                    kind: inst.agents[a].kind.name().to_string(),
                    tasks: s
                        .tasks
                        .iter()
                        .map(|t| TaskReport {
                            task: inst.tasks[t.task].id.clone(),
                            zone: inst.zones[inst.tasks[t.task].zone].id.clone(),
                            start_s: t.start_s,
                            end_s: t.end_s,
                            travel_s: t.travel_s,
                            tool_change_s: t.tool_change_s,
                            wait_s: t.wait_s,
                            blocked_s: t.blocked_s,
                        })
                        .collect(),
                    busy_s: totals.busy_s,
                    idle_s: totals.idle_s,
                    travel_s: totals.travel_s,
                    tool_change_s: totals.tool_change_s,
                    blocked_s: totals.blocked_s,
                    wait_s: totals.wait_s,
                }
            })
            .collect();
        ScheduleReport { makespan_s: self.makespan_s, lower_bound_s, method: method.to_string(), agents }
    }
}

/// One scheduled task with ids (JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskReport {
    /// Task id.
    pub task: String,
    /// Zone id.
    pub zone: String,
    /// Start, s.
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
    /// Travel before it, s.
    pub travel_s: f64,
    /// Tool change before it, s.
    pub tool_change_s: f64,
    /// Waiting for predecessors before it, s.
    pub wait_s: f64,
    /// Zone-blocked before it, s.
    pub blocked_s: f64,
}

/// One agent with ids and totals (JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentReport {
    /// Agent id.
    pub id: String,
    /// "human" or "robot".
    pub kind: String,
    /// Ordered tasks.
    pub tasks: Vec<TaskReport>,
    /// Total working time, s.
    pub busy_s: f64,
    /// Total idle time (including waiting for predecessors), s.
    pub idle_s: f64,
    /// Total travel, s.
    pub travel_s: f64,
    /// Total tool change, s.
    pub tool_change_s: f64,
    /// Total zone-blocked, s.
    pub blocked_s: f64,
    /// Total waiting for predecessors, s.
    pub wait_s: f64,
}

/// A schedule with ids: the JSON document `recell plan --json` prints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScheduleReport {
    /// Makespan (cycle time), s.
    pub makespan_s: f64,
    /// Lower bound on any schedule's makespan, s.
    pub lower_bound_s: f64,
    /// "random" or "optimize".
    pub method: String,
    /// One entry per agent.
    pub agents: Vec<AgentReport>,
}
