//! The types that the runtime, the executive, the localisation and the log
//! share: events, task and detection records, samples, metrics and the
//! localisation result. A leaf module: it imports nothing else of this
//! crate, so that the modules above it form no import circle.

use nalgebra::Isometry3;
use recell_arm::Verdict;
use recell_plan::AgentKind;
use serde::{Deserialize, Serialize};

/// Below this separation without contact a moment counts as a near miss, m.
pub const NEAR_MISS_M: f64 = 0.05;

/// The verdict as written in samples: `pass`, `limited`, `protective_stop`.
pub fn verdict_name(v: Verdict) -> &'static str {
    match v {
        Verdict::Pass => "pass",
        Verdict::Limited => "limited",
        Verdict::ProtectiveStop => "protective_stop",
    }
}

/// Which part of the robot a supervisor decision is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotPart {
    /// The mobile base.
    Base,
    /// The arm.
    Arm,
}

/// Why the runtime asked for a new plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "cause")]
pub enum ReplanCause {
    /// The operator's work takes `ratio` × the planned durations (mean over
    /// the operator's finished tasks).
    OperatorPace {
        /// Executed over planned duration.
        ratio: f64,
    },
    /// A robot task could not start or had to be repeated.
    RobotTaskFailed,
    /// The markers of a zone were not seen after this many attempts: the
    /// task goes to the operator.
    LocalisationLost {
        /// Attempts made.
        attempts: u32,
    },
    /// The arm could not reach a task's target in this many attempts: the
    /// task goes to the operator.
    OutOfReach {
        /// Attempts made.
        attempts: u32,
    },
}

/// What happened, with its data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum EventKind {
    /// A task started.
    TaskStart {
        /// Who.
        agent: AgentKind,
    },
    /// A task ended.
    TaskEnd {
        /// Who.
        agent: AgentKind,
    },
    /// The base started driving to a zone's station.
    DriveStart {
        /// Zone index.
        zone: usize,
    },
    /// The base reached the station.
    DriveEnd {
        /// Where it stopped (x, y), m.
        position_m: [f64; 2],
    },
    /// The robot changes tools.
    ToolChange {
        /// How long it takes, s.
        duration_s: f64,
    },
    /// The markers localised the arm on the pack.
    Localised {
        /// Markers used.
        markers: usize,
        /// Reprojection RMS, px.
        rms_px: f64,
        /// Attempts it took.
        attempts: u32,
    },
    /// A localisation attempt failed.
    LocalisationFailed {
        /// Attempt number (1-based).
        attempt: u32,
        /// Why.
        reason: String,
    },
    /// The base pose estimate jumped farther than the base can move.
    PoseJump {
        /// How far, m.
        moved_m: f64,
        /// In how long, s.
        elapsed_s: f64,
        /// The base holds this long, s.
        hold_s: f64,
    },
    /// The base does not follow its commands.
    BaseUnresponsive {
        /// Commanded travel over the window, m.
        commanded_m: f64,
        /// Commanded turn, rad.
        commanded_rad: f64,
        /// Travel seen, m.
        moved_m: f64,
        /// Turn seen, rad.
        turned_rad: f64,
    },
    /// The base follows its commands again.
    BaseResponding,
    /// A supervisor stopped the robot.
    ProtectiveStop {
        /// Base or arm.
        part: RobotPart,
        /// The supervisor's reason.
        reason: String,
        /// Separation at the decision, m (null: no operator in view).
        #[serde(with = "maybe")]
        separation_m: f64,
    },
    /// The gaze cue moved a robot task ahead of the one planned.
    GazeReorder {
        /// The zone the operator looks at.
        zone: usize,
        /// The task the robot would have done.
        instead_of: String,
    },
    /// A robot task could not start.
    TaskError {
        /// Why.
        reason: String,
    },
    /// The arm controller failed during a task: the arm holds still until
    /// it works again ([`EventKind::ArmRecovered`]). Told once per fault.
    ArmError {
        /// Why.
        reason: String,
    },
    /// The arm controller works again after an [`EventKind::ArmError`]; the
    /// task goes on.
    ArmRecovered {
        /// How long the arm held still, s.
        after_s: f64,
    },
    /// The lift after a task stopped short of its end (beyond the arm's
    /// reach from where the base stands); the arm returned from there.
    LiftCutShort {
        /// Distance left to the lift's end, m.
        short_m: f64,
    },
    /// The arm's approach to a task's target stalled short of it (beyond
    /// the arm's reach from where the base stands); the arm returned home
    /// with the task not done, and the robot localises again.
    ApproachAbandoned {
        /// Distance left to the target, m.
        short_m: f64,
        /// Failed approaches to this task so far.
        attempt: u32,
    },
    /// The robot has no tasks left.
    RobotDone,
    /// The robot touched the operator (true separation reached zero).
    Contact {
        /// Separation, m.
        #[serde(with = "maybe")]
        separation_m: f64,
        /// How fast the robot's own motion closed the separation as the
        /// contact began, m/s (≤ the approach tolerance: the robot stood
        /// or retreated while the operator moved in).
        #[serde(default)]
        robot_towards_m_s: f64,
    },
    /// An operator report that does not fit the plan's state.
    OperatorReportRefused {
        /// Why.
        reason: String,
    },
    /// Inputs the robot needs are missing or too old: it holds still.
    InputsStale {
        /// Which inputs.
        inputs: String,
    },
    /// Every input the robot needs is fresh again.
    InputsFresh,
    /// The robot's own driver does not run it normally (a UR protective
    /// stop, a robot mode other than running): the robot holds still.
    DriverStop {
        /// The driver's state and where it said so.
        reason: String,
    },
    /// The robot's driver runs it normally again.
    DriverRunning,
    /// The runtime asked for a plan of the remaining tasks.
    ReplanRequested {
        /// Why.
        cause: ReplanCause,
        /// Cycle-time estimate of the plan in force, s.
        old_estimate_s: f64,
    },
    /// A new plan of the remaining tasks took effect.
    Replanned {
        /// Cycle-time estimate of the plan it replaced, s.
        old_estimate_s: f64,
        /// Cycle-time estimate of the new plan, s.
        new_estimate_s: f64,
        /// Tasks that changed agent.
        reassigned: usize,
    },
}

