//! An independent check of a schedule against the model. It does not use the
//! builder: it recomputes every constraint from the instance and the times.

use std::fmt;

use crate::model::Instance;
use crate::schedule::Schedule;

/// Absolute tolerance on times, s.
pub const TIME_TOLERANCE_S: f64 = 1e-6;
/// Tolerance relative to the latest time of the schedule: sums of long
/// durations lose digits, so the tolerance grows with the times.
pub const RELATIVE_TIME_TOLERANCE: f64 = 1e-9;

/// One way a schedule breaks the model.
#[derive(Debug, Clone, PartialEq)]
pub enum Violation {
    /// The schedule has a different number of agents than the instance.
    AgentCount {
        /// In the schedule.
        found: usize,
        /// In the instance.
        expected: usize,
    },
    /// A task index outside the instance.
    UnknownTask(usize),
    /// A task appears `count` times (expected once).
    TaskCount {
        /// Task id.
        task: String,
        /// How often it was scheduled.
        count: usize,
    },
    /// The agent's kind has no mode for the task.
    Incapable {
        /// Task id.
        task: String,
        /// Agent id.
        agent: String,
    },
    /// `end - start` differs from the task's duration for this agent.
    Duration {
        /// Task id.
        task: String,
        /// Scheduled length, s.
        found_s: f64,
        /// Required, s.
        expected_s: f64,
    },
    /// Reported travel or tool-change time differs from the model.
    Setup {
        /// Task id.
        task: String,
        /// "travel_s" or "tool_change_s".
        field: &'static str,
        /// Reported, s.
        found_s: f64,
        /// Required, s.
        expected_s: f64,
    },
    /// The task starts before the agent can be there with the tool.
    TooEarly {
        /// Task id.
        task: String,
        /// Start, s.
        start_s: f64,
        /// Earliest possible after previous task, travel and tool change, s.
        ready_s: f64,
    },
    /// The task starts before a predecessor ends.
    Precedence {
        /// Task id.
        task: String,
        /// Predecessor id.
        predecessor: String,
        /// Start of the task, s.
        start_s: f64,
        /// End of the predecessor, s.
        predecessor_end_s: f64,
    },
    /// A human task and a robot task overlap in the same zone.
    ZoneOverlap {
        /// Zone id.
        zone: String,
        /// Human's task id.
        human_task: String,
        /// Robot's task id.
        robot_task: String,
    },
    /// Reported wait/blocked times do not add up to the gap before the task.
    Accounting {
        /// Task id.
        task: String,
        /// What does not match.
        message: String,
    },
    /// The reported makespan is not the latest end.
    Makespan {
        /// Reported, s.
        found_s: f64,
        /// Latest end, s.
        expected_s: f64,
    },
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Violation::AgentCount { found, expected } => write!(f, "schedule has {found} agents, instance {expected}"),
            Violation::UnknownTask(i) => write!(f, "task index {i} is not in the instance"),
            Violation::TaskCount { task, count } => write!(f, "task {task} scheduled {count} times"),
            Violation::Incapable { task, agent } => write!(f, "agent {agent} cannot do task {task}"),
            Violation::Duration { task, found_s, expected_s } => {
                write!(f, "task {task} lasts {found_s} s, expected {expected_s} s")
            }
            Violation::Setup { task, field, found_s, expected_s } => {
                write!(f, "task {task}: {field} is {found_s} s, expected {expected_s} s")
            }
            Violation::TooEarly { task, start_s, ready_s } => {
                write!(f, "task {task} starts at {start_s} s, agent ready at {ready_s} s")
            }
            Violation::Precedence { task, predecessor, start_s, predecessor_end_s } => write!(
                f,
                "task {task} starts at {start_s} s before its predecessor {predecessor} ends at {predecessor_end_s} s"
            ),
            Violation::ZoneOverlap { zone, human_task, robot_task } => {
                write!(f, "zone {zone}: human task {human_task} and robot task {robot_task} overlap")
            }
            Violation::Accounting { task, message } => write!(f, "task {task}: {message}"),
            Violation::Makespan { found_s, expected_s } => {
                write!(f, "makespan reported {found_s} s, latest end {expected_s} s")
            }
        }
    }
}

