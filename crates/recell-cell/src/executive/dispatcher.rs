//! The tasks' states and each agent's remaining tasks.

use recell_plan::{AgentKind, Instance, Schedule};
use serde::{Deserialize, Serialize};

use crate::types::TaskRecord;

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

    /// Puts a running task back first in the agent's list, waiting (its
    /// work was not done).
    pub fn release(&mut self, task: usize, kind: AgentKind) {
        if matches!(self.states[task], TaskState::Running { .. }) {
            self.states[task] = TaskState::Waiting;
            self.remaining[kind.index()].insert(0, task);
        }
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
