//! Base scenarios as data: TOML files with serde types, the dissertation's
//! experiments bundled in the binary, `key=value` overrides, validation with
//! messages that name the field.
//!
//! A scenario describes one run: the base (model, start pose), the goal and
//! its attractor, the controller and its parameters, static obstacles (discs),
//! local attractors, workbenches (rectangles), people (with how they walk and,
//! optionally, the attractor they carry) and the sensors. Every length is
//! metres, every angle in a file is degrees (`*_deg`), every time seconds.

use std::path::{Path, PathBuf};

use nalgebra::{Point2, Vector2};
use recell_core::limits::{self, Range};
use recell_nav::{PersonPrediction, PredictiveLimit, TrackerParams};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::base::BaseModel;
use crate::safety::SupervisorSpec;
use crate::sensor::SensorSpec;

/// A scenario that cannot be loaded or run.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// Not valid TOML or not the scenario schema (unknown key, missing
    /// field, wrong type); the message names the key and line.
    #[error("{source_name}: {message}")]
    Parse {
        /// File name or bundled scenario name.
        source_name: String,
        /// What the parser said.
        message: String,
    },
    /// A field has an impossible value.
    #[error("{source_name}: field `{field}`: {message}")]
    Invalid {
        /// File name or bundled scenario name.
        source_name: String,
        /// Dotted path of the field.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A `--set key=value` override does not fit the scenario.
    #[error("override `{0}`: {1}")]
    Override(String, String),
    /// No bundled scenario of that name and no such file.
    #[error("no bundled scenario `{0}` (see `recell sim --list`) and no such file")]
    Unknown(String),
    /// A file could not be read.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// The most control steps (`duration_s × rate_hz`) a scenario may ask for
/// unless the caller raises the bound: about 1 GB of trajectory in memory.
pub const MAX_STEPS: u64 = 10_000_000;

/// A 2D point written `[x, y]`.
pub type Xy = [f64; 2];

fn pt(p: &Xy) -> Point2<f64> {
    Point2::new(p[0], p[1])
}

/// The whole scenario file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name (bundled names are `turtlebot-sim-1` …).
    pub name: String,
    /// One-line description.
    #[serde(default)]
    pub description: String,
    /// Kind of scenario; `"base"` here (arm scenarios use `"arm"`).
    #[serde(default = "default_kind")]
    pub kind: String,
    /// Control and simulation rate, Hz.
    pub rate_hz: f64,
    /// Longest run, s.
    pub duration_s: f64,
    /// Zero threshold `s_ε` of the active radii, in units of |∇U|.
    #[serde(default = "default_zero_threshold")]
    pub zero_threshold: f64,
    /// The base.
    pub robot: RobotSpec,
    /// The goal.
    pub goal: GoalSpec,
    /// The controller.
    pub controller: ControllerSpec,
    /// Static disc obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Static local attractors.
    #[serde(default)]
    pub attractors: Vec<AttractorSpec>,
    /// Workbenches.
    #[serde(default)]
    pub tables: Vec<TableSpec>,
    /// People.
    #[serde(default)]
    pub people: Vec<PersonSpec>,
    /// Sensors.
    #[serde(default)]
    pub sensors: SensorsSpec,
    /// Speed and separation monitoring of the base's commands (off unless
    /// `enabled`), see [`crate::safety`].
    #[serde(default)]
    pub supervisor: SupervisorSpec,
}

fn default_kind() -> String {
    "base".into()
}

fn default_zero_threshold() -> f64 {
    0.01
}

/// The base and where it starts.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// `"turtlebot3"` or `"tiago"`.
    pub model: String,
    /// Start position, m.
    pub start: Xy,
    /// Start heading, degrees.
    #[serde(default)]
    pub heading_deg: f64,
}

/// The goal and its quadratic attractor (eq. 4.1).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSpec {
    /// Goal position, m.
    pub position: Xy,
    /// σ of eq. 4.1.
    pub sigma: f64,
    /// Final heading (workbench controller), degrees.
    #[serde(default)]
    pub heading_deg: Option<f64>,
}

