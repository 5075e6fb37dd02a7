//! What a cell run leaves behind: the [`CellLog`] (samples, events, tasks,
//! detections, metrics, the static scene and the settings), written to an
//! MCAP recording, read back from one, and turned into the self-contained
//! HTML report. The report is built from the log alone, so a report rebuilt
//! from a recording equals the one written by the run.
//!
//! A recording is ROS 2 by default ([`RecordingForm::Ros2`]: a rosbag2 bag
//! directory, or one MCAP file when the path ends in `.mcap`): `/tf_static`,
//! `/tf`, `/diagnostics` and `/recell/safety_markers` from
//! [`crate::ros_outputs`], and the log's channels (`/cell/sample`,
//! `/cell/event`, …, [`topics`]) as `std_msgs/msg/String` holding JSON. The
//! older Foxglove JSON form ([`RecordingForm::FoxgloveJson`]) has Foxglove
//! scene, transform and pose channels and the same log channels as JSON.
//! [`CellLog::from_recording`] reads both.

use std::path::Path;

use recell_io::foxglove::{
    Color, CylinderPrimitive, FrameTransform, FrameTransforms, Pose, PoseInFrame, Quaternion, SceneEntity, SceneUpdate,
    SpherePrimitive, Timestamp, Vector3,
};
pub use recell_io::recording::RecordingForm;
use recell_io::recording::{Recorder, RecordingError, read_recording_checked};
use recell_io::report::{Frame, GanttBar, Polyline, RunReport, TimePlot};
use recell_io::rosbag::Qos;
use recell_msgs::TFMessage;
use serde::{Deserialize, Serialize};
use serde_json::Value;

pub use crate::types::{CellMetrics, CellSample, DetectionRecord, TaskRecord};
use crate::types::{Event, EventKind};

/// The midpoints (x, y) of the operator's known capsules, m.
pub fn operator_midpoints(operator: &recell_core::skeleton::OperatorCapsules) -> Vec<[f64; 2]> {
    known_capsules(operator).map(|c| [(c.a.x + c.b.x) / 2.0, (c.a.y + c.b.y) / 2.0]).collect()
}

/// The operator's known capsules seen from above, `[ax, ay, bx, by,
/// radius]` (the larger end radius), m: what the report's top view draws.
pub fn top_view(operator: &recell_core::skeleton::OperatorCapsules) -> Vec<[f64; 5]> {
    known_capsules(operator).map(|c| [c.a.x, c.a.y, c.b.x, c.b.y, c.radius_a.max(c.radius_b)]).collect()
}

fn known_capsules(
    operator: &recell_core::skeleton::OperatorCapsules,
) -> impl Iterator<Item = &recell_core::shapes::Capsule> {
    operator.capsules.iter().zip(&operator.valid).filter(|(_, v)| **v).map(|(c, _)| c)
}

/// Everything a run leaves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct CellLog {
    /// The run's settings (cell file, options).
    pub settings: Value,
    /// The static top view (table, pack, stations, field isolines).
    pub scene: Vec<Polyline>,
    /// The planner's tasks.
    pub planned: Vec<TaskRecord>,
    /// The executed tasks.
    pub executed: Vec<TaskRecord>,
    /// Samples in time order.
    pub samples: Vec<CellSample>,
    /// Events in time order.
    pub events: Vec<Event>,
    /// Localisations.
    pub detections: Vec<DetectionRecord>,
    /// Key figures (null until the run ends).
    pub metrics: Option<CellMetrics>,
    /// When the log was read from a recording that ends mid-record: what
    /// was lost (the log holds every whole record before it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truncated: Option<String>,
}

/// A 3-D snapshot of the robot and operator for the Foxglove scene.
#[derive(Debug, Clone, Default)]
pub struct Scene3d {
    /// Robot spheres (x, y, z, r), world.
    pub spheres: Vec<[f64; 4]>,
    /// Operator capsules (a, b, r), world.
    pub capsules: Vec<([f64; 3], [f64; 3], f64)>,
    /// Base pose (x, y, yaw).
    pub base: [f64; 3],
    /// Base radius, m.
    pub base_radius_m: f64,
}

const ROBOT_COLOR: Color = Color { r: 0.0, g: 0.45, b: 0.7, a: 0.6 };
const OPERATOR_COLOR: Color = Color { r: 0.8, g: 0.47, b: 0.65, a: 0.7 };

