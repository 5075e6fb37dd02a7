//! The operator's side: by the plan, or by the operator's reports.

use recell_plan::{AgentKind, Instance, Schedule};

use super::Dispatcher;
use crate::error::ReportError;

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

/// The id a report names and the task of that id, or why there is none.
fn reported_task<'r>(instance: &Instance, report: &'r str) -> Result<(&'r str, usize), ReportError> {
    let id = report_id(report);
    let task = instance.task_index(id).ok_or_else(|| ReportError::UnknownTask(id.into()))?;
    Ok((id, task))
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
        let (id, task) = reported_task(instance, report)?;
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
        let (id, task) = reported_task(instance, report)?;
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
