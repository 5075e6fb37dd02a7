//! The cell's state as the ROS 2 messages any ROS user expects: `/tf`
//! (the robot's frames and the operator's capsules), `/tf_static` (the
//! frames fixed in the world or on the base), `/diagnostics` (the
//! supervisors' state and the reason of the last stop) and the safety
//! markers (the robot's spheres, the operator's capsules, the SSM
//! protective distance) for RViz and Foxglove.
//!
//! One builder for the ROS driver's publishers and the recorder, so that
//! what is published is what is recorded. It runs outside the control
//! tick (the driver publishes at its own rate, the recorder at the
//! recording interval) and allocates the messages it returns.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use recell_arm::Verdict;
use recell_core::shapes::Sphere;
use recell_core::skeleton::OperatorCapsules;
use recell_kin::ChainData;
use recell_msgs::{
    ColorRGBA, DiagnosticArray, DiagnosticStatus, Header, KeyValue, Marker, MarkerArray, Point, Pose, Quaternion,
    TFMessage, Time, Transform, TransformStamped, Vector3 as MsgVector3,
};
use recell_nav::Pose2;

use crate::cell::{Cell, world_from_base};
use crate::types::{Event, EventKind, verdict_name};

/// Frame names of the cell on ROS 2.
pub mod frames {
    /// The cell's floor frame (the root).
    pub const WORLD: &str = "world";
    /// The mobile base (ROS's `base_link`: x forward, z up, on the floor).
    pub const BASE: &str = "base_link";
    /// The battery pack.
    pub const PACK: &str = "pack";
    /// The marker camera's optical frame.
    pub const CAMERA: &str = "marker_camera";
    /// The tool centre point.
    pub const TCP: &str = "tcp";
    /// The prefix of the arm's links: `arm_link0` (the arm's base link) to
    /// `arm_link<n>` (after joint n).
    pub const ARM_LINK: &str = "arm_link";
    /// The prefix of the operator's capsules (`operator_forearm_left`): at
    /// the capsule's midpoint, z along its axis.
    pub const OPERATOR: &str = "operator_";
    /// The prefix of the skeleton cameras (`kinect_0`).
    pub const KINECT: &str = "kinect_";
}

/// The `/diagnostics` status names.
pub mod status {
    /// The speed and separation monitoring supervisor.
    pub const SSM: &str = "recell: SSM supervisor";
    /// The arm's repulsion from the operator.
    pub const ARM_PROTECTION: &str = "recell: arm protection";
    /// The staleness watchdog of the inputs.
    pub const WATCHDOG: &str = "recell: input watchdog";
    /// The marker localisation.
    pub const LOCALISATION: &str = "recell: localisation";
    /// The executive (task, phase).
    pub const EXECUTIVE: &str = "recell: executive";
}

/// The marker namespaces of the safety markers.
pub mod namespaces {
    /// The robot's collision spheres.
    pub const ROBOT: &str = "robot_spheres";
    /// The operator's capsules.
    pub const OPERATOR: &str = "operator_capsules";
    /// The SSM protective distance around the base.
    pub const PROTECTIVE: &str = "ssm_protective_distance";
    /// The verdict as text.
    pub const VERDICT: &str = "ssm_verdict";
}

/// The cell's state at one instant, borrowed from the runtime
/// ([`crate::CellRuntime::state`]).
#[derive(Debug, Clone)]
pub struct CellState<'a> {
    /// Now, s.
    pub t_s: f64,
    /// The base pose the state refers to (the truth in simulation, the
    /// estimate on a robot); None before the first one.
    pub base_pose: Option<Pose2>,
    /// The base's footprint radius, m.
    pub base_radius_m: f64,
    /// The arm's links in the arm's base frame (None before the first joint state).
    pub arm: Option<&'a ChainData>,
    /// Number of arm joints (links after the arm's base link).
    pub arm_joints: usize,
    /// `base_from_arm`.
    pub base_from_arm: Isometry3<f64>,
    /// The robot's collision spheres, world frame.
    pub spheres: &'a [Sphere],
    /// The operator's capsules, world frame.
    pub operator: &'a OperatorCapsules,
    /// The supervisors' verdict.
    pub verdict: Verdict,
    /// Protective separation distance S_p of the last decision, m.
    pub protective_m: f64,
    /// Robot–operator separation, m.
    pub separation_m: f64,
    /// The arm's repulsion ratio (0..1).
    pub repulsion_ratio: f64,
    /// The last protective stop (its event: part, reason, separation).
    pub last_stop: Option<&'a Event>,
    /// Inputs missing or stale (None: all fresh).
    pub stale_inputs: Option<&'a str>,
    /// Age of the operator's skeleton, s (infinite: never seen).
    pub operator_age_s: f64,
    /// The supervisor's limit on that age, s.
    pub max_operator_age_s: f64,
    /// The last localisation attempt: markers used (0: failed), RMS px, task.
    pub last_localisation: Option<(usize, Option<f64>, &'a str)>,
    /// The executive's status text.
    pub status: String,
}