fn yaw_quaternion(yaw: f64) -> Quaternion {
    Quaternion { x: 0.0, y: 0.0, z: (yaw / 2.0).sin(), w: (yaw / 2.0).cos() }
}

fn scene_update(t_s: f64, s: &Scene3d) -> SceneUpdate {
    let ts = Timestamp::from_secs(t_s);
    let at = |p: [f64; 3]| Pose { position: Vector3 { x: p[0], y: p[1], z: p[2] }, orientation: yaw_quaternion(0.0) };
    let robot = SceneEntity {
        timestamp: ts,
        frame_id: "world".into(),
        id: "robot".into(),
        spheres: s
            .spheres
            .iter()
            .map(|c| SpherePrimitive {
                pose: at([c[0], c[1], c[2]]),
                size: Vector3 { x: 2.0 * c[3], y: 2.0 * c[3], z: 2.0 * c[3] },
                color: ROBOT_COLOR,
            })
            .collect(),
        cylinders: vec![CylinderPrimitive {
            pose: Pose {
                position: Vector3 { x: s.base[0], y: s.base[1], z: 0.15 },
                orientation: yaw_quaternion(s.base[2]),
            },
            size: Vector3 { x: 2.0 * s.base_radius_m, y: 2.0 * s.base_radius_m, z: 0.3 },
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: ROBOT_COLOR,
        }],
        ..SceneEntity::default()
    };
    // A capsule as a cylinder along its axis plus a sphere at each end.
    let mut operator =
        SceneEntity { timestamp: ts, frame_id: "world".into(), id: "operator".into(), ..Default::default() };
    for (a, b, r) in &s.capsules {
        let av = nalgebra::Vector3::new(a[0], a[1], a[2]);
        let bv = nalgebra::Vector3::new(b[0], b[1], b[2]);
        let axis = bv - av;
        let len = axis.norm();
        let rot = nalgebra::UnitQuaternion::rotation_between(&nalgebra::Vector3::z(), &axis)
            .unwrap_or_else(nalgebra::UnitQuaternion::identity);
        let mid = (av + bv) / 2.0;
        operator.cylinders.push(CylinderPrimitive {
            pose: Pose {
                position: Vector3 { x: mid.x, y: mid.y, z: mid.z },
                orientation: Quaternion { x: rot.i, y: rot.j, z: rot.k, w: rot.w },
            },
            size: Vector3 { x: 2.0 * r, y: 2.0 * r, z: len },
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: OPERATOR_COLOR,
        });
        for p in [a, b] {
            operator.spheres.push(SpherePrimitive {
                pose: at(*p),
                size: Vector3 { x: 2.0 * r, y: 2.0 * r, z: 2.0 * r },
                color: OPERATOR_COLOR,
            });
        }
    }
    SceneUpdate { deletions: Vec::new(), entities: vec![robot, operator] }
}

/// Topic names of the recording.
pub mod topics {
    /// Foxglove scene: robot spheres, base, operator capsules.
    pub const SCENE: &str = "/cell/scene";
    /// Transforms: world → base (Foxglove JSON); the robot's and the
    /// operator's frames (ROS 2, `tf2_msgs/msg/TFMessage`).
    pub const TF: &str = "/tf";
    /// The fixed frames (ROS 2, transient local).
    pub const TF_STATIC: &str = "/tf_static";
    /// The supervisors' state (ROS 2, `diagnostic_msgs/msg/DiagnosticArray`).
    pub const DIAGNOSTICS: &str = "/diagnostics";
    /// The safety markers (ROS 2, `visualization_msgs/msg/MarkerArray`).
    pub const SAFETY_MARKERS: &str = "/recell/safety_markers";
    /// Foxglove pose of the base.
    pub const BASE_POSE: &str = "/robot/pose";
    /// JSON samples ([`super::CellSample`]), also the plots' source.
    pub const SAMPLE: &str = "/cell/sample";
    /// JSON events.
    pub const EVENT: &str = "/cell/event";
    /// JSON executed tasks.
    pub const TASK: &str = "/cell/task";
    /// JSON planned tasks.
    pub const PLAN: &str = "/cell/plan";
    /// JSON localisations.
    pub const MARKERS: &str = "/cell/markers";
    /// JSON settings.
    pub const SETTINGS: &str = "/cell/settings";
    /// JSON static top view.
    pub const STATIC_SCENE: &str = "/cell/static_scene";
    /// JSON metrics.
    pub const METRICS: &str = "/cell/metrics";
}

