//! Running an arm scenario: the operator moves, the cameras see it through
//! their sensor models, the skeletons are fused and turned into capsules,
//! the controller and the supervisor run at the control rate, and the run's
//! metrics and traces are collected (distances against the *true* operator).

use std::path::Path;

use nalgebra::{Isometry3, Point3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use recell_arm::distances::{overall, people_minima};
use recell_arm::{
    ArmController, ArmInput, Decision, GroupMinimum, MAX_GROUPS, Phase, SafetySupervisor, SphereModel, TaskCycle,
    Verdict,
};
use recell_core::skeleton::{
    FusedSkeleton, JOINT_COUNT, OperatorCapsules, SkeletonFrame, TrackingState, body_capsules, fuse, read_csv,
};
use recell_kin::{ChainData, Robot, forward_kinematics};
use serde::Serialize;
use thiserror::Error;

use super::recorded::{Cursor, RecordedPeople, RecordingView};
use super::scenario::{ArmScenario, OperatorSpec, PersonSpec, RECORDINGS, joint_by_name};
use crate::sensor::Sensor;

/// Why an arm run could not start or failed.
#[derive(Debug, Error)]
pub enum ArmRunError {
    /// The scenario does not fit the robot (unknown robot, bad joint, bad sphere file, CSV).
    #[error("{0}")]
    Setup(String),
    /// The controller failed during the run.
    #[error("at t = {time_s:.3} s: {message}")]
    Runtime {
        /// When.
        time_s: f64,
        /// What.
        message: String,
    },
}

/// One sample of the run's trace (taken at 50 Hz and at every verdict change).
#[derive(Debug, Clone, Serialize)]
pub struct ArmSample {
    /// Time, s.
    pub t_s: f64,
    /// TCP position in the world, m.
    pub tcp_m: [f64; 3],
    /// Desired TCP position in the world, m.
    pub reference_m: [f64; 3],
    /// True minimum distance per group, m (∞ → null when no operator).
    pub group_distance_m: Vec<f64>,
    /// Repulsive speed per group, m/s.
    pub group_repulsion_m_s: Vec<f64>,
    /// Overall true minimum distance, m.
    pub min_distance_m: f64,
    /// Task phase.
    pub phase: Phase,
    /// Supervisor verdict (pass when off).
    pub verdict: Verdict,
    /// The robot's spheres in the world: centre x, y, z and radius, m (for
    /// the run's recording).
    #[serde(skip)]
    pub spheres_m: Vec<[f64; 4]>,
    /// The people's true capsules in the world, the operator's first: ends
    /// a and b and the mean radius, m (for the run's recording).
    #[serde(skip)]
    pub people_capsules_m: Vec<[f64; 7]>,
}

/// The metrics of an arm run.
#[derive(Debug, Clone, Serialize)]
pub struct ArmMetrics {
    /// Scenario name.
    pub scenario: String,
    /// Smallest true robot-sphere to operator-capsule distance, surface to surface, m.
    pub min_distance_m: f64,
    /// Whether any sphere touched a capsule.
    pub contact: bool,
    /// Whether the task cycle completed.
    pub task_completed: bool,
    /// Time to complete the cycle, s (the run's length if it did not).
    pub task_time_s: f64,
    /// The cycle's duration without interruption, s.
    pub nominal_task_time_s: f64,
    /// Sensed distance at which the repulsion first exceeded 1 % of its maximum, m.
    pub avoidance_onset_distance_m: Option<f64>,
    /// When that happened, s.
    pub avoidance_onset_time_s: Option<f64>,
    /// Protective stops of the supervisor (entries into the stopped state).
    pub protective_stops: usize,
    /// Ticks stopped by the supervisor.
    pub stop_ticks: usize,
    /// Ticks with a limited command.
    pub limited_ticks: usize,
    /// Largest distance between the TCP and its reference, m (the deviation).
    pub max_deviation_m: f64,
    /// Largest repulsive speed commanded, m/s.
    pub max_repulsion_m_s: f64,
    /// Smallest distance from a robot sphere to the table, m (null without a table).
    pub min_table_distance_m: Option<f64>,
    /// Smallest true distance per link group, m.
    pub group_min_distance_m: Vec<f64>,
    /// Smallest true distance per person, m: the operator, then each of
    /// the scenario's `others`, then a recording's other bodies (∞ → null
    /// for one never present).
    pub person_min_distance_m: Vec<f64>,
    /// Every contact (a run of ticks in which a robot sphere touches a
    /// person), classified.
    pub contacts: Vec<Contact>,
    /// Contacts in which the robot moved towards the person.
    pub contacts_robot_approaching: usize,
    /// Contacts in which the robot retreated or stood while the person moved in.
    pub contacts_person_moving_in: usize,
    /// Contacts that a jump the jump rule flagged brought about.
    pub contacts_sensor_artefact: usize,
    /// With a recording: joint positions the jump rule held, frames it
    /// flagged, and ticks the arm was stopped by it (`JumpRule::Stop`).
    pub recording: Option<RecordingStats>,
    /// ρ_F of the run, m.
    pub rho_m: f64,
    /// Whether the supervisor was on.
    pub supervisor_enabled: bool,
    /// First time the supervisor stopped because the operator data went stale, s.
    pub first_stale_stop_s: Option<f64>,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// Ticks run.
    pub ticks: usize,
}

/// What brought a contact about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactKind {
    /// The robot's closest sphere moved towards the person (faster than
    /// the supervisor's approach tolerance) as the contact began.
    RobotApproaching,
    /// The robot retreated or stood while the person moved in.
    PersonMovingIn,
    /// The person's frame at the contact's start was one the jump rule
    /// flagged as implausible (a glitch, not a motion the arm was shown).
    SensorArtefact,
}