/// Which controller and its parameters.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// `"gradient"` (eq. 4.17–4.19), `"person"` (section 5.4.1) or
    /// `"workbench"` (section 5.3.1).
    pub kind: String,
    /// Heading gain K, 1/s.
    pub gain: f64,
    /// a₀, m/s².
    pub accel_m_s2: f64,
    /// v₀, m/s.
    pub v_max_m_s: f64,
    /// ω limit, rad/s.
    pub omega_max_rad_s: f64,
    /// Goal tolerance, m.
    pub goal_tolerance_m: f64,
    /// Predictive speed limit (eq. 5.27–5.28), person controller only.
    #[serde(default)]
    pub predictive: Option<PredictiveLimit>,
    /// Person controller: use of the tracked person velocity beyond the
    /// dissertation (latency compensation, people moved in the look-ahead);
    /// off by default.
    #[serde(default)]
    pub prediction: PersonPrediction,
    /// Workbench controller: scale the speed by `max(0, cos φ)` of the
    /// heading error, so that a goal inside the turning radius is not
    /// orbited (beyond the dissertation; off by default).
    #[serde(default)]
    pub align_speed: bool,
}

impl ControllerSpec {
    /// The tracker parameters.
    pub fn tracker(&self) -> TrackerParams {
        TrackerParams {
            gain: self.gain,
            accel_m_s2: self.accel_m_s2,
            v_max_m_s: self.v_max_m_s,
            omega_max_rad_s: self.omega_max_rad_s,
            goal_tolerance_m: self.goal_tolerance_m,
        }
    }
}

/// How a Gaussian source's decay is given: directly, or by the radius at
/// which the gradient is 30 % of its peak (section 4.4.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Decay {
    /// γ, 1/m².
    #[serde(default)]
    pub gamma: Option<f64>,
    /// Field radius R with 30 % of the peak gradient, m.
    #[serde(default)]
    pub field_radius_m: Option<f64>,
}

/// A static disc obstacle and its repulsor (eq. 4.2).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Name (used by attractors' `relative_to` and in the metrics).
    pub name: String,
    /// Centre, m.
    pub center: Xy,
    /// Physical radius, m (for clearance).
    pub radius_m: f64,
    /// Peak β of the repulsor.
    pub beta: f64,
    /// γ, 1/m² (or give `field_radius_m`).
    #[serde(default)]
    pub gamma: Option<f64>,
    /// Field radius R_o, m: γ puts 30 % of the peak gradient there.
    #[serde(default)]
    pub field_radius_m: Option<f64>,
}

/// A static local attractor (eq. 4.5).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttractorSpec {
    /// Name.
    pub name: String,
    /// Position, m; relative to the obstacle `relative_to` when that is set.
    pub position: Xy,
    /// Obstacle whose centre `position` is measured from (the experiments of
    /// section 4.4.3 fix the attractor in the obstacle's marker frame).
    #[serde(default)]
    pub relative_to: Option<String>,
    /// γ_a, 1/m².
    pub gamma: f64,
    /// α_a / α̃_a (give this or `alpha`).
    #[serde(default)]
    pub strength_ratio: Option<f64>,
    /// α_a directly.
    #[serde(default)]
    pub alpha: Option<f64>,
}

/// A workbench: the physical rectangle and its sigmoid field (eq. 5.20).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Name.
    pub name: String,
    /// Centre, m.
    pub center: Xy,
    /// Rotation, degrees.
    #[serde(default)]
    pub heading_deg: f64,
    /// Physical size (x, y), m.
    pub size_m: Xy,
    /// Size of the field's rectangle, m (the table grown by the base radius).
    pub field_size_m: Xy,
    /// K_t.
    pub k: f64,
    /// γ_t, 1/m.
    pub gamma: f64,
}

/// A person: a moving disc with a repulsor and an optional attractor.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PersonSpec {
    /// Name.
    pub name: String,
    /// Physical radius, m (0.36 in section 5.4.1).
    pub radius_m: f64,
    /// Peak β of the repulsor.
    pub beta: f64,
    /// γ, 1/m² (or give `field_radius_m`).
    #[serde(default)]
    pub gamma: Option<f64>,
    /// Field radius, m (1.7 in section 5.4.1).
    #[serde(default)]
    pub field_radius_m: Option<f64>,
    /// How the person moves.
    pub walk: WalkSpec,
    /// The attractor the person carries (person controller).
    #[serde(default)]
    pub attractor: Option<PersonAttractorSpec>,
}

/// The attractor travelling with a person (section 5.4.1).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PersonAttractorSpec {
    /// Angle from the person's heading, degrees, positive to the person's left.
    pub angle_deg: f64,
    /// Distance from the person, m.
    pub distance_m: f64,
    /// Nominal radius R_a, m.
    pub radius_m: f64,
    /// α_a / α̃_a.
    pub strength_ratio: f64,
}