/// Writes a run to an MCAP recording as it goes.
pub struct CellRecorder {
    recorder: Recorder<std::io::BufWriter<std::fs::File>>,
}

impl CellRecorder {
    /// Creates the recording and writes the settings, the static scene, the
    /// plan and (ROS 2) the fixed frames. In the ROS 2 form a `path` ending
    /// in `.mcap` is one MCAP file, any other a bag directory.
    pub fn create(
        path: &Path,
        form: RecordingForm,
        settings: &Value,
        scene: &[Polyline],
        planned: &[TaskRecord],
        tf_static: &TFMessage,
    ) -> Result<Self, RecordingError> {
        let mut recorder = match form {
            RecordingForm::FoxgloveJson => Recorder::create(path)?,
            RecordingForm::Ros2 if path.extension().is_some_and(|e| e == "mcap") => Recorder::create_ros2(path)?,
            RecordingForm::Ros2 => Recorder::create_bag(path)?,
        };
        if form == RecordingForm::Ros2 {
            recorder.ros(topics::TF_STATIC, 0.0, tf_static, Qos::LATCHED)?;
        }
        recorder.json(topics::SETTINGS, 0.0, settings)?;
        recorder.json(topics::STATIC_SCENE, 0.0, &scene)?;
        for p in planned {
            recorder.json(topics::PLAN, 0.0, p)?;
        }
        Ok(Self { recorder })
    }

    /// The recording's form.
    pub fn form(&self) -> RecordingForm {
        self.recorder.form()
    }

    /// A sample, with the ROS 2 outputs of its state (ROS 2 form) when given.
    pub fn sample_ros(
        &mut self,
        s: &CellSample,
        outputs: Option<&crate::ros_outputs::RosOutputs>,
    ) -> Result<(), RecordingError> {
        let r = &mut self.recorder;
        r.json(topics::SAMPLE, s.t_s, s)?;
        if let Some(o) = outputs {
            r.ros(topics::TF, s.t_s, &o.tf, Qos::DEFAULT)?;
            r.ros(topics::DIAGNOSTICS, s.t_s, &o.diagnostics, Qos::DEFAULT)?;
            r.ros(topics::SAFETY_MARKERS, s.t_s, &o.markers, Qos::DEFAULT)?;
        }
        Ok(())
    }

    /// A sample, with its 3-D scene (Foxglove JSON form) when given.
    pub fn sample(&mut self, s: &CellSample, scene: Option<&Scene3d>) -> Result<(), RecordingError> {
        let r = &mut self.recorder;
        r.json(topics::SAMPLE, s.t_s, s)?;
        let ts = Timestamp::from_secs(s.t_s);
        let pose =
            Pose { position: Vector3 { x: s.base[0], y: s.base[1], z: 0.0 }, orientation: yaw_quaternion(s.base[2]) };
        r.foxglove(topics::BASE_POSE, s.t_s, &PoseInFrame { timestamp: ts, frame_id: "world".into(), pose })?;
        r.foxglove(
            topics::TF,
            s.t_s,
            &FrameTransforms {
                transforms: vec![FrameTransform {
                    timestamp: ts,
                    parent_frame_id: "world".into(),
                    child_frame_id: "base".into(),
                    translation: pose.position,
                    rotation: pose.orientation,
                }],
            },
        )?;
        if let Some(scene) = scene {
            r.foxglove(topics::SCENE, s.t_s, &scene_update(s.t_s, scene))?;
        }
        Ok(())
    }

    /// An event.
    pub fn event(&mut self, e: &Event) -> Result<(), RecordingError> {
        self.recorder.json(topics::EVENT, e.t_s, e)
    }

    /// An executed task.
    pub fn task(&mut self, t: &TaskRecord) -> Result<(), RecordingError> {
        self.recorder.json(topics::TASK, t.end_s, t)
    }

    /// A localisation.
    pub fn detection(&mut self, d: &DetectionRecord) -> Result<(), RecordingError> {
        self.recorder.json(topics::MARKERS, d.t_s, d)
    }

