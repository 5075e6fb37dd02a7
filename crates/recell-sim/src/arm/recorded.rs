//! A recorded body-tracker session as the people of an arm run
//! ([`super::run::run_recorded`]): every body of a [`BodyRecording`], placed
//! in the world by `world_from_camera`, time-aligned to the run, looped or
//! trimmed, passed through the implausible-jump rule
//! ([`recell_body::guard::JumpGuard`]) and the bone envelope
//! ([`recell_body::guard::BoneEnvelope`]) before it reaches the arm.
//!
//! - **Time.** The recording's first frame is at the start of the cameras'
//!   warm-up ([`super::run::WARMUP_S`] before the robot starts); frames keep
//!   their spacing, gaps (dropped frames) included; between frames the
//!   people stand as in the last one.
//! - **Fit.** [`RecordingFit::Trim`]: a recording longer than the run is
//!   cut at the run's end; a shorter one plays once and then its frames
//!   stop (the supervisor stops the arm on stale data).
//!   [`RecordingFit::Loop`]: it repeats, one mean frame interval after its
//!   last frame; the guards start afresh on each repeat.
//! - **Who is the operator.** The body whose spine base, averaged over its
//!   frames, is nearest the task's point above the bolt (the workstation).
//!   Every other body is another person, protected the same way while
//!   within the scenario's `others_range_m`.
//! - **View** ([`RecordingView`]). By default the recording is the people's
//!   motion and the scenario's cameras observe it; the jump rule then runs
//!   on each camera's frames and the fusion combines them. With
//!   `RecordingAlone` the recording's own frames are what the arm sees.
//! - **Truth.** The run's distances and contacts are measured against the
//!   recording as it is (unguarded), as of the tick: a glitch the guard held
//!   back still counts as a contact, and is classified as a sensor artefact.

use nalgebra::{Isometry3, Point3};
use recell_body::BodyRecording;
use recell_body::guard::{BoneEnvelope, GuardOutcome, JumpGuard, JumpGuardConfig};
use recell_core::skeleton::{
    BodyProfile, FusedSkeleton, JointId, OperatorCapsules, SkeletonFrame, TrackingState, body_capsules,
};

/// How a recording is fitted to the run's length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordingFit {
    /// Cut at the run's end; a shorter recording plays once, then stops.
    Trim,
    /// Repeated until the run ends.
    Loop,
}

/// What the arm is shown of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordingView {
    /// The recording is the people's motion, and the scenario's skeleton
    /// cameras observe it, each through its own sensor model (pose, rate,
    /// latency, noise, dropout; its occlusion windows for the operator).
    /// Each camera's frames pass the jump rule (one guard per person and
    /// camera), the runtime's fusion combines the cameras, and the bone
    /// envelope acts on the fused capsules. When a trimmed recording ends,
    /// the people are no longer there to be seen: the cameras' frames stop.
    Cameras,
    /// The recording is one tracker's view and the only one: its frames,
    /// after the jump rule and the bone envelope, are what the arm sees,
    /// after camera 0's latency; the scenario's cameras are not used.
    RecordingAlone,
}

/// A recording to replay as the people of an arm run.
#[derive(Debug, Clone)]
pub struct RecordedPeople {
    /// The bodies, in the camera frame.
    pub recording: BodyRecording,
    /// Where the camera was.
    pub world_from_camera: Isometry3<f64>,
    /// Looped or trimmed.
    pub fit: RecordingFit,
    /// The implausible-jump rule.
    pub guard: JumpGuardConfig,
    /// The bone envelope's window, s.
    pub bone_window_s: f64,
    /// Observed by the scenario's cameras, or shown as it is.
    pub view: RecordingView,
}

/// One body in one frame, ready for the run.
#[derive(Debug, Clone, Copy)]
pub(super) struct PreparedBody {
    /// 0 the operator, `k ≥ 1` the `k`-th other recorded person.
    pub slot: usize,
    /// The capsules as recorded (the truth).
    pub raw: OperatorCapsules,
    /// The skeleton as recorded, in the world (time from the first frame).
    pub world: SkeletonFrame,
    /// The capsules after the jump rule and the bone envelope.
    pub guarded: OperatorCapsules,
    /// Whether the jump rule flagged the frame (held or stop).
    pub flagged: bool,
    /// Whether the jump rule asked for a stop.
    pub stop: bool,
}

/// A recording prepared for the run: frames by time from 0.
#[derive(Debug, Clone)]
pub(super) struct Prepared {
    /// (time from the first frame, s; the bodies of that frame).
    pub frames: Vec<(f64, Vec<PreparedBody>)>,
    /// Bodies besides the operator.
    pub others: usize,
    /// Time from one repeat to the next, s.
    pub period_s: f64,
    /// Joint positions held by the jump rule.
    pub held_joints: u64,
    /// Frames the jump rule flagged.
    pub flagged_frames: u64,
}