/// How a person moves.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum WalkSpec {
    /// Standing still.
    Still {
        /// Position, m.
        position: Xy,
    },
    /// Walking straight at constant speed.
    Straight {
        /// Start position, m.
        start: Xy,
        /// Walking direction, degrees.
        heading_deg: f64,
        /// Speed, m/s.
        speed_m_s: f64,
        /// When walking starts, s.
        #[serde(default)]
        start_time_s: f64,
    },
    /// Walking through waypoints at constant speed, then standing.
    Waypoints {
        /// Waypoints (the first is the start), m.
        points: Vec<Xy>,
        /// Speed, m/s.
        speed_m_s: f64,
        /// When walking starts, s.
        #[serde(default)]
        start_time_s: f64,
    },
    /// Replaying a recorded track: CSV with columns `t_s,x_m,y_m` (header
    /// line first), interpolated linearly, held at the ends.
    Replay {
        /// CSV file, relative to the scenario file.
        file: PathBuf,
    },
}

/// The sensors of the run.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsSpec {
    /// Base pose (SLAM, odometry or a camera on a marker); default: ideal at
    /// the control rate.
    #[serde(default)]
    pub pose: Option<SensorSpec>,
    /// People (a Kinect skeleton's spine joint); default: ideal at the
    /// control rate.
    #[serde(default)]
    pub people: Option<SensorSpec>,
}

/// The bundled scenarios: (name, TOML text).
pub const BUNDLED: [(&str, &str); 14] = [
    ("turtlebot-sim-1", include_str!("../scenarios/turtlebot-sim-1.toml")),
    ("turtlebot-sim-2", include_str!("../scenarios/turtlebot-sim-2.toml")),
    ("turtlebot-sim-3", include_str!("../scenarios/turtlebot-sim-3.toml")),
    ("turtlebot-exp-1", include_str!("../scenarios/turtlebot-exp-1.toml")),
    ("turtlebot-exp-2", include_str!("../scenarios/turtlebot-exp-2.toml")),
    ("turtlebot-exp-3", include_str!("../scenarios/turtlebot-exp-3.toml")),
    ("turtlebot-exp-4", include_str!("../scenarios/turtlebot-exp-4.toml")),
    ("turtlebot-exp-5", include_str!("../scenarios/turtlebot-exp-5.toml")),
    ("turtlebot-exp-6", include_str!("../scenarios/turtlebot-exp-6.toml")),
    ("turtlebot-exp-7", include_str!("../scenarios/turtlebot-exp-7.toml")),
    ("tiago-person-1", include_str!("../scenarios/tiago-person-1.toml")),
    ("tiago-person-2", include_str!("../scenarios/tiago-person-2.toml")),
    ("tiago-person-3", include_str!("../scenarios/tiago-person-3.toml")),
    ("cell-a-base", include_str!("../scenarios/cell-a-base.toml")),
];

/// Names and descriptions of the bundled scenarios.
pub fn list() -> Vec<(String, String)> {
    BUNDLED
        .iter()
        .map(|(name, text)| {
            let description = toml::from_str::<toml::Table>(text)
                .ok()
                .and_then(|t| t.get("description").and_then(|d| d.as_str().map(str::to_owned)))
                .unwrap_or_default();
            (name.to_string(), description)
        })
        .collect()
}

/// A scenario's source text, where it came from and the folder its
/// relative paths start from.
#[derive(Debug, Clone)]
pub struct Source {
    /// Name for messages: the bundled name or the file path.
    pub name: String,
    /// TOML text.
    pub text: String,
    /// Folder of the file (None for bundled).
    pub dir: Option<PathBuf>,
}

impl Source {
    /// A bundled scenario by name, else a file.
    pub fn find(name_or_path: &str) -> Result<Self, ScenarioError> {
        if let Some((name, text)) = BUNDLED.iter().find(|(n, _)| *n == name_or_path) {
            return Ok(Self { name: name.to_string(), text: text.to_string(), dir: None });
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            return Err(ScenarioError::Unknown(name_or_path.into()));
        }
        let text = read_text(path)?;
        Ok(Self { name: path.display().to_string(), text, dir: path.parent().map(Path::to_path_buf) })
    }

