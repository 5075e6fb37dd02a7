//! The safety supervisor: every arm (and base) command passes through it.
//!
//! Per tick it checks, in order: the joint positions and the command are
//! finite; every joint is inside its limits; the operator data is younger
//! than `max_operator_age_s` (default 100 ms); then, per link group, the
//! speed at which the commanded motion brings the group's witness point
//! towards the operator against the largest speed the protective separation
//! distance allows at the group's separation ([`crate::ssm`]). Motion
//! towards the operator is scaled down to the allowed speed, and when even a
//! standing robot would be too close it is stopped (a protective stop).
//! Motion that increases the separation (the repulsive retreat) is never
//! limited, unless `stop_inside_protective` asks for ISO/TS 15066's strict
//! stop inside the protective distance.
//! Every decision, with the terms that led to it, is returned and kept in a
//! fixed-size ring log.

use nalgebra::Vector3;
use recell_core::distance::sphere_capsule;
use recell_core::planar::PlanarTwist;
use recell_core::skeleton::{Limb, OperatorCapsules};
use recell_kin::{Jacobian, point_jacobian};
use serde::{Deserialize, Serialize};

use crate::ssm::{max_robot_speed, protective_separation};
use crate::{ArmCommand, ArmController, ArmError, MAX_GROUPS, MAX_OTHERS, SeparationTerms, SsmParams, StoppingModel};

/// Parameters of the supervisor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorParams {
    /// The separation monitor.
    pub ssm: SsmParams,
    /// Operator data older than this stops the robot, s.
    pub max_operator_age_s: f64,
    /// Approach speeds up to this count as not approaching, m/s.
    pub approach_tolerance_m_s: f64,
    /// Stopping model of the mobile base (for [`SafetySupervisor::check_base`]).
    pub base_stopping: StoppingModel,
    /// Decisions kept in the ring log.
    pub log_capacity: usize,
    /// Stop every motion, the retreat included, while even a standing robot
    /// is inside the protective distance: ISO/TS 15066's protective stop.
    /// When false, motion that increases the separation passes there (the
    /// repulsive retreat of the dissertation's arm experiments).
    pub stop_inside_protective: bool,
}

impl Default for SupervisorParams {
    /// Default SSM terms, 100 ms age limit, 5 mm/s tolerance; the base
    /// brakes after 50 ms at 1 m/s² (model values for a TIAGo-class base).
    fn default() -> Self {
        Self {
            ssm: SsmParams::default(),
            max_operator_age_s: 0.1,
            approach_tolerance_m_s: 0.005,
            base_stopping: StoppingModel { latency_s: 0.05, deceleration_m_s2: 1.0 },
            log_capacity: 4096,
            stop_inside_protective: false,
        }
    }
}

/// What the supervisor did with a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Passed unchanged.
    Pass,
    /// Scaled down to the allowed approach speed.
    Limited,
    /// Replaced by a stop.
    ProtectiveStop,
}

/// Why the supervisor stopped or limited the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// Nothing: the command passed.
    None,
    /// The separation is below the protective distance (or the approach speed was too high).
    Separation,
    /// The operator data is too old (or has no valid time).
    StaleOperator,
    /// A joint position or a command is NaN or infinite.
    NonFinite,
    /// A joint is outside its position limits.
    JointLimit,
}

/// One decision with its terms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Time of the tick, s.
    pub time_s: f64,
    /// Pass, limit or stop.
    pub verdict: Verdict,
    /// Why.
    pub reason: StopReason,
    /// Age of the operator data, s.
    pub operator_age_s: f64,
    /// Smallest robot–operator separation over the groups, m (∞ without operator).
    pub separation_m: f64,
    /// The group (0-based) that decided (the closest one if none limited).
    pub group: usize,
    /// Commanded approach speed of that group towards the operator, m/s.
    pub approach_speed_m_s: f64,
    /// Allowed approach speed at that group's separation, m/s (0 when none).
    pub allowed_speed_m_s: f64,
    /// Factor applied to the command (1 pass, 0 stop).
    pub scale: f64,
    /// The protective separation terms at the group's separation and the
    /// speed after the decision.
    pub terms: SeparationTerms,
}