/// Why a recording cannot be replayed.
fn bad(m: impl Into<String>) -> super::ArmRunError {
    super::ArmRunError::Setup(m.into())
}

impl RecordedPeople {
    /// The frames with each body guarded and turned into capsules; the
    /// operator is the body nearest `workstation_in_world`.
    pub(super) fn prepare(
        &self,
        workstation_in_world: &Point3<f64>,
        profile: &BodyProfile,
        max_others: usize,
    ) -> Result<Prepared, super::ArmRunError> {
        if !(self.bone_window_s.is_finite() && self.bone_window_s >= 0.0) {
            return Err(bad(format!("bone window {} s must be ≥ 0", self.bone_window_s)));
        }
        let bodies = &self.recording.bodies;
        if bodies.is_empty() {
            return Err(bad("the recording holds no body"));
        }
        let ids = self.recording.body_ids();
        // The operator: nearest on average to the workstation.
        let mean_distance = |id: u64| {
            let track = self.recording.track(id);
            let sum: f64 = track
                .iter()
                .map(|b| (self.world_from_camera * b.skeleton.joint(JointId::SpineBase) - workstation_in_world).norm())
                .sum();
            sum / track.len() as f64
        };
        let operator = *ids.iter().min_by(|a, b| mean_distance(**a).total_cmp(&mean_distance(**b))).unwrap_or(&ids[0]);
        let others: Vec<u64> = ids.iter().copied().filter(|id| *id != operator).collect();
        if others.len() > max_others {
            return Err(bad(format!(
                "{} people besides the operator; at most {max_others} are followed",
                others.len()
            )));
        }
        let slot = |id: u64| if id == operator { 0 } else { 1 + others.iter().position(|o| *o == id).unwrap_or(0) };
        let t0 = bodies[0].skeleton.time_s;
        let mut guard = JumpGuard::new(self.guard);
        let mut envelope = BoneEnvelope::new(self.bone_window_s);
        let mut frames: Vec<(f64, Vec<PreparedBody>)> = Vec::new();
        let mut last_index = usize::MAX;
        let mut flagged_frames = 0;
        for b in bodies {
            let t = b.skeleton.time_s - t0;
            if b.frame_index != last_index {
                frames.push((t, Vec::new()));
                last_index = b.frame_index;
            }
            let mut world = b.skeleton.transformed(&self.world_from_camera);
            world.time_s = t;
            let recorded = world;
            let raw = body_capsules(&FusedSkeleton::from_single(&world), profile);
            let outcome = guard.apply(b.body_id, &mut world);
            let mut guarded = body_capsules(&FusedSkeleton::from_single(&world), profile);
            envelope.apply(b.body_id, &mut guarded);
            let flagged = outcome != GuardOutcome::Plausible;
            flagged_frames += u64::from(flagged);
            let tracked = world.states.iter().any(|s| *s != TrackingState::NotTracked);
            if let Some((_, list)) = frames.last_mut()
                && tracked
            {
                list.push(PreparedBody {
                    slot: slot(b.body_id),
                    raw,
                    world: recorded,
                    guarded,
                    flagged,
                    stop: outcome == GuardOutcome::Stop,
                });
            }
        }
        let span = frames.last().map_or(0.0, |f| f.0);
        let mean_interval = if frames.len() > 1 { span / (frames.len() - 1) as f64 } else { 1.0 / 30.0 };
        Ok(Prepared {
            frames,
            others: others.len(),
            period_s: span + mean_interval,
            held_joints: guard.held_total(),
            flagged_frames,
        })
    }
}

/// A read position in a prepared recording (frame index and repeat).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Cursor {
    next: usize,
    repeat: usize,
}

impl Cursor {
    /// Calls `f(time_s, bodies)` for every frame whose run time (the
    /// recording's time plus `start_s`, repeats included) is at most
    /// `until_s`, in order, and moves past them.
    pub(super) fn advance(
        &mut self,
        p: &Prepared,
        fit: RecordingFit,
        start_s: f64,
        until_s: f64,
        mut f: impl FnMut(f64, &[PreparedBody]),
    ) {
        loop {
            if self.next == p.frames.len() {
                if fit == RecordingFit::Trim || p.frames.is_empty() {
                    return;
                }
                self.next = 0;
                self.repeat += 1;
            }
            let (rel, bodies) = &p.frames[self.next];
            let t = start_s + rel + self.repeat as f64 * p.period_s;
            if t > until_s + 1e-9 {
                return;
            }
            f(t, bodies);
            self.next += 1;
        }
    }
}
