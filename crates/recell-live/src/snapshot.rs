//! What the live view shows of one instant: the scene as ROS messages
//! (built by [`recell_cell::ros_outputs`], as the ROS driver publishes and
//! the recorder writes them), the plot values, and the events since the
//! last snapshot.

use recell_cell::ros_outputs::{CellState, RosOutputs};
use recell_cell::types::verdict_name;
use recell_cell::{CellOutput, Event, EventKind};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// The values the live view plots, one message per scene
/// ([`crate::topics::VALUES`], JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiveValues {
    /// The cell's time, s.
    pub t_s: f64,
    /// Robot–operator separation, m (None while no operator is seen).
    pub separation_m: Option<f64>,
    /// The SSM protective separation distance S_p of the last decision, m.
    pub protective_distance_m: f64,
    /// The base's commanded forward speed, m/s.
    pub base_v_m_s: f64,
    /// The base's commanded yaw rate, rad/s.
    pub base_omega_rad_s: f64,
    /// The largest commanded arm joint speed, rad/s.
    pub arm_speed_rad_s: f64,
    /// The arm's repulsion ratio (0..1).
    pub repulsion_ratio: f64,
    /// The supervisors' verdict (`pass`, `limited`, `protective_stop`).
    pub verdict: String,
    /// Whether the robot holds for stale or missing inputs.
    pub held: bool,
    /// The executive's and the operator's status.
    pub status: String,
}

impl LiveValues {
    /// The values of `state` and the tick's commands `out`.
    pub fn of(state: &CellState, out: &CellOutput) -> Self {
        Self {
            t_s: state.t_s,
            separation_m: state.separation_m.is_finite().then_some(state.separation_m),
            protective_distance_m: state.protective_m,
            base_v_m_s: out.base_v_m_s,
            base_omega_rad_s: out.base_omega_rad_s,
            arm_speed_rad_s: out.arm().iter().fold(0.0, |m, v| m.max(v.abs())),
            repulsion_ratio: state.repulsion_ratio,
            verdict: verdict_name(state.verdict).into(),
            held: out.held,
            status: state.status.clone(),
        }
    }

    /// The schema's name on the channel.
    pub const SCHEMA_NAME: &'static str = "recell.LiveValues";

    /// The JSON Schema of the channel (Foxglove's plot panel reads the
    /// numeric fields from it).
    pub fn json_schema() -> Value {
        let number = |description: &str| json!({ "type": "number", "description": description });
        json!({
            "title": Self::SCHEMA_NAME,
            "description": "The cell's plot values at one instant",
            "type": "object",
            "properties": {
                "t_s": number("the cell's time, s"),
                "separation_m": { "type": ["number", "null"], "description": "robot-operator separation, m (null: no operator seen)" },
                "protective_distance_m": number("SSM protective separation distance S_p, m"),
                "base_v_m_s": number("base forward speed command, m/s"),
                "base_omega_rad_s": number("base yaw rate command, rad/s"),
                "arm_speed_rad_s": number("largest arm joint speed command, rad/s"),
                "repulsion_ratio": number("the arm's repulsion ratio, 0..1"),
                "verdict": { "type": "string", "enum": ["pass", "limited", "protective_stop"] },
                "held": { "type": "boolean", "description": "holding for stale or missing inputs" },
                "status": { "type": "string" }
            },
            "required": ["t_s", "separation_m", "protective_distance_m", "base_v_m_s", "base_omega_rad_s",
                         "arm_speed_rad_s", "repulsion_ratio", "verdict", "held", "status"]
        })
    }
}

/// The scene of one instant: `/tf`, `/diagnostics`, the safety markers and
/// the plot values.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The ROS messages, stamped on the cell's clock.
    pub outputs: RosOutputs,
    /// The plot values.
    pub values: LiveValues,
}