/// One contact: from the first tick a sphere touches a person to the first
/// tick it no longer does.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Contact {
    /// Start, s.
    pub start_s: f64,
    /// End, s (the run's end if it lasted).
    pub end_s: f64,
    /// The person: 0 the operator, `k` the `k`-th other person.
    pub person: usize,
    /// Deepest (most negative) separation, m.
    pub min_distance_m: f64,
    /// Speed of the closest sphere towards the person at the start (its
    /// velocity projected on the separation direction), m/s: what
    /// ISO/TS 15066's transient-contact limits bound.
    pub robot_speed_towards_m_s: f64,
    /// The largest such speed during the contact, m/s.
    pub max_robot_speed_towards_m_s: f64,
    /// The class.
    pub kind: ContactKind,
}

/// How the jump rule acted on a replayed recording.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RecordingStats {
    /// Bodies in the recording besides the operator.
    pub other_people: usize,
    /// Joint positions held at their last plausible position (in the
    /// cameras' frames when the cameras see the recording).
    pub held_joints: u64,
    /// The recording's body frames with an implausible jump (these classify
    /// contacts as sensor artefacts).
    pub flagged_frames: u64,
    /// Ticks the arm was stopped because the rule is `stop`.
    pub jump_stop_ticks: usize,
    /// How the recording was fitted.
    pub fit: super::recorded::RecordingFit,
    /// Who saw it.
    pub view: RecordingView,
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct ArmRun {
    /// Metrics.
    pub metrics: ArmMetrics,
    /// Trace.
    pub samples: Vec<ArmSample>,
    /// Supervisor decisions that were not a plain pass (every limit and stop, with its terms).
    pub decisions: Vec<Decision>,
    /// Joint positions at the trace's samples, rad.
    pub q_samples: Vec<Vec<f64>>,
}

/// The operator's motion source during a run.
enum OperatorSource {
    Reach(super::operator::ReachMotion, Vec<Sensor<[Point3<f64>; JOINT_COUNT]>>),
    Replay { frames: Vec<SkeletonFrame>, next: usize, offset_s: f64 },
}

/// How long the cameras run before the robot starts, s.
pub const WARMUP_S: f64 = 0.5;

fn load_replay(s: &ArmScenario, csv: &Path, dir: Option<&Path>) -> Result<Vec<SkeletonFrame>, ArmRunError> {
    let name = csv.display().to_string();
    // A file next to the scenario wins; otherwise a bundled recording of that name.
    let path = dir.map(|d| d.join(csv)).unwrap_or_else(|| csv.to_path_buf());
    let bundled = RECORDINGS.iter().find(|(n, _)| *n == name);
    let text = match bundled {
        Some((_, t)) if !path.is_file() => t.to_string(),
        _ => std::fs::read_to_string(&path).map_err(|e| ArmRunError::Setup(format!("{}: {e}", path.display())))?,
    };
    let frames = read_csv(&text).map_err(|e| ArmRunError::Setup(format!("{name}: {e}")))?;
    if let Some(f) = frames.iter().find(|f| f.camera as usize >= s.camera.len()) {
        return Err(ArmRunError::Setup(format!(
            "{name}: frame at {} s is from camera {}, the scenario has {} cameras",
            f.time_s,
            f.camera,
            s.camera.len()
        )));
    }
    if frames.is_empty() {
        return Err(ArmRunError::Setup(format!("{name}: no frames")));
    }
    Ok(frames)
}