/// What the publishers send and the recorder writes for one state.
#[derive(Debug, Clone, PartialEq)]
pub struct RosOutputs {
    /// `/tf`.
    pub tf: TFMessage,
    /// `/diagnostics`.
    pub diagnostics: DiagnosticArray,
    /// The safety markers.
    pub markers: MarkerArray,
}

impl RosOutputs {
    /// The messages of `state`.
    pub fn of(state: &CellState) -> Self {
        Self { tf: tf(state), diagnostics: diagnostics(state), markers: safety_markers(state) }
    }
}

fn header(t_s: f64, frame: &str) -> Header {
    Header { stamp: Time::from_secs(t_s), frame_id: frame.to_string() }
}

fn transform(t_s: f64, parent: &str, child: String, parent_from_child: &Isometry3<f64>) -> TransformStamped {
    let (p, q) = (parent_from_child.translation.vector, parent_from_child.rotation);
    TransformStamped {
        header: header(t_s, parent),
        child_frame_id: child,
        transform: Transform {
            translation: MsgVector3 { x: p.x, y: p.y, z: p.z },
            rotation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w },
        },
    }
}

/// The frames fixed in the world or on the base, for `/tf_static`: the
/// pack and the skeleton cameras in the world, the arm's base link and the
/// marker camera on the base. Stamped `t_s`.
pub fn tf_static(cell: &Cell, t_s: f64) -> TFMessage {
    let mut transforms = vec![
        transform(t_s, frames::WORLD, frames::PACK.into(), &cell.world_from_pack()),
        transform(t_s, frames::BASE, format!("{}0", frames::ARM_LINK), &cell.base_from_arm()),
        transform(t_s, frames::BASE, frames::CAMERA.into(), &cell.base_from_camera()),
    ];
    for (i, k) in cell.file.kinects.iter().enumerate() {
        transforms.push(transform(t_s, frames::WORLD, format!("{}{i}", frames::KINECT), &k.world_from_camera()));
    }
    TFMessage { transforms }
}

/// The capsule's frame: at its midpoint, z along its axis (a → b).
fn capsule_frame(a: &Point3<f64>, b: &Point3<f64>) -> Isometry3<f64> {
    let axis = b - a;
    let rotation = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
        // Antiparallel to z (or degenerate): half a turn about x, or none.
        if axis.z < 0.0 {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        } else {
            UnitQuaternion::identity()
        }
    });
    Isometry3::from_parts(Translation3::from(nalgebra::center(a, b).coords), rotation)
}

/// `/tf`: `world → base_link`, the arm's links `arm_link0 → … → arm_link<n>
/// → tcp`, and `world → operator_<limb>` for each capsule built from known
/// joints.
pub fn tf(state: &CellState) -> TFMessage {
    let t = state.t_s;
    let mut transforms = Vec::new();
    if let Some(pose) = &state.base_pose {
        transforms.push(transform(t, frames::WORLD, frames::BASE.into(), &world_from_base(pose)));
    }
    if let Some(arm) = state.arm {
        let link = |i: usize| format!("{}{i}", frames::ARM_LINK);
        for i in 1..=state.arm_joints {
            let parent_from_child = arm.base_from_link(i - 1).inverse() * arm.base_from_link(i);
            transforms.push(transform(t, &link(i - 1), link(i), &parent_from_child));
        }
        let last_from_tcp = arm.base_from_link(state.arm_joints).inverse() * arm.base_from_tcp();
        transforms.push(transform(t, &link(state.arm_joints), frames::TCP.into(), &last_from_tcp));
    }
    for (limb, c) in state.operator.iter_valid() {
        let child = format!("{}{}", frames::OPERATOR, limb.name());
        transforms.push(transform(t, frames::WORLD, child, &capsule_frame(&c.a, &c.b)));
    }
    TFMessage { transforms }
}