/// Frames of operator history used to measure the operator's speed.
const HISTORY: usize = 4;

/// Everyone's capsules at one frame: the operator in slot 0, the others after.
#[derive(Debug, Clone, Copy)]
struct People {
    bodies: [OperatorCapsules; 1 + MAX_OTHERS],
    count: usize,
}

/// The supervisor's state.
#[derive(Debug)]
pub struct SafetySupervisor {
    params: SupervisorParams,
    jacobian: Jacobian,
    history: [Option<People>; HISTORY],
    history_next: usize,
    human_speed_m_s: [f64; MAX_GROUPS],
    in_stop: bool,
    protective_stops: usize,
    stop_ticks: usize,
    limited_ticks: usize,
    log: Vec<Decision>,
    log_next: usize,
    log_capacity: usize,
}

impl Clone for SafetySupervisor {
    /// A copy whose decision log has the full capacity allocated (a derived
    /// clone would give the copy an exact-length log that allocates as it
    /// fills).
    fn clone(&self) -> Self {
        let mut log = Vec::with_capacity(self.log_capacity);
        log.extend_from_slice(&self.log);
        Self {
            params: self.params,
            jacobian: self.jacobian,
            history: self.history,
            history_next: self.history_next,
            human_speed_m_s: self.human_speed_m_s,
            in_stop: self.in_stop,
            protective_stops: self.protective_stops,
            stop_ticks: self.stop_ticks,
            limited_ticks: self.limited_ticks,
            log,
            log_next: self.log_next,
            log_capacity: self.log_capacity,
        }
    }
}

impl SupervisorParams {
    /// Checks every term against its range, and the log's size.
    pub fn validate(&self) -> Result<(), ArmError> {
        use recell_core::limits::{self, Range};
        self.ssm.validate()?;
        let check = |what: &str, r: Range, v: f64| {
            r.check(what, v).map(|_| ()).map_err(|e| ArmError::Config(format!("supervisor {e}")))
        };
        check("max_operator_age_s", Range::closed(0.0, 60.0, "s"), self.max_operator_age_s)?;
        check("approach_tolerance_m_s", limits::SPEED_OR_ZERO_M_S, self.approach_tolerance_m_s)?;
        check("base stopping latency_s", Range::closed(0.0, 60.0, "s"), self.base_stopping.latency_s)?;
        check("base stopping deceleration_m_s2", limits::ACCEL_M_S2, self.base_stopping.deceleration_m_s2)?;
        limits::check_count("log_capacity", self.log_capacity as u64, 1, 1_000_000, None)
            .map_err(|e| ArmError::Config(format!("supervisor {e}")))?;
        Ok(())
    }
}

