//! Arm scenarios as data (`kind = "arm"`): the robot and its locked joint,
//! the control law's parameters, the task cycle, the supervisor, the table,
//! the operator (a parametric reach or a replayed skeleton CSV), the body
//! profile, the cameras (pose and sensor model each, occlusions) and
//! windows in which the skeleton stream drops out. Lengths in metres,
//! angles in files in degrees (`*_deg`), times in seconds.

use std::path::PathBuf;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use recell_arm::{ControllerParams, SupervisorParams, TaskCycleParams};
use recell_core::distance_box::OrientedBox;
use recell_core::limits;
use recell_core::skeleton::{BodyProfile, FusionParams, JointId};
use serde::{Deserialize, Serialize};

use super::operator::{ReachMotion, WalkMotion};
use crate::scenario::{ScenarioError, Source};
use crate::sensor::SensorSpec;

/// The bundled arm scenarios: (name, TOML text).
pub const BUNDLED: [(&str, &str); 5] = [
    ("franka-sim-b", include_str!("scenarios/franka-sim-b.toml")),
    ("franka-exp-1", include_str!("scenarios/franka-exp-1.toml")),
    ("franka-exp-2", include_str!("scenarios/franka-exp-2.toml")),
    ("franka-exp-3", include_str!("scenarios/franka-exp-3.toml")),
    ("franka-exp-4", include_str!("scenarios/franka-exp-4.toml")),
];

/// Bundled skeleton recordings: (file name, CSV text).
pub const RECORDINGS: [(&str, &str); 1] = [("reach-before.csv", include_str!("scenarios/reach-before.csv"))];

/// Names and descriptions of the bundled arm scenarios.
pub fn list() -> Vec<(String, String)> {
    BUNDLED
        .iter()
        .map(|(name, text)| {
            let d = toml::from_str::<toml::Table>(text)
                .ok()
                .and_then(|t| t.get("description").and_then(|d| d.as_str().map(str::to_owned)))
                .unwrap_or_default();
            (name.to_string(), d)
        })
        .collect()
}

/// A bundled arm scenario's source, or `None`.
pub fn bundled_source(name: &str) -> Option<Source> {
    BUNDLED.iter().find(|(n, _)| *n == name).map(|(n, t)| Source {
        name: n.to_string(),
        text: t.to_string(),
        dir: None,
    })
}

/// The robot and where it stands.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmRobotSpec {
    /// Catalog robot (`fr3`).
    pub name: String,
    /// Joint (1-based) locked to make the arm 6-dof.
    pub lock_joint: usize,
    /// Value of the locked joint, rad.
    #[serde(default)]
    pub lock_value_rad: f64,
    /// Home configuration of the free joints, rad (default: the catalog home without the locked joint).
    #[serde(default)]
    pub home_q: Option<Vec<f64>>,
    /// Sphere file (default: the bundled model of the robot).
    #[serde(default)]
    pub spheres: Option<PathBuf>,
    /// Position of the robot's base in the world, m.
    pub base_m: [f64; 3],
    /// Heading of the base, degrees about z.
    #[serde(default)]
    pub base_yaw_deg: f64,
}

/// An axis-aligned table.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmTableSpec {
    /// Lowest corner, m.
    pub min_m: [f64; 3],
    /// Highest corner, m.
    pub max_m: [f64; 3],
}

/// Where the operator's motion comes from.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum OperatorSpec {
    /// A parametric reach, seen by the cameras through their sensor models.
    Reach(ReachMotion),
    /// A recorded skeleton CSV (camera column = index into `camera`),
    /// delivered after each camera's latency.
    Replay {
        /// The CSV file (relative to the scenario file), or a bundled recording's name.
        csv: PathBuf,
        /// Added to the recording's times, s.
        #[serde(default)]
        time_offset_s: f64,
    },
}

/// Another person near the cell, seen by the same cameras.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum PersonSpec {
    /// Standing and reaching.
    Reach(ReachMotion),
    /// Walking along a line.
    Walk(WalkMotion),
}

/// Joints a camera cannot see for a while.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OcclusionSpec {
    /// Start, s.
    pub from_s: f64,
    /// End, s.
    pub to_s: f64,
    /// Joint names (Microsoft's, e.g. `ElbowLeft`).
    pub joints: Vec<String>,
}

/// One skeleton camera.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Camera position in the world, m.
    pub position_m: [f64; 3],
    /// Roll, pitch, yaw of the camera frame in the world, degrees.
    #[serde(default)]
    pub rpy_deg: [f64; 3],
    /// Sensor model (default: a Kinect V2 skeleton stream).
    #[serde(default = "SensorSpec::kinect_skeleton")]
    pub sensor: SensorSpec,
    /// Occlusions (the joints are reported as not tracked).
    #[serde(default)]
    pub occlusions: Vec<OcclusionSpec>,
}