    /// The top-level `kind` (`"base"` when absent), without full parsing.
    pub fn kind(&self) -> String {
        toml::from_str::<toml::Table>(&self.text)
            .ok()
            .and_then(|t| t.get("kind").and_then(|k| k.as_str().map(str::to_owned)))
            .unwrap_or_else(default_kind)
    }

    /// The TOML tree with the overrides applied.
    pub fn tree(&self, overrides: &[String]) -> Result<toml::Table, ScenarioError> {
        let mut table: toml::Table = toml::from_str(&self.text)
            .map_err(|e| ScenarioError::Parse { source_name: self.name.clone(), message: e.to_string() })?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        Ok(table)
    }

    /// Parses, applies the overrides, validates.
    pub fn load(&self, overrides: &[String]) -> Result<Scenario, ScenarioError> {
        self.load_with_max_steps(overrides, MAX_STEPS)
    }

    /// [`Source::load`] with another bound on the control steps (see
    /// [`Scenario::validate_with_max_steps`]).
    pub fn load_with_max_steps(&self, overrides: &[String], max_steps: u64) -> Result<Scenario, ScenarioError> {
        let parse = |message: String| ScenarioError::Parse { source_name: self.name.clone(), message };
        let s: Scenario = if overrides.is_empty() {
            // Straight from the text, so that errors carry line and column.
            toml::from_str(&self.text).map_err(|e| parse(e.to_string()))?
        } else {
            toml::Value::Table(self.tree(overrides)?).try_into().map_err(|e: toml::de::Error| parse(e.to_string()))?
        };
        s.validate_with_max_steps(&self.name, max_steps)?;
        Ok(s)
    }
}

/// A text file's contents: unreadable is [`ScenarioError::Io`], not UTF-8
/// is [`ScenarioError::Parse`] naming the line.
pub fn read_text(path: &Path) -> Result<String, ScenarioError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| ScenarioError::Io { path: name.clone(), message: e.to_string() })?;
    limits::utf8(&bytes)
        .map(str::to_string)
        .map_err(|e| ScenarioError::Parse { source_name: name, message: e.to_string() })
}

/// Sets `key=value` in a TOML tree: `key` is a dotted path, array elements by
/// index (`people.0.walk.speed_m_s=1.2`); `value` is a TOML value (a number,
/// a boolean, `[1, 2]`, `"text"`); a bare word is taken as a string.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), ScenarioError> {
    let err = |m: &str| ScenarioError::Override(assignment.into(), m.into());
    let (key, raw) = assignment.split_once('=').ok_or_else(|| err("expected key=value"))?;
    let (key, raw) = (key.trim(), raw.trim());
    set_value(table, key, parse_value(raw)).map_err(|e| match e {
        ScenarioError::Override(_, m) => err(&m),
        other => other,
    })
}

/// Sets the dotted `key` of a TOML tree to `value`.
pub fn set_value(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), ScenarioError> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(ScenarioError::Override(key.into(), "empty key segment".into()));
    }
    set_path(table, &parts, value).map_err(|m| ScenarioError::Override(key.into(), m))
}

/// A TOML value from command-line text.
pub fn parse_value(raw: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()))
}