impl EventKind {
    /// The kind's name as written in the log (`task_start`, `pose_jump`, …).
    pub fn name(&self) -> &'static str {
        match self {
            EventKind::TaskStart { .. } => "task_start",
            EventKind::TaskEnd { .. } => "task_end",
            EventKind::DriveStart { .. } => "drive_start",
            EventKind::DriveEnd { .. } => "drive_end",
            EventKind::ToolChange { .. } => "tool_change",
            EventKind::Localised { .. } => "localised",
            EventKind::LocalisationFailed { .. } => "localisation_failed",
            EventKind::PoseJump { .. } => "pose_jump",
            EventKind::BaseUnresponsive { .. } => "base_unresponsive",
            EventKind::BaseResponding => "base_responding",
            EventKind::ProtectiveStop { .. } => "protective_stop",
            EventKind::GazeReorder { .. } => "gaze_reorder",
            EventKind::TaskError { .. } => "task_error",
            EventKind::ArmError { .. } => "arm_error",
            EventKind::ArmRecovered { .. } => "arm_recovered",
            EventKind::LiftCutShort { .. } => "lift_cut_short",
            EventKind::ApproachAbandoned { .. } => "approach_abandoned",
            EventKind::RobotDone => "robot_done",
            EventKind::Contact { .. } => "contact",
            EventKind::OperatorReportRefused { .. } => "operator_report_refused",
            EventKind::InputsStale { .. } => "inputs_stale",
            EventKind::InputsFresh => "inputs_fresh",
            EventKind::DriverStop { .. } => "driver_stop",
            EventKind::DriverRunning => "driver_running",
            EventKind::ReplanRequested { .. } => "replan_requested",
            EventKind::Replanned { .. } => "replanned",
        }
    }
}