impl SafetySupervisor {
    /// A supervisor with its log allocated.
    pub fn new(params: SupervisorParams) -> Result<Self, ArmError> {
        params.validate()?;
        Ok(Self {
            params,
            jacobian: Jacobian::zeros(),
            history: [None; HISTORY],
            history_next: 0,
            human_speed_m_s: [0.0; MAX_GROUPS],
            in_stop: false,
            protective_stops: 0,
            stop_ticks: 0,
            limited_ticks: 0,
            log: Vec::with_capacity(params.log_capacity.max(1)),
            log_next: 0,
            log_capacity: params.log_capacity.max(1),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &SupervisorParams {
        &self.params
    }

    /// Number of protective stops (entries into the stopped state).
    pub fn protective_stops(&self) -> usize {
        self.protective_stops
    }

    /// Ticks spent stopped.
    pub fn stop_ticks(&self) -> usize {
        self.stop_ticks
    }

    /// Ticks with a limited command.
    pub fn limited_ticks(&self) -> usize {
        self.limited_ticks
    }

    /// Whether the last decision was a protective stop (the next stop
    /// decision continues it rather than counting a new one).
    pub fn in_protective_stop(&self) -> bool {
        self.in_stop
    }

    /// The operator's measured speed towards each group, m/s.
    pub fn measured_human_speed_m_s(&self) -> &[f64] {
        &self.human_speed_m_s
    }

    /// The most recent decisions (up to the log capacity), oldest first.
    pub fn decisions(&self) -> impl Iterator<Item = &Decision> + '_ {
        let split = if self.log.len() < self.log_capacity { 0 } else { self.log_next };
        self.log[split..].iter().chain(self.log[..split].iter())
    }

    fn record(&mut self, d: Decision) -> Decision {
        match d.verdict {
            Verdict::ProtectiveStop => {
                if !self.in_stop {
                    self.protective_stops += 1;
                }
                self.in_stop = true;
                self.stop_ticks += 1;
            }
            Verdict::Limited => {
                self.in_stop = false;
                self.limited_ticks += 1;
            }
            Verdict::Pass => self.in_stop = false,
        }
        if self.log.len() < self.log_capacity {
            self.log.push(d);
        } else {
            self.log[self.log_next] = d;
        }
        self.log_next = (self.log_next + 1) % self.log_capacity;
        d
    }

    fn stop(&mut self, time_s: f64, reason: StopReason, age: f64, separation_m: f64, cmd: &mut ArmCommand) -> Decision {
        cmd.qdot = [0.0; recell_kin::MAX_DOF];
        self.record(Decision {
            time_s,
            verdict: Verdict::ProtectiveStop,
            reason,
            operator_age_s: age,
            separation_m,
            group: 0,
            approach_speed_m_s: 0.0,
            allowed_speed_m_s: 0.0,
            scale: 0.0,
            terms: SeparationTerms::default(),
        })
    }

    /// Updates the people's speed per group when a new skeleton arrives:
    /// the rate at which the person closest to each group closed in on the
    /// group's closest sphere over the last few frames (the sphere held
    /// where it is now, so only the person's motion counts). A person is
    /// followed by slot.
    fn measure(&mut self, ctl: &ArmController, operator: &OperatorCapsules, others: &[OperatorCapsules]) {
        let newest = (self.history_next + HISTORY - 1) % HISTORY;
        if self.history[newest].is_some_and(|h| h.bodies[0].time_s == operator.time_s) {
            return;
        }
        let oldest = self.history[self.history_next];
        if let Some(old) = oldest {
            let dt = operator.time_s - old.bodies[0].time_s;
            for (g, m) in ctl.operator_minima().iter().enumerate() {
                self.human_speed_m_s[g] = 0.0;
                if !m.valid || dt.is_nan() || dt <= 0.0 || m.body >= old.count {
                    continue;
                }
                let before = &old.bodies[m.body];
                if !before.valid[m.obstacle] {
                    continue;
                }
                let sphere = &ctl.spheres_world()[m.sphere];
                if let Ok(before) = sphere_capsule(sphere, &before.capsules[m.obstacle]) {
                    self.human_speed_m_s[g] = ((before.distance - m.distance_m) / dt).max(0.0);
                }
            }
        }
        let mut now = People { bodies: [*operator; 1 + MAX_OTHERS], count: 1 + others.len().min(MAX_OTHERS) };
        for (slot, other) in now.bodies[1..].iter_mut().zip(others) {
            *slot = *other;
        }
        self.history[self.history_next] = Some(now);
        self.history_next = (self.history_next + 1) % HISTORY;
    }

    /// Checks and, if needed, changes an arm command. `ctl` must have run
    /// its tick at joint positions `q` (its distances are used), `operator`
    /// is what the controller saw, `now_s` the tick's time. Allocation-free.
    pub fn check_arm(
        &mut self,
        ctl: &ArmController,
        operator: &OperatorCapsules,
        now_s: f64,
        q: &[f64],
        cmd: &mut ArmCommand,
    ) -> Decision {
        self.check_arm_people(ctl, operator, &[], now_s, q, cmd)
    }

    /// [`check_arm`](Self::check_arm) with the other people the controller
    /// saw (`ArmInput::others`, in the same slots).
    pub fn check_arm_people(
        &mut self,
        ctl: &ArmController,
        operator: &OperatorCapsules,
        others: &[OperatorCapsules],
        now_s: f64,
        q: &[f64],
        cmd: &mut ArmCommand,
    ) -> Decision {
        let age = now_s - operator.time_s;
        let minima = ctl.operator_minima();
        let separation = crate::distances::overall(minima).distance_m;
        let dof = cmd.dof;
        if !q.iter().chain(cmd.qdot[..dof].iter()).all(|v| v.is_finite()) || !now_s.is_finite() {
            return self.stop(now_s, StopReason::NonFinite, age, separation, cmd);
        }
        if ctl.chain().check_q(q, true).is_err() {
            return self.stop(now_s, StopReason::JointLimit, age, separation, cmd);
        }
        let fresh = age <= self.params.max_operator_age_s && age >= -1e-9;
        if !fresh {
            return self.stop(now_s, StopReason::StaleOperator, age, separation, cmd);
        }
        self.measure(ctl, operator, others);

        let base_from_world = ctl.world_from_base().inverse();
        let world_from_base_rot = ctl.world_from_base().rotation;
        let mut scale: f64 = 1.0;
        let mut decide = (0usize, 0.0f64, 0.0f64, 0.0f64); // group, approach, allowed, v_h
        let mut closest = f64::INFINITY;
        for (g, m) in minima.iter().enumerate() {
            if !m.valid {
                continue;
            }
            let link = ctl.sphere_model().spheres()[m.sphere].link;
            // The controller's Jacobian at the same point when its step
            // worked it out this tick (the same numbers).
            let jacobian = match ctl.witness_jacobian(g) {
                Some(j) => j,
                None => {
                    let witness = base_from_world * m.point_on_robot;
                    if point_jacobian(ctl.chain(), ctl.data(), link, &witness, &mut self.jacobian).is_err() {
                        return self.stop(now_s, StopReason::NonFinite, age, separation, cmd);
                    }
                    &self.jacobian
                }
            };
            let mut v_base = Vector3::zeros();
            for c in 0..dof {
                v_base += jacobian.fixed_view::<3, 1>(0, c) * cmd.qdot[c];
            }
            let approach = (world_from_base_rot * v_base).dot(&m.normal);
            let is_arm = Limb::ALL[m.obstacle.min(Limb::ALL.len() - 1)].is_arm();
            let v_h = self.params.ssm.human_speed_m_s(self.human_speed_m_s[g], is_arm);
            let allowed = max_robot_speed(&self.params.ssm, v_h, m.distance_m);
            if m.distance_m < closest && scale >= 1.0 {
                closest = m.distance_m;
                decide = (g, approach, allowed.unwrap_or(0.0), v_h);
            }
            if allowed.is_none() && self.params.stop_inside_protective {
                scale = 0.0;
                decide = (g, approach, 0.0, v_h);
            } else if approach > self.params.approach_tolerance_m_s {
                let s = match allowed {
                    Some(a) => (a / approach).min(1.0),
                    None => 0.0,
                };
                if s < scale {
                    scale = s;
                    decide = (g, approach, allowed.unwrap_or(0.0), v_h);
                }
            }
        }
        let (group, approach, allowed, v_h) = decide;
        let verdict = if scale <= 0.0 {
            Verdict::ProtectiveStop
        } else if scale < 1.0 {
            Verdict::Limited
        } else {
            Verdict::Pass
        };
        for v in cmd.qdot[..dof].iter_mut() {
            *v *= scale.max(0.0);
        }
        let reason = if verdict == Verdict::Pass { StopReason::None } else { StopReason::Separation };
        let mut terms = protective_separation(&self.params.ssm, v_h, approach * scale.max(0.0));
        if !minima.iter().any(|m| m.valid) {
            terms = SeparationTerms::default();
        }
        self.record(Decision {
            time_s: now_s,
            verdict,
            reason,
            operator_age_s: age,
            separation_m: separation,
            group,
            approach_speed_m_s: approach,
            allowed_speed_m_s: allowed,
            scale: scale.max(0.0),
            terms,
        })
    }

    /// Checks a base command: `separation_m` from the base's footprint to
    /// the operator, `closing_speed_m_s` the commanded speed of the base
    /// towards the operator, `measured_human_speed_m_s` the operator's speed
    /// towards the base (ignored under the ISO 13855 model), `operator_time_s`
    /// the time of the operator data. Scales both v and ω by the same factor.
    #[allow(clippy::too_many_arguments)]
    pub fn check_base(
        &mut self,
        now_s: f64,
        operator_time_s: f64,
        separation_m: f64,
        closing_speed_m_s: f64,
        measured_human_speed_m_s: f64,
        operator_is_arm: bool,
        cmd: &mut PlanarTwist,
    ) -> Decision {
        let age = now_s - operator_time_s;
        let mut ssm = self.params.ssm;
        ssm.stopping = self.params.base_stopping;
        let stop = |cmd: &mut PlanarTwist| *cmd = PlanarTwist::default();
        let finite = [now_s, separation_m, closing_speed_m_s, cmd.v_m_s, cmd.omega_rad_s].iter().all(|v| !v.is_nan());
        let (verdict, reason, scale, allowed, v_h) = if !finite {
            (Verdict::ProtectiveStop, StopReason::NonFinite, 0.0, 0.0, 0.0)
        } else if !(age >= -1e-9 && age <= self.params.max_operator_age_s) {
            (Verdict::ProtectiveStop, StopReason::StaleOperator, 0.0, 0.0, 0.0)
        } else {
            let v_h = ssm.human_speed_m_s(measured_human_speed_m_s, operator_is_arm);
            let allowed = max_robot_speed(&ssm, v_h, separation_m);
            if allowed.is_none() && self.params.stop_inside_protective {
                (Verdict::ProtectiveStop, StopReason::Separation, 0.0, 0.0, v_h)
            } else if closing_speed_m_s <= self.params.approach_tolerance_m_s {
                (Verdict::Pass, StopReason::None, 1.0, allowed.unwrap_or(0.0), v_h)
            } else {
                match allowed {
                    None => (Verdict::ProtectiveStop, StopReason::Separation, 0.0, 0.0, v_h),
                    Some(a) if a < closing_speed_m_s => {
                        (Verdict::Limited, StopReason::Separation, a / closing_speed_m_s, a, v_h)
                    }
                    Some(a) => (Verdict::Pass, StopReason::None, 1.0, a, v_h),
                }
            }
        };
        if scale <= 0.0 {
            stop(cmd);
        } else {
            cmd.v_m_s *= scale;
            cmd.omega_rad_s *= scale;
        }
        let terms = protective_separation(&ssm, v_h, closing_speed_m_s.max(0.0) * scale);
        self.record(Decision {
            time_s: now_s,
            verdict,
            reason,
            operator_age_s: age,
            separation_m,
            group: 0,
            approach_speed_m_s: closing_speed_m_s,
            allowed_speed_m_s: allowed,
            scale,
            terms,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ArmInput, ControllerParams, SphereModel};
    use nalgebra::{Isometry3, Point3, Vector6};
    use recell_core::shapes::Capsule;
    use recell_kin::{Robot, fr3};

    fn setup() -> (ArmController, SafetySupervisor, Vec<f64>) {
        let chain = fr3().lock(7, 0.0).unwrap();
        let spheres = SphereModel::fr3_default(&fr3()).unwrap();
        let ctl = ArmController::new(chain, spheres, ControllerParams::default(), Isometry3::identity(), None).unwrap();
        (ctl, SafetySupervisor::new(SupervisorParams::default()).unwrap(), Robot::Fr3.home()[..6].to_vec())
    }

    fn forearm_at(x: f64, z: f64, time_s: f64) -> OperatorCapsules {
        let mut ops = OperatorCapsules::none(time_s);
        ops.capsules[3] = Capsule::new(Point3::new(x, -0.4, z), Point3::new(x, 0.4, z), 0.05);
        ops.valid[3] = true;
        ops
    }

    /// Runs one controller tick towards a target 0.3 m in +x and checks it.
    fn tick(
        ctl: &mut ArmController,
        sup: &mut SafetySupervisor,
        q: &[f64],
        ops: &OperatorCapsules,
        now: f64,
    ) -> (ArmCommand, Decision) {
        ctl.sense(q, ops).unwrap();
        let mut target = ctl.data().base_from_tcp();
        target.translation.vector.x += 0.3;
        let input =
            ArmInput { q, target_in_base: target, feedforward_in_base: Vector6::zeros(), operator: ops, others: &[] };
        let mut cmd = ctl.step(&input, 1e-3).unwrap();
        let d = sup.check_arm(ctl, ops, now, q, &mut cmd);
        (cmd, d)
    }

    #[test]
    fn stale_nan_and_joint_limits_stop() {
        let (mut ctl, mut sup, q) = setup();
        let ops = forearm_at(1.5, 0.45, 0.0);
        let (cmd, d) = tick(&mut ctl, &mut sup, &q, &ops, 0.05);
        assert_eq!(d.verdict, Verdict::Pass);
        assert!(cmd.qdot().iter().any(|v| v.abs() > 1e-3));
        let (cmd, d) = tick(&mut ctl, &mut sup, &q, &ops, 0.1001);
        assert_eq!((d.verdict, d.reason), (Verdict::ProtectiveStop, StopReason::StaleOperator));
        assert!(cmd.qdot().iter().all(|v| *v == 0.0));
        assert_eq!(sup.protective_stops(), 1);
        // Staying stale is the same stop, not a new one.
        tick(&mut ctl, &mut sup, &q, &ops, 0.2);
        assert_eq!(sup.protective_stops(), 1);
        // Joint outside its limit (q4 of the FR3 must stay below −0.1518).
        let mut bad = q.clone();
        bad[3] = 0.0;
        let ops = forearm_at(1.5, 0.45, 0.2);
        ctl.sense(&bad, &ops).unwrap();
        let mut cmd = ArmCommand::zero(6);
        cmd.qdot[0] = 0.1;
        let d = sup.check_arm(&ctl, &ops, 0.2, &bad, &mut cmd);
        assert_eq!(d.reason, StopReason::JointLimit);
        assert_eq!(cmd.qdot[0], 0.0);
        // NaN in the command.
        ctl.sense(&q, &ops).unwrap();
        let mut cmd = ArmCommand::zero(6);
        cmd.qdot[2] = f64::NAN;
        let d = sup.check_arm(&ctl, &ops, 0.2, &q, &mut cmd);
        assert_eq!(d.reason, StopReason::NonFinite);
        assert!(cmd.qdot().iter().all(|v| *v == 0.0));
        assert!(sup.decisions().count() >= 5);
    }

    /// Deciding with the Jacobians the controller's step kept gives the
    /// decisions and commands of working them out afresh, tick by tick as
    /// a forearm closes in on the hand.
    #[test]
    fn the_controllers_jacobians_decide_as_fresh_ones() {
        let (mut ctl, mut kept, mut q) = setup();
        let mut fresh = SafetySupervisor::new(SupervisorParams::default()).unwrap();
        ctl.sense(&q, &OperatorCapsules::none(0.0)).unwrap();
        let hand = ctl.spheres_world()[14].center;
        let mut target = ctl.data().base_from_tcp();
        target.translation.vector.x += 0.3;
        let mut not_passed = 0;
        for i in 0..60 {
            let t = i as f64 * 0.01;
            let ops = forearm_at(hand.x + 0.45 - 0.005 * i as f64, hand.z, t);
            ctl.sense(&q, &ops).unwrap();
            let input = ArmInput {
                q: &q,
                target_in_base: target,
                feedforward_in_base: Vector6::zeros(),
                operator: &ops,
                others: &[],
            };
            let mut cmd = ctl.step(&input, 0.01).unwrap();
            // The task part alone: it pushes the hand towards the forearm.
            cmd.qdot = cmd.task_qdot;
            assert!(ctl.witness_jacobian(5).is_some());
            let mut with_kept = cmd;
            let d_kept = kept.check_arm(&ctl, &ops, t, &q, &mut with_kept);
            ctl.sense(&q, &ops).unwrap();
            let mut with_fresh = cmd;
            let d_fresh = fresh.check_arm(&ctl, &ops, t, &q, &mut with_fresh);
            assert_eq!(d_kept, d_fresh, "tick {i}");
            assert_eq!(with_kept, with_fresh, "tick {i}");
            not_passed += usize::from(d_kept.verdict != Verdict::Pass);
            for (qi, v) in q.iter_mut().zip(with_kept.qdot()) {
                *qi += v * 0.01;
            }
        }
        assert!(not_passed > 0, "the forearm came close enough to matter");
    }

    #[test]
    fn approach_is_limited_near_the_operator_and_retreat_is_allowed() {
        let (mut ctl, mut sup, q) = setup();
        ctl.sense(&q, &OperatorCapsules::none(0.0)).unwrap();
        let hand = ctl.spheres_world()[14].center;
        let near = forearm_at(hand.x + 0.12 + 0.05 + 0.06, hand.z, 0.0);
        let (cmd, _) = tick(&mut ctl, &mut sup, &q, &near, 0.0);
        // The task part alone pushes the hand towards the forearm (+x).
        let mut approach = cmd;
        approach.qdot = cmd.task_qdot;
        let d = sup.check_arm(&ctl, &near, 0.0, &q, &mut approach);
        assert!(d.separation_m > 0.0 && d.separation_m < 0.07, "{}", d.separation_m);
        assert_eq!(d.verdict, Verdict::Limited, "{d:?}");
        assert!(d.approach_speed_m_s > d.allowed_speed_m_s);
        assert!(d.approach_speed_m_s * d.scale <= d.allowed_speed_m_s + 1e-9);
        // At 6 cm with a still operator: v²/(2a) + v (T_r + T_l) + Z_d + Z_r = 0.06.
        let a = 6.5;
        let v = d.allowed_speed_m_s;
        assert!((v * v / (2.0 * a) + v * 0.12 + 0.0341 - d.terms.protective_m.min(d.separation_m)).abs() < 1e-3);
        // The reverse motion (away from the forearm) passes untouched.
        let mut retreat = approach;
        retreat.qdot = cmd.task_qdot.map(|v| -v);
        let expected = retreat.qdot;
        let d = sup.check_arm(&ctl, &near, 0.001, &q, &mut retreat);
        assert_eq!(d.verdict, Verdict::Pass, "{d:?}");
        assert_eq!(retreat.qdot, expected);
        // Touching distance with a standing robot too close: approach stops, retreat passes.
        let touching = forearm_at(hand.x + 0.12 + 0.05 + 0.01, hand.z, 0.002);
        ctl.sense(&q, &touching).unwrap();
        let mut push = approach;
        push.qdot = cmd.task_qdot;
        let d = sup.check_arm(&ctl, &touching, 0.002, &q, &mut push);
        assert_eq!((d.verdict, d.reason), (Verdict::ProtectiveStop, StopReason::Separation));
        assert!(push.qdot().iter().all(|v| *v == 0.0));
        let mut back = approach;
        back.qdot = cmd.task_qdot.map(|v| -v);
        assert_eq!(sup.check_arm(&ctl, &touching, 0.003, &q, &mut back).verdict, Verdict::Pass);
        // Far from the operator everything passes.
        let far = forearm_at(hand.x + 1.5, hand.z, 0.004);
        let (_, d) = tick(&mut ctl, &mut sup, &q, &far, 0.004);
        assert_eq!(d.verdict, Verdict::Pass);
        assert!(d.terms.protective_m > 0.0);
    }

    #[test]
    fn base_commands_are_supervised() {
        let mut sup = SafetySupervisor::new(SupervisorParams::default()).unwrap();
        let mut cmd = PlanarTwist { v_m_s: 0.3, omega_rad_s: 0.2 };
        let d = sup.check_base(1.0, 0.95, 3.0, 0.3, 0.0, false, &mut cmd);
        assert_eq!(d.verdict, Verdict::Pass);
        assert_eq!(cmd.v_m_s, 0.3);
        let d = sup.check_base(1.0, 0.95, 0.3, 0.3, 0.5, false, &mut cmd);
        assert_ne!(d.verdict, Verdict::Pass);
        assert!(cmd.v_m_s < 0.3);
        let mut cmd = PlanarTwist { v_m_s: 0.3, omega_rad_s: 0.2 };
        let d = sup.check_base(1.0, 0.5, 3.0, 0.3, 0.0, false, &mut cmd);
        assert_eq!(d.reason, StopReason::StaleOperator);
        assert_eq!(cmd, PlanarTwist::default());
        // Moving away is allowed even when close.
        let mut cmd = PlanarTwist { v_m_s: -0.2, omega_rad_s: 0.0 };
        let d = sup.check_base(2.0, 1.99, 0.05, -0.2, 1.0, true, &mut cmd);
        assert_eq!(d.verdict, Verdict::Pass);
        assert_eq!(cmd.v_m_s, -0.2);
    }

    #[test]
    fn the_strict_stop_freezes_the_retreat_inside_the_protective_distance_only() {
        let strict = SupervisorParams { stop_inside_protective: true, ..SupervisorParams::default() };
        let (mut ctl, _, q) = setup();
        let mut sup = SafetySupervisor::new(strict).unwrap();
        ctl.sense(&q, &OperatorCapsules::none(0.0)).unwrap();
        let hand = ctl.spheres_world()[14].center;
        // 1 cm from the hand sphere: inside S_p even for a standing robot.
        let touching = forearm_at(hand.x + 0.12 + 0.05 + 0.01, hand.z, 0.0);
        let (cmd, _) = tick(&mut ctl, &mut sup, &q, &touching, 0.0);
        let mut back = cmd;
        back.qdot = cmd.task_qdot.map(|v| -v);
        let d = sup.check_arm(&ctl, &touching, 0.001, &q, &mut back);
        assert_eq!((d.verdict, d.reason), (Verdict::ProtectiveStop, StopReason::Separation), "{d:?}");
        assert!(back.qdot().iter().all(|v| *v == 0.0));
        // Outside S_p the same retreat passes untouched.
        let far = forearm_at(hand.x + 1.5, hand.z, 0.002);
        let (cmd, _) = tick(&mut ctl, &mut sup, &q, &far, 0.002);
        let mut back = cmd;
        back.qdot = cmd.task_qdot.map(|v| -v);
        let expected = back.qdot;
        assert_eq!(sup.check_arm(&ctl, &far, 0.003, &q, &mut back).verdict, Verdict::Pass);
        assert_eq!(back.qdot, expected);
        // The base: a retreat 5 cm from the operator stops, one 3 m away passes.
        let mut cmd = PlanarTwist { v_m_s: -0.2, omega_rad_s: 0.0 };
        let d = sup.check_base(2.0, 1.99, 0.05, -0.2, 1.0, true, &mut cmd);
        assert_eq!((d.verdict, d.reason), (Verdict::ProtectiveStop, StopReason::Separation));
        assert_eq!(cmd, PlanarTwist::default());
        let mut cmd = PlanarTwist { v_m_s: -0.2, omega_rad_s: 0.0 };
        assert_eq!(sup.check_base(2.0, 1.99, 3.0, -0.2, 1.0, true, &mut cmd).verdict, Verdict::Pass);
        assert_eq!(cmd.v_m_s, -0.2);
    }
}