    /// The metrics, then closes the file.
    pub fn finish(mut self, metrics: &CellMetrics) -> Result<(), RecordingError> {
        self.recorder.json(topics::METRICS, metrics.sim_time_s, metrics)?;
        self.recorder.finish().map(|_| ())
    }
}

/// Why a recording could not be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file could not be read.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// A message did not have the expected form.
    #[error("{path}: message {index} on {topic} at {t_s:.3} s: {reason}")]
    Message {
        /// The file.
        path: String,
        /// Message number (0-based, file order).
        index: usize,
        /// Its topic.
        topic: String,
        /// Its time, s.
        t_s: f64,
        /// What is wrong.
        reason: String,
    },
    /// Not a cell recording.
    #[error("{0}: no /cell/settings message: not a recell cell recording")]
    NotACellRecording(String),
}

impl CellLog {
    /// Reads a cell log back from a recording (an MCAP file or a bag
    /// directory, in either form). Messages on other topics are ignored.
    pub fn from_recording(path: &Path) -> Result<CellLog, ReplayError> {
        let recording = read_recording_checked(path)?;
        let messages = recording.messages;
        let mut log = CellLog { truncated: recording.truncated, ..CellLog::default() };
        let mut have_settings = false;
        for (index, m) in messages.into_iter().enumerate() {
            let bad = |reason: String| ReplayError::Message {
                path: path.display().to_string(),
                index,
                topic: m.topic.clone(),
                t_s: m.t_s,
                reason,
            };
            fn parse<T: serde::de::DeserializeOwned>(v: Value) -> Result<T, String> {
                serde_json::from_value(v).map_err(|e| e.to_string())
            }
            match m.topic.as_str() {
                topics::SETTINGS => {
                    log.settings = m.value.clone();
                    have_settings = true;
                }
                topics::STATIC_SCENE => log.scene = parse(m.value.clone()).map_err(bad)?,
                topics::PLAN => log.planned.push(parse(m.value.clone()).map_err(bad)?),
                topics::TASK => log.executed.push(parse(m.value.clone()).map_err(bad)?),
                topics::SAMPLE => log.samples.push(parse(m.value.clone()).map_err(bad)?),
                topics::EVENT => log.events.push(parse(m.value.clone()).map_err(bad)?),
                topics::MARKERS => log.detections.push(parse(m.value.clone()).map_err(bad)?),
                topics::METRICS => log.metrics = Some(parse(m.value.clone()).map_err(bad)?),
                _ => {}
            }
        }
        if !have_settings {
            return Err(ReplayError::NotACellRecording(path.display().to_string()));
        }
        Ok(log)
    }