fn set_path(table: &mut toml::Table, parts: &[&str], value: toml::Value) -> Result<(), String> {
    let (first, rest) = parts.split_first().ok_or("empty key")?;
    if rest.is_empty() {
        table.insert(first.to_string(), value);
        return Ok(());
    }
    let child = table.entry(first.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
    set_in_value(child, rest, value, first)
}

fn set_in_value(node: &mut toml::Value, parts: &[&str], value: toml::Value, at: &str) -> Result<(), String> {
    match node {
        toml::Value::Table(t) => set_path(t, parts, value),
        toml::Value::Array(a) => {
            let (first, rest) = parts.split_first().ok_or("empty key")?;
            let i: usize = first.parse().map_err(|_| format!("`{at}` is a list: expected an index, got `{first}`"))?;
            let len = a.len();
            let elem = a.get_mut(i).ok_or(format!("`{at}` has {len} entries, no index {i}"))?;
            if rest.is_empty() {
                *elem = value;
                Ok(())
            } else {
                set_in_value(elem, rest, value, first)
            }
        }
        _ => Err(format!("`{at}` is a value, not a table or list")),
    }
}

impl Scenario {
    /// Deserialises and validates a TOML tree.
    pub fn from_tree(tree: toml::Table, source_name: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::Value::Table(tree).try_into().map_err(|e: toml::de::Error| ScenarioError::Parse {
            source_name: source_name.into(),
            message: e.to_string(),
        })?;
        s.validate(source_name)?;
        Ok(s)
    }

    /// Parses and validates TOML text.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text)
            .map_err(|e| ScenarioError::Parse { source_name: source_name.into(), message: e.to_string() })?;
        s.validate(source_name)?;
        Ok(s)
    }

    /// Checks every value against its range (finite, physically meaningful,
    /// see [`recell_core::limits`]); the error names the field, the value and
    /// the range. The run may take at most [`MAX_STEPS`] control steps.
    pub fn validate(&self, source_name: &str) -> Result<(), ScenarioError> {
        self.validate_with_max_steps(source_name, MAX_STEPS)
    }

    /// [`Scenario::validate`] with another bound on the number of control
    /// steps (`duration_s × rate_hz`), which sets the run's time and memory.
    pub fn validate_with_max_steps(&self, source_name: &str, max_steps: u64) -> Result<(), ScenarioError> {
        let bad = |field: String, message: &str| ScenarioError::Invalid {
            source_name: source_name.into(),
            field,
            message: message.into(),
        };
        let range = |field: &str, r: Range, v: f64| {
            r.check(field, v).map(|_| ()).map_err(|e| bad(e.field, &format!("{}: expected {}", e.value, e.range)))
        };
        let xy = |field: &str, p: &Xy| {
            for (k, v) in p.iter().enumerate() {
                range(&format!("{field}[{k}]"), limits::POSITION_M, *v)?;
            }
            Ok(())
        };
        if self.kind != "base" {
            return Err(bad("kind".into(), &format!("`{}`: this runner takes `base` scenarios", self.kind)));
        }
        range("rate_hz", limits::CONTROL_RATE_HZ, self.rate_hz)?;
        range("duration_s", limits::DURATION_S, self.duration_s)?;
        let steps = (self.duration_s * self.rate_hz).ceil() as u64;
        limits::check_count("duration_s × rate_hz (control steps)", steps, 1, max_steps, Some("--max-steps"))
            .map_err(|e| bad("duration_s".into(), &e.to_string()))?;
        range("zero_threshold", limits::GAIN, self.zero_threshold)?;
        if BaseModel::by_name(&self.robot.model).is_none() {
            return Err(bad(
                "robot.model".into(),
                &format!("`{}`: expected `turtlebot3` or `tiago`", self.robot.model),
            ));
        }
        xy("robot.start", &self.robot.start)?;
        range("robot.heading_deg", limits::ANGLE_DEG, self.robot.heading_deg)?;
        xy("goal.position", &self.goal.position)?;
        range("goal.sigma", limits::GAIN, self.goal.sigma)?;
        if let Some(h) = self.goal.heading_deg {
            range("goal.heading_deg", limits::ANGLE_DEG, h)?;
        }
        let c = &self.controller;
        if !["gradient", "person", "workbench"].contains(&c.kind.as_str()) {
            return Err(bad(
                "controller.kind".into(),
                &format!("`{}`: expected gradient, person or workbench", c.kind),
            ));
        }
        range("controller.gain", limits::GAIN, c.gain)?;
        range("controller.accel_m_s2", limits::ACCEL_M_S2, c.accel_m_s2)?;
        range("controller.v_max_m_s", limits::SPEED_M_S, c.v_max_m_s)?;
        range("controller.omega_max_rad_s", limits::ANGULAR_SPEED_RAD_S, c.omega_max_rad_s)?;
        range("controller.goal_tolerance_m", limits::LENGTH_M, c.goal_tolerance_m)?;
        if let Some(p) = &c.predictive {
            limits::check_count("horizon_samples", p.horizon_samples.into(), 1, 100_000, None)
                .map_err(|e| bad("controller.predictive.horizon_samples".into(), &e.to_string()))?;
            range("controller.predictive.rate_hz", limits::RATE_HZ, p.rate_hz)?;
            range("controller.predictive.alpha_t", limits::GAIN, p.alpha_t)?;
            range("controller.predictive.rho_t_rad", Range::above(0.0, std::f64::consts::TAU, "rad"), p.rho_t_rad)?;
        }
        let decay_ok = |field: &str, gamma: Option<f64>, radius: Option<f64>| match (gamma, radius) {
            (Some(g), None) => range(&format!("{field}.gamma"), limits::GAIN, g),
            (None, Some(r)) => range(&format!("{field}.field_radius_m"), limits::LENGTH_M, r),
            _ => Err(bad(field.into(), "give exactly one of `gamma` and `field_radius_m`")),
        };
        for (i, o) in self.obstacles.iter().enumerate() {
            let f = format!("obstacles[{i}]");
            xy(&format!("{f}.center"), &o.center)?;
            range(&format!("{f}.radius_m"), limits::LENGTH_M, o.radius_m)?;
            range(&format!("{f}.beta"), limits::GAIN, o.beta)?;
            decay_ok(&f, o.gamma, o.field_radius_m)?;
        }
        for (i, a) in self.attractors.iter().enumerate() {
            let f = format!("attractors[{i}]");
            xy(&format!("{f}.position"), &a.position)?;
            range(&format!("{f}.gamma"), limits::GAIN, a.gamma)?;
            match (a.strength_ratio, a.alpha) {
                (Some(r), None) => range(&format!("{f}.strength_ratio"), limits::GAIN_OR_ZERO, r)?,
                (None, Some(al)) => range(&format!("{f}.alpha"), limits::GAIN_OR_ZERO, al)?,
                _ => return Err(bad(f, "give exactly one of `strength_ratio` and `alpha`")),
            }
            if let Some(rel) = &a.relative_to
                && !self.obstacles.iter().any(|o| &o.name == rel)
            {
                return Err(bad(format!("{f}.relative_to"), &format!("no obstacle named `{rel}`")));
            }
            if (self.attractor_position(a) - pt(&self.goal.position)).norm() < 1e-9 {
                return Err(bad(f, "the attractor sits on the goal"));
            }
        }
        for (i, t) in self.tables.iter().enumerate() {
            let f = format!("tables[{i}]");
            xy(&format!("{f}.center"), &t.center)?;
            range(&format!("{f}.heading_deg"), limits::ANGLE_DEG, t.heading_deg)?;
            for (k, v) in t.size_m.iter().enumerate() {
                range(&format!("{f}.size_m[{k}]"), limits::LENGTH_M, *v)?;
            }
            for (k, v) in t.field_size_m.iter().enumerate() {
                range(&format!("{f}.field_size_m[{k}]"), limits::LENGTH_M, *v)?;
            }
            range(&format!("{f}.k"), limits::GAIN, t.k)?;
            range(&format!("{f}.gamma"), limits::GAIN, t.gamma)?;
        }
        for (i, p) in self.people.iter().enumerate() {
            let f = format!("people[{i}]");
            range(&format!("{f}.radius_m"), limits::LENGTH_M, p.radius_m)?;
            range(&format!("{f}.beta"), limits::GAIN, p.beta)?;
            decay_ok(&f, p.gamma, p.field_radius_m)?;
            match &p.walk {
                WalkSpec::Still { position } => xy(&format!("{f}.walk.position"), position)?,
                WalkSpec::Straight { start, heading_deg, speed_m_s, start_time_s } => {
                    xy(&format!("{f}.walk.start"), start)?;
                    range(&format!("{f}.walk.heading_deg"), limits::ANGLE_DEG, *heading_deg)?;
                    range(&format!("{f}.walk.speed_m_s"), limits::SPEED_OR_ZERO_M_S, *speed_m_s)?;
                    range(&format!("{f}.walk.start_time_s"), limits::DURATION_OR_ZERO_S, *start_time_s)?;
                }
                WalkSpec::Waypoints { points, speed_m_s, start_time_s } => {
                    if points.is_empty() {
                        return Err(bad(format!("{f}.walk.points"), "expected at least one point"));
                    }
                    for (k, q) in points.iter().enumerate() {
                        xy(&format!("{f}.walk.points[{k}]"), q)?;
                    }
                    range(&format!("{f}.walk.speed_m_s"), limits::SPEED_M_S, *speed_m_s)?;
                    range(&format!("{f}.walk.start_time_s"), limits::DURATION_OR_ZERO_S, *start_time_s)?;
                }
                WalkSpec::Replay { .. } => {}
            }
            if let Some(a) = &p.attractor {
                range(&format!("{f}.attractor.angle_deg"), limits::ANGLE_DEG, a.angle_deg)?;
                range(&format!("{f}.attractor.distance_m"), limits::LENGTH_M, a.distance_m)?;
                range(&format!("{f}.attractor.radius_m"), limits::LENGTH_M, a.radius_m)?;
                range(&format!("{f}.attractor.strength_ratio"), limits::GAIN_OR_ZERO, a.strength_ratio)?;
            }
        }
        let sup = &self.supervisor;
        for (field, v, r) in [
            ("supervisor.max_operator_age_s", sup.max_operator_age_s, limits::DURATION_OR_ZERO_S),
            ("supervisor.reaction_time_s", sup.reaction_time_s, limits::DURATION_OR_ZERO_S),
            ("supervisor.sensing_uncertainty_m", sup.sensing_uncertainty_m, limits::LENGTH_OR_ZERO_M),
        ] {
            if let Some(v) = v {
                range(field, r, v)?;
            }
        }
        if let Some(b) = &sup.base_stopping {
            range("supervisor.base_stopping.latency_s", limits::DURATION_OR_ZERO_S, b.latency_s)?;
            range("supervisor.base_stopping.deceleration_m_s2", limits::ACCEL_M_S2, b.deceleration_m_s2)?;
        }
        for (name, spec) in [("sensors.pose", &self.sensors.pose), ("sensors.people", &self.sensors.people)] {
            if let Some(s) = spec {
                s.validate().map_err(|e| bad(name.into(), &e.to_string()))?;
            }
        }
        Ok(())
    }

    /// The world position of a static attractor.
    pub fn attractor_position(&self, a: &AttractorSpec) -> Point2<f64> {
        let offset = Vector2::new(a.position[0], a.position[1]);
        match a.relative_to.as_ref().and_then(|n| self.obstacles.iter().find(|o| &o.name == n)) {
            Some(o) => pt(&o.center) + offset,
            None => Point2::from(offset),
        }
    }
}