/// Checks every rule of the model; returns all violations found.
pub fn validate(inst: &Instance, schedule: &Schedule) -> Result<(), Vec<Violation>> {
    let scale = schedule.agents.iter().flat_map(|a| &a.tasks).map(|t| t.end_s.abs()).fold(0.0, f64::max);
    let tol = TIME_TOLERANCE_S.max(RELATIVE_TIME_TOLERANCE * scale);
    let mut v = Vec::new();
    if schedule.agents.len() != inst.agents.len() {
        return Err(vec![Violation::AgentCount { found: schedule.agents.len(), expected: inst.agents.len() }]);
    }
    let n = inst.tasks.len();
    let mut count = vec![0usize; n];
    // (agent, start, end) of each task's last occurrence.
    let mut slot: Vec<Option<(usize, f64, f64)>> = vec![None; n];
    for (a, seq) in schedule.agents.iter().enumerate() {
        for st in &seq.tasks {
            if st.task >= n {
                v.push(Violation::UnknownTask(st.task));
                continue;
            }
            count[st.task] += 1;
            slot[st.task] = Some((a, st.start_s, st.end_s));
        }
    }
    if !v.is_empty() {
        return Err(v);
    }
    for (i, &c) in count.iter().enumerate() {
        if c != 1 {
            v.push(Violation::TaskCount { task: inst.tasks[i].id.clone(), count: c });
        }
    }
    let mut latest_end: f64 = 0.0;
    for (a, seq) in schedule.agents.iter().enumerate() {
        let agent = &inst.agents[a];
        let mut prev_end = 0.0;
        let mut zone = agent.start_zone;
        let mut tool: Option<usize> = None;
        for st in &seq.tasks {
            let task = &inst.tasks[st.task];
            let id = || task.id.clone();
            latest_end = latest_end.max(st.end_s);
            let Some(mode) = task.mode(agent.kind) else {
                v.push(Violation::Incapable { task: id(), agent: agent.id.clone() });
                continue;
            };
            if ((st.end_s - st.start_s) - mode.duration_s).abs() > tol {
                v.push(Violation::Duration { task: id(), found_s: st.end_s - st.start_s, expected_s: mode.duration_s });
            }
            let travel = inst.travel_s(a, zone, task.zone);
            let change = if tool == Some(mode.tool) { 0.0 } else { agent.tool_change_s };
            for (field, found, expected) in
                [("travel_s", st.travel_s, travel), ("tool_change_s", st.tool_change_s, change)]
            {
                if (found - expected).abs() > tol {
                    v.push(Violation::Setup { task: id(), field, found_s: found, expected_s: expected });
                }
            }
            let ready = prev_end + travel + change;
            if st.start_s < ready - tol {
                v.push(Violation::TooEarly { task: id(), start_s: st.start_s, ready_s: ready });
            }
            let mut preds_done: f64 = 0.0;
            for &p in &task.predecessors {
                if let Some((_, _, pe)) = slot[p] {
                    preds_done = preds_done.max(pe);
                    if st.start_s < pe - tol {
                        v.push(Violation::Precedence {
                            task: id(),
                            predecessor: inst.tasks[p].id.clone(),
                            start_s: st.start_s,
                            predecessor_end_s: pe,
                        });
                    }
                }
            }
            // Accounting: gap = travel + tool change + wait + blocked.
            let gap = st.start_s - prev_end;
            let parts = st.travel_s + st.tool_change_s + st.wait_s + st.blocked_s;
            let expected_wait = (preds_done - ready).max(0.0);
            if st.wait_s < -tol || st.blocked_s < -tol || (gap - parts).abs() > 1e3 * tol {
                v.push(Violation::Accounting {
                    task: id(),
                    message: format!(
                        "gap {gap} s != travel {} + tool {} + wait {} + blocked {}",
                        st.travel_s, st.tool_change_s, st.wait_s, st.blocked_s
                    ),
                });
            } else if (st.wait_s - expected_wait).abs() > 1e3 * tol {
                v.push(Violation::Accounting {
                    task: id(),
                    message: format!("wait_s {} s, predecessors make it {expected_wait} s", st.wait_s),
                });
            }
            prev_end = st.end_s;
            zone = task.zone;
            tool = Some(mode.tool);
        }
    }
    // Zone exclusion: every human interval against every robot interval in the zone.
    let mut by_zone: Vec<[Vec<(usize, f64, f64)>; 2]> =
        (0..inst.zones.len()).map(|_| [Vec::new(), Vec::new()]).collect();
    for (i, s) in slot.iter().enumerate() {
        if let Some((a, start, end)) = *s {
            by_zone[inst.tasks[i].zone][inst.agents[a].kind.index()].push((i, start, end));
        }
    }
    for (z, kinds) in by_zone.iter().enumerate() {
        for &(h, hs, he) in &kinds[0] {
            for &(r, rs, re) in &kinds[1] {
                let overlap = hs.max(rs) < he.min(re) - tol;
                if overlap {
                    v.push(Violation::ZoneOverlap {
                        zone: inst.zones[z].id.clone(),
                        human_task: inst.tasks[h].id.clone(),
                        robot_task: inst.tasks[r].id.clone(),
                    });
                }
            }
        }
    }
    if (schedule.makespan_s - latest_end).abs() > tol {
        v.push(Violation::Makespan { found_s: schedule.makespan_s, expected_s: latest_end });
    }
    if v.is_empty() { Ok(()) } else { Err(v) }
}