impl CameraSpec {
    /// `world_from_camera`.
    pub fn world_from_camera(&self) -> Isometry3<f64> {
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        let t = self.position_m;
        Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), UnitQuaternion::from_euler_angles(r, p, y))
    }
}

/// The whole arm scenario.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmScenario {
    /// Name.
    pub name: String,
    /// One-line description.
    #[serde(default)]
    pub description: String,
    /// Must be `"arm"`.
    pub kind: String,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Longest run, s.
    pub max_time_s: f64,
    /// The robot.
    pub robot: ArmRobotSpec,
    /// The control law.
    #[serde(default)]
    pub control: ControllerParams,
    /// The task cycle (base frame).
    pub task: TaskCycleParams,
    /// Slow the task clock while repelled or limited (see `recell_arm::task`).
    #[serde(default = "yes")]
    pub pause_task_when_repelled: bool,
    /// Whether the safety supervisor wraps the commands.
    #[serde(default = "yes")]
    pub supervisor_enabled: bool,
    /// The supervisor.
    #[serde(default)]
    pub supervisor: SupervisorParams,
    /// The table.
    #[serde(default)]
    pub table: Option<ArmTableSpec>,
    /// The operator.
    pub operator: OperatorSpec,
    /// Other people near the cell (colleagues, visitors), each protected
    /// like the operator while within `others_range_m`.
    #[serde(default)]
    pub others: Vec<PersonSpec>,
    /// A person whose nearest capsule is within this distance of the
    /// robot's base enters the arm's distances and the supervisor, m.
    #[serde(default = "default_others_range_m")]
    pub others_range_m: f64,
    /// Capsule radii.
    #[serde(default)]
    pub body: BodyProfile,
    /// Multi-camera fusion.
    #[serde(default)]
    pub fusion: FusionParams,
    /// The skeleton cameras.
    pub camera: Vec<CameraSpec>,
    /// Windows `[from_s, to_s]` in which no camera delivers a frame.
    #[serde(default)]
    pub dropouts: Vec<[f64; 2]>,
    /// Whether the operator counts as intruding (for reports: an
    /// undisturbed run must finish on the nominal schedule).
    #[serde(default = "yes")]
    pub intrusion: bool,
}

fn yes() -> bool {
    true
}

fn default_others_range_m() -> f64 {
    3.0
}

impl ArmScenario {
    /// Parses a source with `key=value` overrides applied, and validates it.
    pub fn load(source: &Source, overrides: &[String]) -> Result<Self, ScenarioError> {
        let tree = source.tree(overrides)?;
        let s: ArmScenario = toml::Value::Table(tree).try_into().map_err(|e: toml::de::Error| {
            ScenarioError::Parse { source_name: source.name.clone(), message: e.to_string() }
        })?;
        s.validate(&source.name)?;
        Ok(s)
    }

    /// Deserialises and validates a TOML tree.
    pub fn from_tree(tree: toml::Table, source_name: &str) -> Result<Self, ScenarioError> {
        let s: ArmScenario = toml::Value::Table(tree).try_into().map_err(|e: toml::de::Error| {
            ScenarioError::Parse { source_name: source_name.into(), message: e.to_string() }
        })?;
        s.validate(source_name)?;
        Ok(s)
    }

    /// A bundled scenario by name.
    pub fn bundled(name: &str) -> Result<Self, ScenarioError> {
        let src = bundled_source(name).ok_or_else(|| ScenarioError::Unknown(name.into()))?;
        Self::load(&src, &[])
    }

