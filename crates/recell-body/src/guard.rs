//! Recorded bodies made safe for the arm's distances: implausible joint
//! jumps, and capsules that must not shrink when bone lengths jump.
//!
//! - [`JumpGuard`]: a joint that moves farther between two frames than a
//!   person can (ISO 13855 takes 2.0 m/s for a hand approaching, plus a
//!   sensor tolerance) is implausible. The rule ([`JumpRule`]): hold the
//!   last plausible position for at most one frame (a one-frame glitch
//!   vanishes; a jump that persists is taken in the next frame, so a real
//!   fast move is at most one frame late), or ask the arm to stop.
//! - [`BoneEnvelope`]: Kinect bone lengths change from frame to frame (one
//!   recorded forearm 0.231 ± 0.019 m, from 0.119 to 0.302 m). The envelope
//!   keeps per-body bone statistics, the longest length of each capsule's
//!   bone over the last `window_s`, and lengthens a capsule that is shorter
//!   than that at **both** ends by the whole deficit (which end moved is
//!   not known). So no capsule is shorter than the bone was a moment ago;
//!   a longer one is kept as it is (longer is the safe side).

use std::collections::{HashMap, VecDeque};

use recell_core::skeleton::{JOINT_COUNT, LIMB_COUNT, Limb, OperatorCapsules, SkeletonFrame, TrackingState};

/// What to do with an implausible jump.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JumpRule {
    /// Keep the joint's last plausible position for at most one frame.
    HoldOneFrame,
    /// Report it, so that the arm stops.
    Stop,
}

/// Parameters of the jump guard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JumpGuardConfig {
    /// Fastest plausible joint speed, m/s (ISO 13855's 2.0 m/s hand speed).
    pub max_speed_m_s: f64,
    /// Allowed on top of `max_speed × Δt` for the sensor's own noise, m.
    pub tolerance_m: f64,
    /// The rule.
    pub rule: JumpRule,
}

impl Default for JumpGuardConfig {
    fn default() -> Self {
        Self { max_speed_m_s: 2.0, tolerance_m: 0.03, rule: JumpRule::HoldOneFrame }
    }
}

/// What the guard did with one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GuardOutcome {
    /// Every joint plausible.
    Plausible,
    /// This many joints were held at their last plausible position.
    Held(usize),
    /// An implausible jump under [`JumpRule::Stop`].
    Stop,
}

/// Per-body memory of the last plausible joints.
#[derive(Debug, Clone)]
struct BodyMemory {
    /// Last plausible position of each joint and its time, s.
    joints: [Option<(nalgebra::Point3<f64>, f64)>; JOINT_COUNT],
    /// Whether the joint is being held.
    held: [bool; JOINT_COUNT],
}

/// The jump guard over several bodies, by id.
#[derive(Debug, Clone)]
pub struct JumpGuard {
    config: JumpGuardConfig,
    bodies: HashMap<u64, BodyMemory>,
    held_total: u64,
    stops: u64,
}

impl JumpGuard {
    /// A guard with these parameters.
    pub fn new(config: JumpGuardConfig) -> Self {
        Self { config, bodies: HashMap::new(), held_total: 0, stops: 0 }
    }

    /// Joint positions held so far.
    pub fn held_total(&self) -> u64 {
        self.held_total
    }

    /// Frames that asked for a stop.
    pub fn stops(&self) -> u64 {
        self.stops
    }

    /// Checks one body's frame (camera frame or world, as long as it is
    /// the same for a body) and applies the rule to it in place.
    pub fn apply(&mut self, body_id: u64, frame: &mut SkeletonFrame) -> GuardOutcome {
        let config = self.config;
        let memory = self
            .bodies
            .entry(body_id)
            .or_insert(BodyMemory { joints: [None; JOINT_COUNT], held: [false; JOINT_COUNT] });
        let t = frame.time_s;
        let mut held = 0;
        let mut stop = false;
        for j in 0..JOINT_COUNT {
            if frame.states[j] == TrackingState::NotTracked {
                continue;
            }
            let p = frame.joints[j];
            let implausible = memory.joints[j].is_some_and(|(last, t0)| {
                (p - last).norm() > config.max_speed_m_s * (t - t0).max(0.0) + config.tolerance_m
            });
            match (implausible, config.rule) {
                (true, JumpRule::Stop) => stop = true,
                (true, JumpRule::HoldOneFrame) if !memory.held[j] => {
                    frame.joints[j] = memory.joints[j].map(|(last, _)| last).unwrap_or(p);
                    memory.held[j] = true;
                    held += 1;
                    continue;
                }
                _ => {}
            }
            memory.joints[j] = Some((p, t));
            memory.held[j] = false;
        }
        self.held_total += held as u64;
        if stop {
            self.stops += 1;
            GuardOutcome::Stop
        } else if held > 0 {
            GuardOutcome::Held(held)
        } else {
            GuardOutcome::Plausible
        }
    }
}

/// Per-body bone statistics that keep capsules from shrinking.
#[derive(Debug, Clone)]
pub struct BoneEnvelope {
    window_s: f64,
    bodies: HashMap<u64, [VecDeque<(f64, f64)>; LIMB_COUNT]>,
}

impl BoneEnvelope {
    /// Statistics over the last `window_s` seconds.
    pub fn new(window_s: f64) -> Self {
        Self { window_s, bodies: HashMap::new() }
    }

    /// The longest length of `limb`'s bone for `body_id` within the window,
    /// if any was seen.
    pub fn reference_length(&self, body_id: u64, limb: Limb) -> Option<f64> {
        let k = Limb::ALL.iter().position(|l| *l == limb)?;
        self.bodies.get(&body_id)?[k].iter().map(|&(_, l)| l).reduce(f64::max)
    }

    /// Records the capsules' bone lengths and lengthens the short ones.
    pub fn apply(&mut self, body_id: u64, capsules: &mut OperatorCapsules) {
        let t = capsules.time_s;
        let history = self.bodies.entry(body_id).or_insert_with(|| std::array::from_fn(|_| VecDeque::new()));
        for ((h, c), valid) in history.iter_mut().zip(capsules.capsules.iter_mut()).zip(capsules.valid) {
            if !valid {
                continue;
            }
            let length = (c.b - c.a).norm();
            while h.front().is_some_and(|&(t0, _)| t - t0 > self.window_s || t0 > t) {
                h.pop_front();
            }
            h.push_back((t, length));
            let reference = h.iter().map(|&(_, l)| l).fold(length, f64::max);
            let deficit = reference - length;
            if deficit > 0.0 && length > 1e-9 {
                let along = (c.b - c.a) / length;
                c.a -= along * deficit;
                c.b += along * deficit;
            }
        }
    }
}