    /// The HTML report's content.
    pub fn report(&self) -> RunReport {
        let mut summary = Vec::new();
        match &self.metrics {
            Some(m) => {
                let gap = if m.planned_makespan_s > 0.0 {
                    100.0 * (m.executed_makespan_s - m.planned_makespan_s) / m.planned_makespan_s
                } else {
                    0.0
                };
                summary.extend([
                    ("cell".to_string(), m.cell.clone()),
                    ("planned cycle time".into(), format!("{:.1} s", m.planned_makespan_s)),
                    ("executed cycle time".into(), format!("{:.1} s ({gap:+.1} %)", m.executed_makespan_s)),
                    (
                        "tasks done".into(),
                        format!(
                            "{} of {}{}",
                            m.tasks_done,
                            m.tasks_total,
                            if m.completed { "" } else { " (incomplete)" }
                        ),
                    ),
                    ("contacts".into(), m.contacts.to_string()),
                    ("protective stops".into(), format!("{} ({:.1} s stopped)", m.protective_stops, m.stop_time_s)),
                    ("minimum separation".into(), format!("{:.3} m", m.min_separation_m)),
                    ("near misses".into(), format!("{} (below {:.2} m)", m.near_misses, m.near_miss_m)),
                    (
                        "localisations".into(),
                        format!(
                            "{} ({} failed attempts), target error ≤ {:.1} mm (pose alone: {:.1} mm)",
                            m.localisations, m.localisation_failures, m.max_target_error_mm, m.max_odometry_error_mm
                        ),
                    ),
                    ("pose jumps / base not responding".into(), format!("{} / {}", m.pose_jumps, m.base_unresponsive)),
                    ("gaze reorders".into(), m.gaze_reorders.to_string()),
                    ("base clearance to the table".into(), format!("{:.3} m", m.min_table_clearance_m)),
                ]);
            }
            None => summary.push(("status".into(), "the run did not finish".into())),
        }
        if let Some(cut) = &self.truncated {
            summary.push(("recording".into(), format!("cut short, read up to the last whole record: {cut}")));
        }
        let category = |t: &TaskRecord| {
            let shared = self.planned.iter().any(|p| p.zone == t.zone && p.agent != t.agent);
            if shared { "shared" } else { "unshared" }.to_string()
        };
        let bar = |t: &TaskRecord, schedule: &str| GanttBar {
            agent: t.agent.clone(),
            task: t.task.clone(),
            start_s: t.start_s,
            end_s: t.end_s,
            schedule: schedule.into(),
            category: category(t),
        };
        let mut gantt: Vec<GanttBar> = self.planned.iter().map(|t| bar(t, "planned")).collect();
        gantt.extend(self.executed.iter().map(|t| bar(t, "executed")));
        // Drives and protective stops as bars of their own.
        let mut drive_start: Option<(f64, String)> = None;
        let mut stop_start: Option<f64> = None;
        for e in &self.events {
            match e.kind {
                EventKind::DriveStart { .. } => drive_start = Some((e.t_s, e.task.clone().unwrap_or_default())),
                EventKind::DriveEnd { .. } => {
                    if let Some((t0, task)) = drive_start.take() {
                        gantt.push(GanttBar {
                            agent: "robot".into(),
                            task,
                            start_s: t0,
                            end_s: e.t_s,
                            schedule: "executed".into(),
                            category: "travel".into(),
                        });
                    }
                }
                _ => {}
            }
        }
        for s in &self.samples {
            let stopped = s.verdict == "protective_stop";
            match (stopped, stop_start) {
                (true, None) => stop_start = Some(s.t_s),
                (false, Some(t0)) => {
                    gantt.push(GanttBar {
                        agent: "robot".into(),
                        task: "stop".into(),
                        start_s: t0,
                        end_s: s.t_s,
                        schedule: "executed".into(),
                        category: "stop".into(),
                    });
                    stop_start = None;
                }
                _ => {}
            }
        }
        let frames = self
            .samples
            .iter()
            .map(|s| Frame {
                t: s.t_s,
                base: s.base,
                arm_reach_m: 0.855,
                tcp: [s.tcp[0], s.tcp[1]],
                operator: s.operator.clone(),
                operator_capsules: s.operator_capsules.clone(),
                stopped: s.verdict == "protective_stop",
                status: s.status.clone(),
            })
            .collect();
        let series = |f: &dyn Fn(&CellSample) -> f64| -> Vec<[f64; 2]> {
            self.samples.iter().map(|s| [s.t_s, f(s)]).filter(|p| p[1].is_finite()).collect()
        };
        let plots = vec![
            TimePlot {
                title: "Robot–operator separation and the SSM protective distance".into(),
                unit: "m".into(),
                series: vec![
                    ("separation".into(), series(&|s| s.separation_m.min(3.0))),
                    ("S_p (SSM limit)".into(), series(&|s| s.protective_m)),
                ],
            },
            TimePlot {
                title: "Arm and base separation from the operator".into(),
                unit: "m".into(),
                series: vec![
                    ("arm spheres".into(), series(&|s| s.arm_separation_m.min(3.0))),
                    ("base footprint".into(), series(&|s| s.base_separation_m.min(3.0))),
                ],
            },
            TimePlot {
                title: "Base clearance to the table".into(),
                unit: "m".into(),
                series: vec![("clearance".into(), series(&|s| s.table_clearance_m.min(2.0)))],
            },
            TimePlot {
                title: "Arm repulsion (v_rep / v_rep,max)".into(),
                unit: "1".into(),
                series: vec![("ratio".into(), series(&|s| s.repulsion_ratio))],
            },
        ];
        let markers = self.detections.iter().map(|d| serde_json::to_value(d).unwrap_or(Value::Null)).collect();
        RunReport {
            title: format!(
                "recell cell run: {}",
                self.metrics.as_ref().map_or("unfinished".to_string(), |m| m.cell.clone())
            ),
            summary,
            gantt,
            scene: self.scene.clone(),
            frames,
            plots,
            markers,
            settings: self.settings.clone(),
        }
    }
}