/// One occlusion window of a camera: from, to (s) and the joints hidden.
type Occlusion = (f64, f64, Vec<usize>);

/// Feeds one person's true skeleton (world frame) to every camera's sensor
/// model and keeps each camera's latest delivered frame, with `occlusions`
/// applied. Returns whether any camera delivered a new frame.
#[allow(clippy::too_many_arguments)]
fn observe(
    truth: &SkeletonFrame,
    t: f64,
    world_from_camera: &[Isometry3<f64>],
    sensors: &mut [Sensor<[Point3<f64>; JOINT_COUNT]>],
    latest: &mut [Option<SkeletonFrame>],
    occlusions: &[Vec<Occlusion>],
    rng: &mut ChaCha8Rng,
) -> bool {
    let mut new_data = false;
    for (c, sensor) in sensors.iter_mut().enumerate() {
        let camera_from_world = world_from_camera[c].inverse();
        let truth_cam = truth.joints.map(|p| camera_from_world * p);
        // The sensor model's clock starts at 0: shift it by the warm-up.
        sensor.update(t + WARMUP_S, &truth_cam, rng);
        if let Some(r) = sensor.latest(t + WARMUP_S) {
            let sampled_at_s = r.sampled_at_s - WARMUP_S;
            if latest[c].is_none_or(|f| f.time_s != sampled_at_s) {
                let mut f = SkeletonFrame {
                    time_s: sampled_at_s,
                    camera: c as u32,
                    joints: r.value,
                    states: [TrackingState::Tracked; JOINT_COUNT],
                };
                for (from, to, joints) in occlusions.get(c).into_iter().flatten() {
                    if sampled_at_s >= *from && sampled_at_s < *to {
                        for &j in joints {
                            f.states[j] = TrackingState::NotTracked;
                        }
                    }
                }
                latest[c] = Some(f);
                new_data = true;
            }
        }
    }
    new_data
}

/// A recorded person absent from the recording for longer than this has
/// left the cell, s.
const PRESENCE_GAP_S: f64 = 0.5;

/// One recorded person seen by the scenario's cameras: their sensor models,
/// latest frames, jump guard (one body per camera), bone envelope, and
/// whether each camera's latest frame asked for a stop.
struct CameraView {
    sensors: Vec<Sensor<[Point3<f64>; JOINT_COUNT]>>,
    latest: Vec<Option<SkeletonFrame>>,
    guard: recell_body::guard::JumpGuard,
    envelope: recell_body::guard::BoneEnvelope,
    stop: Vec<bool>,
}

impl CameraView {
    fn new(s: &ArmScenario, r: &RecordedPeople) -> Result<Self, crate::sensor::SensorError> {
        Ok(Self {
            sensors: s.camera.iter().map(|c| Sensor::new(c.sensor)).collect::<Result<_, _>>()?,
            latest: vec![None; s.camera.len()],
            guard: recell_body::guard::JumpGuard::new(r.guard),
            envelope: recell_body::guard::BoneEnvelope::new(r.bone_window_s),
            stop: vec![false; s.camera.len()],
        })
    }

    /// Shows the recorded skeleton `truth` (world frame) to every camera;
    /// joints the recording does not track stay untracked. Each new frame
    /// passes the jump rule; when any camera delivered, the fused capsules
    /// after the bone envelope.
    fn observe(
        &mut self,
        truth: &SkeletonFrame,
        t: f64,
        world_from_camera: &[Isometry3<f64>],
        occlusions: &[Vec<Occlusion>],
        s: &ArmScenario,
        rng: &mut ChaCha8Rng,
    ) -> Option<OperatorCapsules> {
        let before: Vec<f64> = self.latest.iter().map(|f| f.map_or(f64::NAN, |f| f.time_s)).collect();
        if !observe(truth, t, world_from_camera, &mut self.sensors, &mut self.latest, occlusions, rng) {
            return None;
        }
        for (c, frame) in self.latest.iter_mut().enumerate() {
            let Some(f) = frame.as_mut().filter(|f| f.time_s != before[c]) else { continue };
            for (state, recorded) in f.states.iter_mut().zip(&truth.states) {
                *state = (*state).min(*recorded);
            }
            let outcome = self.guard.apply(c as u64, f);
            self.stop[c] = outcome == recell_body::guard::GuardOutcome::Stop;
        }
        let fused = fuse(world_from_camera, &self.latest, t, &s.fusion).ok()?;
        let mut caps = body_capsules(&fused, &s.body);
        self.envelope.apply(0, &mut caps);
        Some(caps)
    }
}