impl std::fmt::Display for EventKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EventKind::TaskStart { agent } | EventKind::TaskEnd { agent } => write!(f, "{}", agent.name()),
            EventKind::DriveStart { zone } => write!(f, "to zone {zone}"),
            EventKind::DriveEnd { position_m } => write!(f, "at ({:.2}, {:.2})", position_m[0], position_m[1]),
            EventKind::ToolChange { duration_s } => write!(f, "{duration_s:.0} s"),
            EventKind::Localised { markers, rms_px, attempts } => {
                write!(f, "{markers} markers, {rms_px:.2} px after {attempts} attempt(s)")
            }
            EventKind::LocalisationFailed { attempt, reason } => write!(f, "attempt {attempt}: {reason}"),
            EventKind::PoseJump { moved_m, elapsed_s, hold_s } => {
                write!(f, "base pose jumped {moved_m:.2} m in {elapsed_s:.2} s; holding {hold_s:.1} s")
            }
            EventKind::BaseUnresponsive { commanded_m, commanded_rad, moved_m, turned_rad } => write!(
                f,
                "commanded {commanded_m:.2} m and {commanded_rad:.2} rad, moved {moved_m:.3} m and {turned_rad:.3} rad"
            ),
            EventKind::BaseResponding => write!(f, "the base follows its commands again"),
            EventKind::ProtectiveStop { part, reason, separation_m } => {
                write!(f, "{part:?} stop: {reason}, separation {separation_m:.3} m")
            }
            EventKind::GazeReorder { zone, instead_of } => {
                write!(f, "operator looks at zone {zone}; moved ahead of {instead_of}")
            }
            EventKind::TaskError { reason }
            | EventKind::ArmError { reason }
            | EventKind::OperatorReportRefused { reason } => write!(f, "{reason}"),
            EventKind::ArmRecovered { after_s } => write!(f, "the arm controller works again after {after_s:.2} s"),
            EventKind::LiftCutShort { short_m } => write!(f, "lift stopped {short_m:.3} m short of its end"),
            EventKind::ApproachAbandoned { short_m, attempt } => {
                write!(f, "approach {attempt} stalled {short_m:.3} m short of its target (out of reach)")
            }
            EventKind::RobotDone => write!(f, "no robot tasks left"),
            EventKind::Contact { separation_m, robot_towards_m_s } => {
                write!(f, "separation {separation_m:.3} m, robot closing at {robot_towards_m_s:.3} m/s")
            }
            EventKind::InputsStale { inputs } => write!(f, "holding: {inputs} missing or too old"),
            EventKind::InputsFresh => write!(f, "inputs fresh again"),
            EventKind::DriverStop { reason } => write!(f, "the robot's driver holds it: {reason}"),
            EventKind::DriverRunning => write!(f, "the robot's driver runs it normally again"),
            EventKind::ReplanRequested { cause, old_estimate_s } => {
                write!(f, "{cause:?}; plan in force ends at {old_estimate_s:.0} s")
            }
            EventKind::Replanned { old_estimate_s, new_estimate_s, reassigned } => write!(
                f,
                "cycle estimate {old_estimate_s:.0} s -> {new_estimate_s:.0} s, {reassigned} task(s) reassigned"
            ),
        }
    }
}

/// Something that happened during a run, for the log, the recording and the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// When, s.
    pub t_s: f64,
    /// Task id, if any.
    pub task: Option<String>,
    /// What, with its data.
    #[serde(flatten)]
    pub kind: EventKind,
}

impl Event {
    /// The kind's name (`task_start`, …).
    pub fn name(&self) -> &'static str {
        self.kind.name()
    }
}

/// One executed (or planned) task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskRecord {
    /// Task id.
    pub task: String,
    /// `human` or `robot`.
    pub agent: String,
    /// Zone id.
    pub zone: String,
    /// Work start, s.
    pub start_s: f64,
    /// Work end, s.
    pub end_s: f64,
}

/// The result of a localisation attempt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Localisation {
    /// `base_from_pack` as estimated.
    pub base_from_pack: Isometry3<f64>,
    /// Markers used.
    pub markers: usize,
    /// Reprojection RMS, pixels (0 for odometry).
    pub rms_px: f64,
}

/// A localisation and the marker ids the detector saw.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageLocalisation {
    /// `base_from_pack` with the markers used and the reprojection RMS.
    pub localisation: Localisation,
    /// Ids of every marker detected (also those the pose left out).
    pub ids: Vec<u32>,
}