impl Scene {
    /// The scene of `state` after a tick that commanded `out`.
    pub fn of(state: &CellState, out: &CellOutput) -> Self {
        Self { outputs: RosOutputs::of(state), values: LiveValues::of(state, out) }
    }

    /// The cell's time of the scene, s.
    pub fn t_s(&self) -> f64 {
        self.values.t_s
    }
}

/// What the feed hands to the server: a scene when one was due, and the
/// events since the last snapshot that got through.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// The scene, when due.
    pub scene: Option<Scene>,
    /// Events, in order.
    pub events: Vec<Event>,
}

/// How serious an event is, for a log viewer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventLevel {
    /// The cell's normal course.
    Info,
    /// The robot stopped, held, or refused something.
    Warning,
    /// Contact, or a task or the arm failed.
    Error,
}

/// The level of `event`.
pub fn event_level(event: &Event) -> EventLevel {
    match event.kind {
        EventKind::Contact { .. } | EventKind::TaskError { .. } | EventKind::ArmError { .. } => EventLevel::Error,
        EventKind::ProtectiveStop { .. }
        | EventKind::InputsStale { .. }
        | EventKind::PoseJump { .. }
        | EventKind::BaseUnresponsive { .. }
        | EventKind::LocalisationFailed { .. }
        | EventKind::OperatorReportRefused { .. } => EventLevel::Warning,
        _ => EventLevel::Info,
    }
}

/// The line a log viewer shows for `event`: its name, its task and its data
/// (`task_start D1: human`).
pub fn event_text(event: &Event) -> String {
    let data = event.kind.to_string();
    match (&event.task, data.is_empty()) {
        (Some(task), false) => format!("{} {task}: {data}", event.name()),
        (Some(task), true) => format!("{} {task}", event.name()),
        (None, false) => format!("{}: {data}", event.name()),
        (None, true) => event.name().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use recell_cell::types::RobotPart;

    fn event(kind: EventKind, task: Option<&str>) -> Event {
        Event { t_s: 12.5, task: task.map(str::to_string), kind }
    }

    #[test]
    fn event_lines_name_the_kind_task_and_data() {
        let start = event(EventKind::TaskStart { agent: recell_plan::AgentKind::Human }, Some("D1"));
        assert_eq!(event_text(&start), "task_start D1: human");
        assert_eq!(event_level(&start), EventLevel::Info);
        let fresh = event(EventKind::InputsFresh, None);
        assert_eq!(event_text(&fresh), "inputs_fresh: inputs fresh again");
        let stop = event(
            EventKind::ProtectiveStop { part: RobotPart::Arm, reason: "too close".into(), separation_m: 0.2 },
            Some("R3"),
        );
        assert!(event_text(&stop).starts_with("protective_stop R3: "), "{}", event_text(&stop));
        assert_eq!(event_level(&stop), EventLevel::Warning);
        assert_eq!(
            event_level(&event(EventKind::Contact { separation_m: 0.0, robot_towards_m_s: 0.0 }, None)),
            EventLevel::Error
        );
    }

    #[test]
    fn the_schema_requires_every_field_the_values_carry() {
        let v = LiveValues {
            t_s: 1.0,
            separation_m: None,
            protective_distance_m: 0.4,
            base_v_m_s: 0.1,
            base_omega_rad_s: -0.2,
            arm_speed_rad_s: 0.3,
            repulsion_ratio: 0.0,
            verdict: "pass".into(),
            held: false,
            status: "driving".into(),
        };
        let value = serde_json::to_value(&v).unwrap();
        let schema = LiveValues::json_schema();
        let required: Vec<&str> = schema["required"].as_array().unwrap().iter().map(|r| r.as_str().unwrap()).collect();
        let fields: Vec<&str> = value.as_object().unwrap().keys().map(String::as_str).collect();
        let mut sorted = required.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, fields);
        for f in fields {
            assert!(schema["properties"][f].is_object(), "{f}");
        }
        assert!(value["separation_m"].is_null());
    }
}