/// Another person during a run: the motion, its sensors and latest frames.
struct Other {
    spec: PersonSpec,
    sensors: Vec<Sensor<[Point3<f64>; JOINT_COUNT]>>,
    latest: Vec<Option<SkeletonFrame>>,
}

impl Other {
    fn skeleton_at(&self, t: f64) -> SkeletonFrame {
        match &self.spec {
            PersonSpec::Reach(r) => r.skeleton_at(t),
            PersonSpec::Walk(w) => w.skeleton_at(t),
        }
    }
}

/// Whether any valid capsule of `person` comes within `range_m` of `point`.
fn within_range(person: &OperatorCapsules, point: &Point3<f64>, range_m: f64) -> bool {
    person.iter_valid().any(|(_, c)| {
        let axis = c.b - c.a;
        let u = if axis.norm_squared() > 0.0 {
            ((point - c.a).dot(&axis) / axis.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (c.a + axis * u - point).norm() - c.radius_a.max(c.radius_b) <= range_m
    })
}

/// The smallest distance from the robot's spheres to one person (∞ when
/// none of the person's capsules is valid).
fn person_minimum(
    spheres: &SphereModel,
    spheres_world: &[recell_core::shapes::Sphere],
    person: &OperatorCapsules,
    scratch: &mut [GroupMinimum],
    t: f64,
) -> Result<f64, ArmRunError> {
    recell_arm::distances::operator_minima(spheres, spheres_world, person, scratch)
        .map_err(|e| ArmRunError::Runtime { time_s: t, message: e.to_string() })?;
    Ok(overall(&scratch[..spheres.group_count()]).distance_m)
}

/// Runs a scenario with a seed (noise and dropout). `dir` is the scenario
/// file's folder for relative paths (None for bundled scenarios).
pub fn run(s: &ArmScenario, seed: u64, dir: Option<&Path>) -> Result<ArmRun, ArmRunError> {
    run_inner(s, seed, dir, None)
}

/// Runs a scenario with a recorded session as its people (see
/// [`super::recorded`]): the recording's operator replaces the scenario's,
/// its other bodies join the scenario's `others`.
pub fn run_recorded(
    s: &ArmScenario,
    seed: u64,
    dir: Option<&Path>,
    people: &RecordedPeople,
) -> Result<ArmRun, ArmRunError> {
    run_inner(s, seed, dir, Some(people))
}

fn run_inner(
    s: &ArmScenario,
    seed: u64,
    dir: Option<&Path>,
    recorded: Option<&RecordedPeople>,
) -> Result<ArmRun, ArmRunError> {
    let setup = |m: String| ArmRunError::Setup(m);
    let robot: Robot = s.robot.name.parse().map_err(|e: recell_kin::KinError| setup(format!("robot.name: {e}")))?;
    let full = robot.chain();
    let chain =
        full.lock(s.robot.lock_joint, s.robot.lock_value_rad).map_err(|e| setup(format!("robot.lock_joint: {e}")))?;
    let spheres = match &s.robot.spheres {
        None => SphereModel::bundled(robot, &full),
        Some(p) => {
            let path = dir.map(|d| d.join(p)).unwrap_or_else(|| p.clone());
            let text = std::fs::read_to_string(&path).map_err(|e| setup(format!("{}: {e}", path.display())))?;
            SphereModel::from_toml(&text, &full)
        }
    }
    .map_err(|e| setup(format!("robot.spheres: {e}")))?;
    let mut q: Vec<f64> = match &s.robot.home_q {
        Some(q) => q.clone(),
        None => {
            let mut h = robot.home();
            h.remove(s.robot.lock_joint - 1);
            h
        }
    };
    chain.check_q(&q, true).map_err(|e| setup(format!("robot.home_q: {e}")))?;
    let world_from_base = s.world_from_base();
    let table = s.table_box();
    let mut ctl = ArmController::new(chain.clone(), spheres.clone(), s.control, world_from_base, table)
        .map_err(|e| setup(format!("control: {e}")))?;
    let mut sup = SafetySupervisor::new(s.supervisor).map_err(|e| setup(format!("supervisor: {e}")))?;
    let mut data = ChainData::new(&chain);
    forward_kinematics(&chain, &mut data, &q).map_err(|e| setup(e.to_string()))?;
    let home_tcp = data.base_from_tcp();
    let mut task = TaskCycle::new(s.task, home_tcp).map_err(|e| setup(format!("task: {e}")))?;
    let world_from_camera: Vec<Isometry3<f64>> = s.camera.iter().map(|c| c.world_from_camera()).collect();
    let occlusions: Vec<Vec<(f64, f64, Vec<usize>)>> = s
        .camera
        .iter()
        .map(|c| {
            c.occlusions
                .iter()
                .map(|o| {
                    (o.from_s, o.to_s, o.joints.iter().filter_map(|j| joint_by_name(j)).map(|j| j.index()).collect())
                })
                .collect()
        })
        .collect();
    let mut source = match &s.operator {
        OperatorSpec::Reach(r) => OperatorSource::Reach(
            *r,
            s.camera
                .iter()
                .map(|c| Sensor::new(c.sensor))
                .collect::<Result<_, _>>()
                .map_err(|e| setup(format!("camera sensor: {e}")))?,
        ),
        OperatorSpec::Replay { csv, time_offset_s } => {
            OperatorSource::Replay { frames: load_replay(s, csv, dir)?, next: 0, offset_s: *time_offset_s }
        }
    };
    let mut others: Vec<Other> = s
        .others
        .iter()
        .map(|spec| {
            Ok(Other {
                spec: *spec,
                sensors: s.camera.iter().map(|c| Sensor::new(c.sensor)).collect::<Result<_, _>>()?,
                latest: vec![None; s.camera.len()],
            })
        })
        .collect::<Result<_, crate::sensor::SensorError>>()
        .map_err(|e| setup(format!("camera sensor: {e}")))?;
    let workstation = world_from_base * Point3::from(s.task.above_bolt_m);
    let prepared =
        recorded.map(|r| r.prepare(&workstation, &s.body, recell_arm::MAX_OTHERS - s.others.len())).transpose()?;
    let people = 1 + s.others.len() + prepared.as_ref().map_or(0, |p| p.others);
    let mut others_sensed = vec![OperatorCapsules::none(f64::NEG_INFINITY); people - 1];
    let mut others_in_range = Vec::with_capacity(people - 1);
    let mut truth_people = vec![OperatorCapsules::none(0.0); people - 1];
    // With a recording: the truth's operator, whether each person's frame
    // now was flagged, whether each asks for a stop, and the read positions.
    let mut truth_operator = OperatorCapsules::none(0.0);
    let mut truth_flagged = vec![false; people];
    let mut jump_stop = vec![false; people];
    let (mut deliver_at, mut truth_at) = (Cursor::default(), Cursor::default());
    let mut jump_stop_ticks = 0;
    let latency_s = s.camera[0].sensor.latency_s;
    // With a recording observed by the scenario's cameras: each person's
    // sensors, frames and guards, and the recording's frame as of now.
    let mut views: Vec<CameraView> = match (recorded, &prepared) {
        (Some(r), Some(_)) if r.view == RecordingView::Cameras => (0..people - s.others.len())
            .map(|_| CameraView::new(s, r))
            .collect::<Result<_, _>>()
            .map_err(|e| setup(format!("camera sensor: {e}")))?,
        _ => Vec::new(),
    };
    let mut truth_world: Vec<Option<SkeletonFrame>> = vec![None; views.len()];
    // Contacts: the one under way, and the spheres' centres a tick ago.
    let mut contacts: Vec<Contact> = Vec::new();
    let mut in_contact = false;
    let mut prev_centres: Vec<Point3<f64>> = vec![Point3::origin(); spheres.spheres().len()];
    let base_in_world = Point3::from(world_from_base.translation.vector);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut latest: Vec<Option<SkeletonFrame>> = vec![None; s.camera.len()];
    let mut sensed = OperatorCapsules::none(f64::NEG_INFINITY);
    let groups = spheres.group_count();
    let mut true_min = [GroupMinimum::NONE; MAX_GROUPS];
    let mut person_min = [GroupMinimum::NONE; MAX_GROUPS];

    let dt = 1.0 / s.rate_hz;
    let max_ticks = (s.max_time_s * s.rate_hz).ceil() as usize;
    let sample_every = ((s.rate_hz / 50.0).round() as usize).max(1);
    let mut samples = Vec::new();
    let mut q_samples = Vec::new();
    let mut decisions = Vec::new();
    let mut m = ArmMetrics {
        scenario: s.name.clone(),
        min_distance_m: f64::INFINITY,
        contact: false,
        task_completed: false,
        task_time_s: 0.0,
        nominal_task_time_s: task.nominal_duration_s(),
        avoidance_onset_distance_m: None,
        avoidance_onset_time_s: None,
        protective_stops: 0,
        stop_ticks: 0,
        limited_ticks: 0,
        max_deviation_m: 0.0,
        max_repulsion_m_s: 0.0,
        min_table_distance_m: None,
        group_min_distance_m: vec![f64::INFINITY; groups],
        person_min_distance_m: vec![f64::INFINITY; people],
        contacts: Vec::new(),
        contacts_robot_approaching: 0,
        contacts_person_moving_in: 0,
        contacts_sensor_artefact: 0,
        recording: None,
        rho_m: s.control.repulsion.rho_m,
        supervisor_enabled: s.supervisor_enabled,
        first_stale_stop_s: None,
        rate_hz: s.rate_hz,
        ticks: 0,
    };
    let mut clock_rate = 1.0;
    let mut last_verdict = Verdict::Pass;
    // The cameras run for a while before the robot starts, so that the
    // skeleton stream is up at t = 0.
    let warmup_ticks = (WARMUP_S * s.rate_hz).ceil() as i64;
    for k in -warmup_ticks..=max_ticks as i64 {
        let t = k as f64 * dt;
        let in_dropout = s.dropouts.iter().any(|w| t >= w[0] && t < w[1]);
        // The operator and what the cameras deliver.
        let mut new_data = false;
        let mut truth_frame = SkeletonFrame::empty(t, 0);
        if let (Some(p), Some(r)) = (&prepared, recorded) {
            let first = s.others.len();
            let start_s = -WARMUP_S;
            let alone = r.view == RecordingView::RecordingAlone;
            deliver_at.advance(
                p,
                r.fit,
                start_s,
                if alone { t - latency_s } else { f64::NEG_INFINITY },
                |ts, bodies| {
                    if in_dropout {
                        return;
                    }
                    for b in bodies {
                        let caps = OperatorCapsules { time_s: ts, ..b.guarded };
                        jump_stop[b.slot] = b.stop;
                        if b.slot == 0 {
                            sensed = caps;
                        } else {
                            others_sensed[first + b.slot - 1] = caps;
                        }
                    }
                },
            );
            truth_at.advance(p, r.fit, start_s, t, |ts, bodies| {
                for b in bodies {
                    if let Some(w) = truth_world.get_mut(b.slot) {
                        *w = Some(SkeletonFrame { time_s: ts, ..b.world });
                    }
                    truth_flagged[if b.slot == 0 { 0 } else { first + b.slot }] = b.flagged;
                    if b.slot == 0 {
                        truth_operator = b.raw;
                    } else {
                        truth_people[first + b.slot - 1] = b.raw;
                    }
                }
            });
            for (slot, (view, truth)) in views.iter_mut().zip(&truth_world).enumerate() {
                // A person the recording no longer holds is gone: nothing to see.
                let Some(truth) = truth.filter(|f| t - f.time_s <= PRESENCE_GAP_S) else { continue };
                if in_dropout {
                    continue;
                }
                let hidden: &[Vec<Occlusion>] = if slot == 0 { &occlusions } else { &[] };
                if let Some(caps) = view.observe(&truth, t, &world_from_camera, hidden, s, &mut rng) {
                    if slot == 0 {
                        sensed = caps;
                    } else {
                        others_sensed[first + slot - 1] = caps;
                    }
                }
                jump_stop[slot] = view.stop.iter().any(|j| *j);
            }
            // A recorded person no longer tracked leaves after the fusion's age limit.
            for o in others_sensed[first..].iter_mut() {
                if t - o.time_s > s.fusion.max_age_s {
                    *o = OperatorCapsules::none(o.time_s);
                }
            }
        } else {
            match &mut source {
                OperatorSource::Reach(reach, sensors) => {
                    truth_frame = reach.skeleton_at(t);
                    if !in_dropout {
                        new_data =
                            observe(&truth_frame, t, &world_from_camera, sensors, &mut latest, &occlusions, &mut rng);
                    }
                }
                OperatorSource::Replay { frames, next, offset_s } => {
                    while *next < frames.len() {
                        let f = frames[*next];
                        let camera = f.camera as usize;
                        let sampled = f.time_s + *offset_s;
                        if sampled + s.camera[camera].sensor.latency_s > t + 1e-9 {
                            break;
                        }
                        *next += 1;
                        if !in_dropout {
                            latest[camera] = Some(SkeletonFrame { time_s: sampled, ..f });
                            new_data = true;
                        }
                    }
                    // The truth is the recording itself (in the world), as of now.
                    let idx = frames.partition_point(|f| f.time_s + *offset_s <= t).saturating_sub(1);
                    let f = frames[idx];
                    truth_frame = f.transformed(&world_from_camera[f.camera as usize]);
                }
            }
        }
        let fused = if new_data { fuse(&world_from_camera, &latest, t, &s.fusion).ok() } else { None };
        if let Some(fused) = fused {
            sensed = body_capsules(&fused, &s.body);
        }
        // The other people, through the same cameras (no occlusions).
        for ((o, seen), truth) in others.iter_mut().zip(&mut others_sensed).zip(&mut truth_people) {
            let frame = o.skeleton_at(t);
            *truth = body_capsules(&FusedSkeleton::from_single(&frame), &s.body);
            if !in_dropout
                && observe(&frame, t, &world_from_camera, &mut o.sensors, &mut o.latest, &[], &mut rng)
                && let Ok(fused) = fuse(&world_from_camera, &o.latest, t, &s.fusion)
            {
                *seen = body_capsules(&fused, &s.body);
            }
        }
        if k < 0 {
            continue;
        }
        let k = k as usize;
        let truth_caps = if prepared.is_some() {
            truth_operator
        } else {
            body_capsules(&FusedSkeleton::from_single(&truth_frame), &s.body)
        };
        // Everyone within range enters the distances, each in its own slot.
        others_in_range.clear();
        others_in_range.extend(others_sensed.iter().map(|p| {
            if within_range(p, &base_in_world, s.others_range_m) { *p } else { OperatorCapsules::none(p.time_s) }
        }));

        // Control and supervision.
        let rate = if s.pause_task_when_repelled { clock_rate } else { 1.0 };
        let (target, ff) = task.reference(rate);
        let input = ArmInput {
            q: &q,
            target_in_base: target,
            feedforward_in_base: ff,
            operator: &sensed,
            others: &others_in_range,
        };
        let mut cmd = ctl.step(&input, dt).map_err(|e| ArmRunError::Runtime { time_s: t, message: e.to_string() })?;
        let mut verdict = Verdict::Pass;
        let mut scale = 1.0;
        if s.supervisor_enabled {
            let d = sup.check_arm_people(&ctl, &sensed, &others_in_range, t, &q, &mut cmd);
            verdict = d.verdict;
            scale = d.scale;
            if d.verdict != Verdict::Pass {
                decisions.push(d);
            }
            if d.reason == recell_arm::StopReason::StaleOperator && m.first_stale_stop_s.is_none() {
                m.first_stale_stop_s = Some(t);
            }
        }
        // The jump rule `stop`: the arm stands while a person's latest frame jumped.
        if jump_stop.iter().any(|j| *j) {
            cmd.qdot = [0.0; recell_kin::MAX_DOF];
            scale = 0.0;
            verdict = Verdict::ProtectiveStop;
            jump_stop_ticks += 1;
        }
        clock_rate = ((1.0 - cmd.max_repulsion_ratio) * scale).clamp(0.0, 1.0);

        // Metrics against the true operator, at the current joints.
        people_minima(&spheres, ctl.spheres_world(), &truth_caps, &truth_people, &mut true_min)
            .map_err(|e| ArmRunError::Runtime { time_s: t, message: e.to_string() })?;
        let o = overall(&true_min[..groups]);
        if o.valid {
            m.person_min_distance_m[0] = m.person_min_distance_m[0].min(if others.is_empty() {
                o.distance_m
            } else {
                person_minimum(&spheres, ctl.spheres_world(), &truth_caps, &mut person_min, t)?
            });
        }
        for (best, person) in m.person_min_distance_m[1..].iter_mut().zip(&truth_people) {
            *best = best.min(person_minimum(&spheres, ctl.spheres_world(), person, &mut person_min, t)?);
        }
        if o.valid {
            m.min_distance_m = m.min_distance_m.min(o.distance_m);
        }
        // Contacts, with the closest sphere's speed towards the person.
        let towards = if k == 0 || !o.valid {
            0.0
        } else {
            (ctl.spheres_world()[o.sphere].center - prev_centres[o.sphere]).dot(&o.normal) / dt
        };
        let touching = o.valid && o.distance_m <= 0.0;
        if touching && !in_contact {
            let kind = if truth_flagged[o.body] {
                ContactKind::SensorArtefact
            } else if towards > s.supervisor.approach_tolerance_m_s {
                ContactKind::RobotApproaching
            } else {
                ContactKind::PersonMovingIn
            };
            contacts.push(Contact {
                start_s: t,
                end_s: t,
                person: o.body,
                min_distance_m: o.distance_m,
                robot_speed_towards_m_s: towards,
                max_robot_speed_towards_m_s: towards,
                kind,
            });
        }
        if let Some(c) = contacts.last_mut().filter(|_| touching) {
            c.end_s = t;
            c.min_distance_m = c.min_distance_m.min(o.distance_m);
            c.max_robot_speed_towards_m_s = c.max_robot_speed_towards_m_s.max(towards);
        }
        in_contact = touching;
        for (p, sphere) in prev_centres.iter_mut().zip(ctl.spheres_world()) {
            *p = sphere.center;
        }
        for (best, now) in m.group_min_distance_m.iter_mut().zip(&true_min[..groups]) {
            if now.valid {
                *best = best.min(now.distance_m);
            }
        }
        if table.is_some() {
            let tmin = overall(ctl.table_minima()).distance_m;
            m.min_table_distance_m = Some(m.min_table_distance_m.map_or(tmin, |v: f64| v.min(tmin)));
        }
        let rep_max = cmd.repulsion_m_s[..groups].iter().fold(0.0f64, |a, b| a.max(*b));
        m.max_repulsion_m_s = m.max_repulsion_m_s.max(rep_max);
        if m.avoidance_onset_distance_m.is_none() && cmd.max_repulsion_ratio > 0.01 {
            m.avoidance_onset_distance_m = Some(overall(ctl.operator_minima()).distance_m);
            m.avoidance_onset_time_s = Some(t);
        }
        let tcp_base = ctl.data().base_from_tcp().translation.vector;
        if task.phase() != Phase::Done {
            m.max_deviation_m = m.max_deviation_m.max((target.translation.vector - tcp_base).norm());
        }
        if k.is_multiple_of(sample_every) || verdict != last_verdict {
            let tcp_w = world_from_base * Point3::from(tcp_base);
            let ref_w = world_from_base * Point3::from(target.translation.vector);
            samples.push(ArmSample {
                t_s: t,
                tcp_m: [tcp_w.x, tcp_w.y, tcp_w.z],
                reference_m: [ref_w.x, ref_w.y, ref_w.z],
                group_distance_m: true_min[..groups].iter().map(|g| g.distance_m).collect(),
                group_repulsion_m_s: cmd.repulsion_m_s[..groups].to_vec(),
                min_distance_m: o.distance_m,
                phase: task.phase(),
                verdict,
                spheres_m: ctl.spheres_world().iter().map(|b| [b.center.x, b.center.y, b.center.z, b.radius]).collect(),
                people_capsules_m: std::iter::once(&truth_caps)
                    .chain(&truth_people)
                    .flat_map(|p| p.iter_valid())
                    .map(|(_, c)| [c.a.x, c.a.y, c.a.z, c.b.x, c.b.y, c.b.z, 0.5 * (c.radius_a + c.radius_b)])
                    .collect(),
            });
            q_samples.push(q.clone());
        }
        last_verdict = verdict;

        // Integrate and advance the task.
        for (qi, v) in q.iter_mut().zip(cmd.qdot()) {
            *qi += v * dt;
        }
        task.advance(dt, &Point3::from(tcp_base), rate);
        m.ticks = k + 1;
        if task.phase() == Phase::Done {
            break;
        }
    }
    m.contact = m.min_distance_m <= 0.0;
    let count = |kind| contacts.iter().filter(|c| c.kind == kind).count();
    m.contacts_robot_approaching = count(ContactKind::RobotApproaching);
    m.contacts_person_moving_in = count(ContactKind::PersonMovingIn);
    m.contacts_sensor_artefact = count(ContactKind::SensorArtefact);
    m.contacts = contacts;
    if let (Some(p), Some(r)) = (&prepared, recorded) {
        m.recording = Some(RecordingStats {
            other_people: p.others,
            held_joints: if views.is_empty() {
                p.held_joints
            } else {
                views.iter().map(|v| v.guard.held_total()).sum()
            },
            flagged_frames: p.flagged_frames,
            jump_stop_ticks,
            fit: r.fit,
            view: r.view,
        });
    }
    m.task_completed = task.completed_at_s().is_some();
    m.task_time_s = task.completed_at_s().unwrap_or(task.elapsed_s());
    m.protective_stops = sup.protective_stops();
    m.stop_ticks = sup.stop_ticks();
    m.limited_ticks = sup.limited_ticks();
    Ok(ArmRun { metrics: m, samples, decisions, q_samples })
}