fn level_of(verdict: Verdict) -> u8 {
    match verdict {
        Verdict::Pass => DiagnosticStatus::OK,
        Verdict::Limited => DiagnosticStatus::WARN,
        Verdict::ProtectiveStop => DiagnosticStatus::ERROR,
    }
}

fn metres(v: f64) -> String {
    if v.is_finite() { format!("{v:.3}") } else { "none".into() }
}

fn kv(key: &str, value: String) -> KeyValue {
    KeyValue { key: key.into(), value }
}

/// The last stop's part and reason in words.
fn stop_text(stop: &Event) -> Option<String> {
    match &stop.kind {
        EventKind::ProtectiveStop { part, reason, separation_m } => {
            Some(format!("{part:?} stopped at {:.2} s: {reason} (separation {} m)", stop.t_s, metres(*separation_m)))
        }
        _ => None,
    }
}

/// `/diagnostics`: one status per supervisor (SSM, arm protection, input
/// watchdog, localisation) and the executive's, with the reason of the
/// last stop.
pub fn diagnostics(state: &CellState) -> DiagnosticArray {
    let hardware_id = "recell".to_string();
    let verdict = verdict_name(state.verdict);
    let last_stop = state.last_stop.and_then(stop_text);
    let ssm_message = match (state.verdict, &last_stop) {
        (Verdict::ProtectiveStop, Some(why)) => format!("protective stop: {why}"),
        (Verdict::ProtectiveStop, None) => "protective stop".into(),
        (Verdict::Limited, _) => "speed limited by the operator's proximity".into(),
        (Verdict::Pass, _) => "separation kept".into(),
    };
    let ssm = DiagnosticStatus {
        level: level_of(state.verdict),
        name: status::SSM.into(),
        message: ssm_message,
        hardware_id: hardware_id.clone(),
        values: vec![
            kv("verdict", verdict.into()),
            kv("separation_m", metres(state.separation_m)),
            kv("protective_distance_m", metres(state.protective_m)),
            kv("last_stop", last_stop.clone().unwrap_or_else(|| "none".into())),
        ],
    };
    let repulsing = state.repulsion_ratio > 0.0;
    let arm = DiagnosticStatus {
        level: if repulsing { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
        name: status::ARM_PROTECTION.into(),
        message: if repulsing { "the arm is repelled by the operator".into() } else { "no repulsion".into() },
        hardware_id: hardware_id.clone(),
        values: vec![kv("repulsion_ratio", format!("{:.3}", state.repulsion_ratio))],
    };
    // An operator never seen is infinitely old: stale.
    let operator_fresh = state.operator_age_s <= state.max_operator_age_s;
    let (level, message) = match (state.stale_inputs, operator_fresh) {
        (Some(inputs), _) => (DiagnosticStatus::ERROR, format!("holding: {inputs} missing or too old")),
        (None, false) => {
            (DiagnosticStatus::ERROR, "operator skeleton missing or too old: the supervisors stop the robot".into())
        }
        (None, true) => (DiagnosticStatus::OK, "inputs fresh".into()),
    };
    let watchdog = DiagnosticStatus {
        level,
        name: status::WATCHDOG.into(),
        message,
        hardware_id: hardware_id.clone(),
        values: vec![
            kv("stale_inputs", state.stale_inputs.unwrap_or("none").into()),
            kv("operator_age_s", metres(state.operator_age_s)),
            kv("max_operator_age_s", metres(state.max_operator_age_s)),
        ],
    };
    let localisation = match state.last_localisation {
        None => DiagnosticStatus {
            level: DiagnosticStatus::OK,
            name: status::LOCALISATION.into(),
            message: "no localisation yet".into(),
            hardware_id: hardware_id.clone(),
            values: Vec::new(),
        },
        Some((markers, rms, task)) => DiagnosticStatus {
            level: if markers > 0 { DiagnosticStatus::OK } else { DiagnosticStatus::WARN },
            name: status::LOCALISATION.into(),
            message: if markers > 0 {
                format!("{task}: localised on {markers} markers")
            } else {
                format!("{task}: last attempt failed")
            },
            hardware_id: hardware_id.clone(),
            values: vec![
                kv("task", task.into()),
                kv("markers", markers.to_string()),
                kv("rms_px", rms.map_or("none".into(), |r| format!("{r:.3}"))),
            ],
        },
    };
    let executive = DiagnosticStatus {
        level: DiagnosticStatus::OK,
        name: status::EXECUTIVE.into(),
        message: state.status.clone(),
        hardware_id,
        values: Vec::new(),
    };
    DiagnosticArray { header: header(state.t_s, ""), status: vec![ssm, arm, watchdog, localisation, executive] }
}

fn color(verdict: Verdict, a: f32) -> ColorRGBA {
    let (r, g, b) = match verdict {
        Verdict::Pass => (0.0, 0.62, 0.45),
        Verdict::Limited => (0.9, 0.62, 0.0),
        Verdict::ProtectiveStop => (0.84, 0.15, 0.1),
    };
    ColorRGBA { r, g, b, a }
}

const OPERATOR_COLOR: ColorRGBA = ColorRGBA { r: 0.8, g: 0.47, b: 0.65, a: 0.7 };

fn pose(iso: &Isometry3<f64>) -> Pose {
    let (p, q) = (iso.translation.vector, iso.rotation);
    Pose { position: Point { x: p.x, y: p.y, z: p.z }, orientation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w } }
}