/// One localisation from the marker camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionRecord {
    /// When, s.
    pub t_s: f64,
    /// For which task.
    pub task: String,
    /// Marker ids detected.
    pub ids: Vec<u32>,
    /// Markers that agreed with the pose.
    pub inliers: usize,
    /// Reprojection RMS, px (null when it failed).
    pub rms_px: Option<f64>,
    /// Error of the arm's target as localised, mm (null when it failed or
    /// when no truth is known, as on a real robot).
    pub target_error_mm: Option<f64>,
    /// Error the base's pose estimate alone would have given, mm (against
    /// the truth in simulation; against the markers on a real robot; null
    /// when unknown).
    #[serde(with = "maybe")]
    pub odometry_error_mm: f64,
}

impl DetectionRecord {
    /// A successful localisation for `task` at `t_s`.
    pub fn found(
        t_s: f64,
        task: &str,
        found: &ImageLocalisation,
        target_error_mm: Option<f64>,
        odometry_error_mm: f64,
    ) -> Self {
        Self {
            t_s,
            task: task.to_string(),
            ids: found.ids.clone(),
            inliers: found.localisation.markers,
            rms_px: Some(found.localisation.rms_px),
            target_error_mm,
            odometry_error_mm,
        }
    }

    /// A failed attempt for `task` at `t_s` (no markers, no pose).
    pub fn failed(t_s: f64, task: &str, odometry_error_mm: f64) -> Self {
        Self {
            t_s,
            task: task.to_string(),
            ids: Vec::new(),
            inliers: 0,
            rms_px: None,
            target_error_mm: None,
            odometry_error_mm,
        }
    }
}

/// Numbers that may be unknown (NaN) or unbounded (no operator in view):
/// written as JSON `null`, read back as NaN.
pub(crate) mod maybe {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() { s.serialize_f64(*v) } else { s.serialize_none() }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// Optional numbers that may be infinite: absent or `null` for None, an
/// infinite value as the string `"inf"` ([`recell_campaign::float`]).
pub(crate) mod unbounded {
    use serde::{Deserialize, Deserializer, Serializer};

    #[derive(Deserialize)]
    struct Value(#[serde(with = "recell_campaign::float")] f64);

    pub fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(x) => recell_campaign::float::serialize(x, s),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        Ok(Option::<Value>::deserialize(d)?.map(|v| v.0))
    }
}

/// The cell at one instant (the recording's `/cell/sample` channel).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellSample {
    /// Time, s.
    pub t_s: f64,
    /// Base pose (x, y, yaw), m and rad: the truth in simulation, the
    /// estimate on a real robot.
    pub base: [f64; 3],
    /// Base pose the robot believed (null when stale).
    pub base_sensed: Option<[f64; 3]>,
    /// TCP in the world, m.
    pub tcp: [f64; 3],
    /// Operator capsule midpoints (x, y), m.
    pub operator: Vec<[f64; 2]>,
    /// Operator capsules seen from above, `[ax, ay, bx, by, radius]`, m.
    #[serde(default)]
    pub operator_capsules: Vec<[f64; 5]>,
    /// Robot–operator separation (arm spheres and base footprint to
    /// capsules, surface to surface), m: true in simulation, as sensed on a
    /// real robot.
    #[serde(with = "maybe")]
    pub separation_m: f64,
    /// Of which the arm's, m.
    #[serde(with = "maybe")]
    pub arm_separation_m: f64,
    /// And the base's, m.
    #[serde(with = "maybe")]
    pub base_separation_m: f64,
    /// Protective separation distance S_p of the supervisor's last decision, m.
    #[serde(with = "maybe")]
    pub protective_m: f64,
    /// Base footprint to the table's edge, m.
    #[serde(with = "maybe")]
    pub table_clearance_m: f64,
    /// Supervisor verdict: `pass`, `limited`, `protective_stop`.
    pub verdict: String,
    /// Arm repulsion ratio (0..1).
    pub repulsion_ratio: f64,
    /// Robot and operator status.
    pub status: String,
}