/// The goal position of a scenario.
pub fn goal_point(s: &Scenario) -> Point2<f64> {
    pt(&s.goal.position)
}

/// A point of the file's `[x, y]`.
pub fn point(p: &Xy) -> Point2<f64> {
    pt(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bundled_scenario_loads() {
        for (name, _) in BUNDLED {
            let s = Source::find(name).unwrap().load(&[]).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(s.name, name);
        }
        assert_eq!(list().len(), BUNDLED.len());
        assert!(list().iter().all(|(_, d)| !d.is_empty()));
    }

    #[test]
    fn bad_files_are_rejected_naming_the_problem() {
        let good = Source::find("turtlebot-sim-1").unwrap().text;
        // Unknown key.
        let text = good.replace("sigma = 0.5", "sigma = 0.5\nsigmaa = 1.0");
        let e = Scenario::from_toml(&text, "x.toml").unwrap_err().to_string();
        assert!(e.contains("sigmaa") && e.contains("x.toml"), "{e}");
        // Missing field.
        let text = good.replace("rate_hz = 30.0\n", "");
        let e = Scenario::from_toml(&text, "x.toml").unwrap_err().to_string();
        assert!(e.contains("rate_hz"), "{e}");
        // Impossible value.
        let text = good.replace("radius_m = 0.135", "radius_m = -0.135");
        let e = Scenario::from_toml(&text, "x.toml").unwrap_err().to_string();
        assert!(e.contains("obstacles[0].radius_m"), "{e}");
        let text = good.replace("model = \"turtlebot3\"", "model = \"roomba\"");
        let e = Scenario::from_toml(&text, "x.toml").unwrap_err().to_string();
        assert!(e.contains("robot.model") && e.contains("roomba"), "{e}");
    }

    #[test]
    fn overrides_set_nested_values() {
        let src = Source::find("tiago-person-1").unwrap();
        let s = src.load(&["people.0.walk.speed_m_s=1.25".into(), "controller.v_max_m_s = 0.2".into()]).unwrap();
        match &s.people[0].walk {
            WalkSpec::Straight { speed_m_s, .. } => assert_eq!(*speed_m_s, 1.25),
            other => panic!("{other:?}"),
        }
        assert_eq!(s.controller.v_max_m_s, 0.2);
        assert!(src.load(&["people.7.radius_m=1".into()]).unwrap_err().to_string().contains("no index 7"));
        assert!(src.load(&["controller.kind=fly".into()]).unwrap_err().to_string().contains("controller.kind"));
        assert!(src.load(&["novalue".into()]).is_err());
        assert!(Source::find("no-such-scenario").is_err());
    }
}