    /// Checks every value's range; the error names the field.
    pub fn validate(&self, source_name: &str) -> Result<(), ScenarioError> {
        let bad = |field: &str, message: String| ScenarioError::Invalid {
            source_name: source_name.into(),
            field: field.into(),
            message,
        };
        if self.kind != "arm" {
            return Err(bad("kind", format!("`{}`: this runner takes `arm` scenarios", self.kind)));
        }
        let range = |field: &str, r: limits::Range, v: f64| {
            r.check(field, v).map(|_| ()).map_err(|e| bad(&e.field, format!("{}: expected {}", e.value, e.range)))
        };
        let range_all = |field: &str, r: limits::Range, v: &[f64]| {
            v.iter().enumerate().try_for_each(|(k, x)| range(&format!("{field}[{k}]"), r, *x))
        };
        if !(self.rate_hz.is_finite() && self.rate_hz >= 10.0 && self.rate_hz <= 10_000.0) {
            return Err(bad("rate_hz", format!("{} must be between 10 and 10000", self.rate_hz)));
        }
        if !(self.max_time_s.is_finite() && self.max_time_s > 0.0 && self.max_time_s <= 3600.0) {
            return Err(bad("max_time_s", format!("{} must be in (0, 3600]", self.max_time_s)));
        }
        if self.camera.is_empty() {
            return Err(bad("camera", "at least one camera is needed".into()));
        }
        for (i, c) in self.camera.iter().enumerate() {
            c.sensor.validate().map_err(|e| bad(&format!("camera.{i}.sensor"), e.to_string()))?;
            range_all(&format!("camera.{i}.position_m"), limits::POSITION_M, &c.position_m)?;
            range_all(&format!("camera.{i}.rpy_deg"), limits::ANGLE_DEG, &c.rpy_deg)?;
            for (k, o) in c.occlusions.iter().enumerate() {
                for j in &o.joints {
                    if joint_by_name(j).is_none() {
                        return Err(bad(
                            &format!("camera.{i}.occlusions.{k}.joints"),
                            format!("`{j}` is not a Kinect V2 joint name (e.g. ElbowLeft)"),
                        ));
                    }
                }
            }
        }
        for (i, w) in self.dropouts.iter().enumerate() {
            range_all(&format!("dropouts.{i}"), limits::DURATION_OR_ZERO_S, w)?;
            if w[0] > w[1] {
                return Err(bad(&format!("dropouts.{i}"), format!("{w:?} must be [from_s, to_s] with from ≤ to")));
            }
        }
        if let OperatorSpec::Reach(r) = &self.operator {
            for (v, f) in [(r.extend_s, "extend_s"), (r.hold_s, "hold_s"), (r.retract_s, "retract_s")] {
                range(&format!("operator.{f}"), limits::DURATION_OR_ZERO_S, v)?;
            }
        }
        if self.others.len() > recell_arm::MAX_OTHERS {
            return Err(bad("others", format!("{} people, at most {}", self.others.len(), recell_arm::MAX_OTHERS)));
        }
        for (i, o) in self.others.iter().enumerate() {
            let ok = match o {
                PersonSpec::Reach(r) => [r.extend_s, r.hold_s, r.retract_s].iter().all(|v| v.is_finite() && *v >= 0.0),
                PersonSpec::Walk(w) => {
                    w.speed_m_s.is_finite()
                        && w.speed_m_s >= 0.0
                        && w.from_m.iter().chain(&w.to_m).chain([&w.start_s]).all(|v| v.is_finite())
                }
            };
            if !ok {
                return Err(bad(&format!("others.{i}"), "times and speeds must be finite and ≥ 0".into()));
            }
        }
        if !(self.others_range_m.is_finite() && self.others_range_m > 0.0) {
            return Err(bad("others_range_m", format!("{} must be positive", self.others_range_m)));
        }
        self.control.repulsion.validate().map_err(|e| bad("control.repulsion", e.to_string()))?;
        self.control.validate().map_err(|e| bad("control", e.to_string()))?;
        self.supervisor.validate().map_err(|e| bad("supervisor", e.to_string()))?;
        let f = &self.fusion;
        range("fusion.max_age_s", limits::DURATION_S, f.max_age_s)?;
        range("fusion.tracked_weight", limits::GAIN, f.tracked_weight)?;
        range("fusion.inferred_weight", limits::GAIN_OR_ZERO, f.inferred_weight)?;
        range_all("robot.base_m", limits::POSITION_M, &self.robot.base_m)?;
        range("robot.base_yaw_deg", limits::ANGLE_DEG, self.robot.base_yaw_deg)?;
        range("robot.lock_value_rad", limits::ANGLE_RAD, self.robot.lock_value_rad)?;
        if let Some(q) = &self.robot.home_q {
            range_all("robot.home_q", limits::ANGLE_RAD, q)?;
        }
        if let Some(t) = &self.table {
            range_all("table.min_m", limits::POSITION_M, &t.min_m)?;
            range_all("table.max_m", limits::POSITION_M, &t.max_m)?;
        }
        let flat_table = self.table.as_ref().is_some_and(|t| !(0..3).all(|k| t.min_m[k] < t.max_m[k]));
        if flat_table {
            return Err(bad("table", "min_m must be below max_m on every axis".into()));
        }
        Ok(())
    }

    /// `world_from_base` of the robot.
    pub fn world_from_base(&self) -> Isometry3<f64> {
        let b = self.robot.base_m;
        Isometry3::from_parts(
            Translation3::new(b[0], b[1], b[2]),
            UnitQuaternion::from_euler_angles(0.0, 0.0, self.robot.base_yaw_deg.to_radians()),
        )
    }

    /// The table box.
    pub fn table_box(&self) -> Option<OrientedBox> {
        self.table.map(|t| OrientedBox::from_corners(Point3::from(t.min_m), Point3::from(t.max_m)))
    }
}

/// A Kinect V2 joint by Microsoft's name.
pub fn joint_by_name(name: &str) -> Option<JointId> {
    JointId::ALL.iter().copied().find(|j| j.name() == name)
}