/// The run's key figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellMetrics {
    /// Cell name.
    pub cell: String,
    /// The planner's makespan, s.
    pub planned_makespan_s: f64,
    /// The executed cycle time (last task end), s.
    pub executed_makespan_s: f64,
    /// Whether every task was done.
    pub completed: bool,
    /// Tasks done.
    pub tasks_done: usize,
    /// Tasks in the plan.
    pub tasks_total: usize,
    /// Robot–operator contacts (entries into zero separation).
    pub contacts: usize,
    /// Of those, contacts in which the robot's own motion closed the
    /// separation faster than the supervisor's approach tolerance as the
    /// contact began; in the others the robot stood or retreated while the
    /// operator moved in (what speed and separation monitoring allows).
    #[serde(default)]
    pub contacts_robot_approaching: usize,
    /// Protective stops of the supervisors (arm and base).
    pub protective_stops: usize,
    /// Time stopped by the supervisors, s.
    pub stop_time_s: f64,
    /// Smallest separation, m.
    #[serde(with = "maybe")]
    pub min_separation_m: f64,
    /// Smallest separation over the ticks in which the robot's own motion
    /// closed it faster than the approach tolerance (the rule that tells a
    /// contact the robot moved into), m; infinite when it never did. Only
    /// measured when [`crate::runtime::RuntimeOptions::approach_metric`]
    /// asks for it (else None, and not written).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "unbounded")]
    pub min_separation_robot_approaching_m: Option<f64>,
    /// Entries below the near-miss distance without contact.
    pub near_misses: usize,
    /// The near-miss distance, m.
    pub near_miss_m: f64,
    /// Successful localisations.
    pub localisations: usize,
    /// Failed localisation attempts.
    pub localisation_failures: usize,
    /// Largest target error after localisation, mm.
    pub max_target_error_mm: f64,
    /// Largest error the pose estimate alone would have given, mm.
    pub max_odometry_error_mm: f64,
    /// Detected pose jumps.
    pub pose_jumps: usize,
    /// Times the base did not follow its commands.
    pub base_unresponsive: usize,
    /// Robot tasks taken out of order because of the gaze cue.
    pub gaze_reorders: usize,
    /// Smallest clearance of the base footprint to the table, m.
    #[serde(with = "maybe")]
    pub min_table_clearance_m: f64,
    /// Ticks the robot held still because an input was missing or stale.
    #[serde(default)]
    pub stale_ticks: u64,
    /// New plans that took effect during the run.
    #[serde(default)]
    pub replans: usize,
    /// Operator reports refused.
    #[serde(default)]
    pub refused_reports: usize,
    /// Time of the run, s.
    pub sim_time_s: f64,
}

impl CellMetrics {
    /// The figures at the start of a run: nothing done, nothing seen yet.
    pub fn start(cell: &str, planned_makespan_s: f64, tasks_total: usize) -> Self {
        Self {
            cell: cell.into(),
            planned_makespan_s,
            executed_makespan_s: 0.0,
            completed: false,
            tasks_done: 0,
            tasks_total,
            contacts: 0,
            contacts_robot_approaching: 0,
            protective_stops: 0,
            stop_time_s: 0.0,
            min_separation_m: f64::INFINITY,
            min_separation_robot_approaching_m: None,
            near_misses: 0,
            near_miss_m: NEAR_MISS_M,
            localisations: 0,
            localisation_failures: 0,
            max_target_error_mm: 0.0,
            max_odometry_error_mm: 0.0,
            pose_jumps: 0,
            base_unresponsive: 0,
            gaze_reorders: 0,
            min_table_clearance_m: f64::INFINITY,
            stale_ticks: 0,
            replans: 0,
            refused_reports: 0,
            sim_time_s: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_with_unbounded_numbers_round_trip_through_json() {
        let stop = Event {
            t_s: 1.5,
            task: Some("D3".into()),
            kind: EventKind::ProtectiveStop {
                part: RobotPart::Base,
                reason: "StaleOperator".into(),
                separation_m: f64::INFINITY,
            },
        };
        let text = serde_json::to_string(&stop).unwrap();
        assert!(text.contains("\"kind\":\"protective_stop\"") && text.contains("\"separation_m\":null"), "{text}");
        let back: Event = serde_json::from_str(&text).unwrap();
        assert_eq!(back.name(), "protective_stop");
        assert!(matches!(back.kind, EventKind::ProtectiveStop { separation_m, .. } if separation_m.is_nan()));
        let start = Event { t_s: 0.0, task: None, kind: EventKind::TaskStart { agent: AgentKind::Human } };
        let back: Event = serde_json::from_str(&serde_json::to_string(&start).unwrap()).unwrap();
        assert_eq!(back, start);
    }
}