fn at(p: &Point3<f64>) -> Pose {
    Pose { position: Point { x: p.x, y: p.y, z: p.z }, orientation: Quaternion::default() }
}

/// The safety markers, all in the world frame: a `DELETEALL` first (so
/// that nothing of an earlier state stays), the robot's spheres coloured by
/// the verdict, each operator capsule as a cylinder and its two end
/// spheres, the SSM protective distance as a disc around the base (the
/// footprint grown by S_p) and the verdict as text above the base.
pub fn safety_markers(state: &CellState) -> MarkerArray {
    let h = header(state.t_s, frames::WORLD);
    let marker = |ns: &str, id: i32, kind: i32| Marker {
        header: h.clone(),
        ns: ns.into(),
        id,
        kind,
        action: Marker::ADD,
        ..Marker::default()
    };
    let mut markers = vec![Marker { action: Marker::DELETEALL, ..marker("", 0, Marker::SPHERE) }];
    for (k, s) in state.spheres.iter().enumerate() {
        let d = 2.0 * s.radius;
        markers.push(Marker {
            pose: at(&s.center),
            scale: MsgVector3 { x: d, y: d, z: d },
            color: color(state.verdict, 0.6),
            ..marker(namespaces::ROBOT, k as i32, Marker::SPHERE)
        });
    }
    for (k, (_, c)) in state.operator.iter_valid().enumerate() {
        let r = c.radius_a.max(c.radius_b);
        let length = (c.b - c.a).norm();
        markers.push(Marker {
            pose: pose(&capsule_frame(&c.a, &c.b)),
            scale: MsgVector3 { x: 2.0 * r, y: 2.0 * r, z: length },
            color: OPERATOR_COLOR,
            ..marker(namespaces::OPERATOR, 2 * k as i32, Marker::CYLINDER)
        });
        markers.push(Marker {
            pose: Pose::default(),
            scale: MsgVector3 { x: 2.0 * r, y: 2.0 * r, z: 2.0 * r },
            color: OPERATOR_COLOR,
            points: [c.a, c.b].iter().map(|p| Point { x: p.x, y: p.y, z: p.z }).collect(),
            ..marker(namespaces::OPERATOR, 2 * k as i32 + 1, Marker::SPHERE_LIST)
        });
    }
    if let Some(base) = &state.base_pose {
        let centre = Point3::new(base.position.x, base.position.y, 0.005);
        if state.protective_m > 0.0 && state.protective_m.is_finite() {
            let d = 2.0 * (state.base_radius_m + state.protective_m);
            markers.push(Marker {
                pose: at(&centre),
                scale: MsgVector3 { x: d, y: d, z: 0.01 },
                color: color(state.verdict, 0.25),
                ..marker(namespaces::PROTECTIVE, 0, Marker::CYLINDER)
            });
        }
        markers.push(Marker {
            pose: at(&Point3::new(centre.x, centre.y, 1.6)),
            scale: MsgVector3 { x: 0.0, y: 0.0, z: 0.12 },
            color: color(state.verdict, 1.0),
            text: format!(
                "{}: separation {} m, S_p {} m",
                verdict_name(state.verdict),
                metres(state.separation_m),
                metres(state.protective_m)
            ),
            ..marker(namespaces::VERDICT, 0, Marker::TEXT_VIEW_FACING)
        });
    }
    MarkerArray { markers }
}
