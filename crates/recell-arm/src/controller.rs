//! The arm's control law (section 5.2):
//!
//! ```text
//! q̇ = J⁺(q) (χ̇_d + K e)  +  Σ_i J_{L_i}⁺ [v_rep,L_i; 0]          (5.5, 5.13–5.15)
//! v_rep,L_i = v_rep,max / (1 + exp((2‖d_{L_i}‖/ρ − 1) α)) · d̂_{L_i}   (5.11–5.12)
//! ```
//!
//! Eq. 5.12 is used as docs/errata.md ("Repulsive speed of the arm") reads it.
//!
//! `J` is the TCP Jacobian of the reduced (6-dof) chain, `e` the pose error
//! with the orientation on SO(3), `J_{L_i}` the partial Jacobian at group
//! i's witness point (columns of the joints after the group's link are zero),
//! `⁺` a damped pseudo-inverse. Beyond the dissertation: the correction `K e`
//! is saturated (so that the repulsion, bounded by `v_rep,max`, can always
//! win against a large tracking error), and the sum is scaled to the joint
//! velocity limits and clipped so that no joint crosses its position limits
//! in the next step.

use nalgebra::{Isometry3, Point3, Vector3, Vector6};
use recell_core::distance_box::OrientedBox;
use recell_core::shapes::Sphere;
use recell_core::skeleton::OperatorCapsules;
use recell_kin::ik::{pose_error, scale_to_velocity_limits};
use recell_kin::{
    Chain, ChainData, DampingSchedule, Jacobian, MAX_DOF, dls_solve, dls_solve_constant, forward_kinematics,
    point_jacobian, tcp_jacobian,
};
use serde::{Deserialize, Serialize};

use crate::distances::{box_minima, people_minima};
use crate::{ArmError, GroupMinimum, MAX_GROUPS, RepulsionParams, SphereModel};

/// Parameters of the control law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// Gain K on the position error, 1/s.
    pub gain_position_1_s: f64,
    /// Gain K on the orientation error, 1/s.
    pub gain_orientation_1_s: f64,
    /// Largest linear correction |K e_p|, m/s.
    pub max_correction_m_s: f64,
    /// Largest angular correction |K e_o|, rad/s.
    pub max_correction_rad_s: f64,
    /// The repulsive sigmoid.
    pub repulsion: RepulsionParams,
    /// Damping of the TCP pseudo-inverse.
    pub task_damping: DampingSchedule,
    /// Damping of the partial-Jacobian pseudo-inverses (they are rank
    /// deficient for the first links, so a constant λ is used).
    pub repulsion_damping: DampingSchedule,
    /// `true`: the repulsive twist is `[v_rep; 0]` as in eq. 5.13 (asks the
    /// link not to rotate); `false`: only the linear rows of the partial
    /// Jacobian are used.
    pub repulsion_zero_angular: bool,
    /// Joints stay this far inside their position limits, rad.
    pub joint_limit_margin_rad: f64,
}

impl ControllerParams {
    /// Checks every gain, limit and damping factor against its range.
    pub fn validate(&self) -> Result<(), ArmError> {
        use recell_core::limits::{self, Range};
        self.repulsion.validate()?;
        let check = |what: &str, r: Range, v: f64| {
            r.check(what, v).map(|_| ()).map_err(|e| ArmError::Config(format!("controller {e}")))
        };
        check("gain_position_1_s", limits::GAIN_OR_ZERO, self.gain_position_1_s)?;
        check("gain_orientation_1_s", limits::GAIN_OR_ZERO, self.gain_orientation_1_s)?;
        check("max_correction_m_s", limits::SPEED_OR_ZERO_M_S, self.max_correction_m_s)?;
        check("max_correction_rad_s", Range::closed(0.0, 100.0, "rad/s"), self.max_correction_rad_s)?;
        check("joint_limit_margin_rad", Range::closed(0.0, std::f64::consts::PI, "rad"), self.joint_limit_margin_rad)?;
        for (name, d) in [("task_damping", self.task_damping), ("repulsion_damping", self.repulsion_damping)] {
            match d {
                DampingSchedule::Constant { lambda } => check(&format!("{name}.lambda"), limits::GAIN_OR_ZERO, lambda)?,
                DampingSchedule::Manipulability { threshold, lambda_max } => {
                    check(&format!("{name}.threshold"), limits::GAIN_OR_ZERO, threshold)?;
                    check(&format!("{name}.lambda_max"), limits::GAIN_OR_ZERO, lambda_max)?;
                }
            }
        }
        Ok(())
    }
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            gain_position_1_s: 5.0,
            gain_orientation_1_s: 5.0,
            max_correction_m_s: 0.25,
            max_correction_rad_s: 1.0,
            repulsion: RepulsionParams::default(),
            task_damping: DampingSchedule::default(),
            repulsion_damping: DampingSchedule::Constant { lambda: 0.05 },
            repulsion_zero_angular: true,
            joint_limit_margin_rad: 0.02,
        }
    }
}

/// One tick's input.
#[derive(Debug, Clone, Copy)]
pub struct ArmInput<'a> {
    /// Free-joint positions, rad.
    pub q: &'a [f64],
    /// Desired TCP pose in the robot's base frame.
    pub target_in_base: Isometry3<f64>,
    /// Desired TCP twist `[v; ω]` in the base frame (the trajectory's feedforward).
    pub feedforward_in_base: Vector6<f64>,
    /// The operator (world frame).
    pub operator: &'a OperatorCapsules,
    /// Every other person near the cell (world frame), at most
    /// [`MAX_OTHERS`](crate::MAX_OTHERS), each in the same slot from tick
    /// to tick: they enter the distances, the repulsion and the supervisor
    /// like the operator.
    pub others: &'a [OperatorCapsules],
}

/// One tick's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmCommand {
    /// Joint velocities (first `dof` entries), rad/s.
    pub qdot: [f64; MAX_DOF],
    /// Number of free joints.
    pub dof: usize,
    /// The task part alone, `J⁺(χ̇_d + K e)`, rad/s.
    pub task_qdot: [f64; MAX_DOF],
    /// TCP pose error `[e_p; e_o]` in the base frame.
    pub pose_error: Vector6<f64>,
    /// Repulsive speed per group, m/s (0 without an operator).
    pub repulsion_m_s: [f64; MAX_GROUPS],
    /// Largest `v_rep / v_rep,max` over the groups.
    pub max_repulsion_ratio: f64,
    /// Whether a joint velocity or position limit changed the command.
    pub limited: bool,
}

impl ArmCommand {
    /// The joint velocities of the free joints.
    pub fn qdot(&self) -> &[f64] {
        &self.qdot[..self.dof]
    }

    /// A zero command.
    pub fn zero(dof: usize) -> Self {
        Self {
            qdot: [0.0; MAX_DOF],
            dof,
            task_qdot: [0.0; MAX_DOF],
            pose_error: Vector6::zeros(),
            repulsion_m_s: [0.0; MAX_GROUPS],
            max_repulsion_ratio: 0.0,
            limited: false,
        }
    }
}

/// The arm controller: model (chain, spheres, parameters, placement) and the
/// buffers of one tick.
#[derive(Debug, Clone)]
pub struct ArmController {
    chain: Chain,
    spheres: SphereModel,
    params: ControllerParams,
    world_from_base: Isometry3<f64>,
    table: Option<OrientedBox>,
    data: ChainData,
    /// The free joints `data` was computed at (valid where `fk_ready`).
    fk_q: [f64; MAX_DOF],
    fk_ready: bool,
    jacobian: Jacobian,
    /// Per group, the point Jacobian at its witness point from the last
    /// step (valid where `witness_ready`), for the supervisor to reuse.
    witness_jacobians: [Jacobian; MAX_GROUPS],
    witness_ready: [bool; MAX_GROUPS],
    placed: Vec<Sphere>,
    operator_min: [GroupMinimum; MAX_GROUPS],
    table_min: [GroupMinimum; MAX_GROUPS],
    scratch: [f64; MAX_DOF],
}

impl ArmController {
    /// A controller for `chain` (already reduced, e.g. `fr3().lock(7, 0.0)`)
    /// with its sphere model, placed at `world_from_base`, with an optional
    /// table box (its distances are reported, not repelled from: the task
    /// works on the table).
    pub fn new(
        chain: Chain,
        spheres: SphereModel,
        params: ControllerParams,
        world_from_base: Isometry3<f64>,
        table: Option<OrientedBox>,
    ) -> Result<Self, ArmError> {
        params.validate()?;
        if spheres.robot != chain.name {
            return Err(ArmError::Config(format!("spheres for '{}' on chain '{}'", spheres.robot, chain.name)));
        }
        let data = ChainData::new(&chain);
        let placed = vec![Sphere::new(Point3::origin(), 0.0); spheres.spheres().len()];
        Ok(Self {
            chain,
            spheres,
            params,
            world_from_base,
            table,
            data,
            fk_q: [0.0; MAX_DOF],
            fk_ready: false,
            jacobian: Jacobian::zeros(),
            witness_jacobians: [Jacobian::zeros(); MAX_GROUPS],
            witness_ready: [false; MAX_GROUPS],
            placed,
            operator_min: [GroupMinimum::NONE; MAX_GROUPS],
            table_min: [GroupMinimum::NONE; MAX_GROUPS],
            scratch: [0.0; MAX_DOF],
        })
    }

    /// The (reduced) chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The sphere model.
    pub fn sphere_model(&self) -> &SphereModel {
        &self.spheres
    }

    /// The parameters.
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// Where the robot's base is.
    pub fn world_from_base(&self) -> &Isometry3<f64> {
        &self.world_from_base
    }

    /// FK results of the last tick.
    pub fn data(&self) -> &ChainData {
        &self.data
    }

    /// The spheres in the world after the last tick.
    pub fn spheres_world(&self) -> &[Sphere] {
        &self.placed
    }

    /// Per group, the minimum distance to the operator after the last tick.
    pub fn operator_minima(&self) -> &[GroupMinimum] {
        &self.operator_min[..self.spheres.group_count()]
    }

    /// Per group, the minimum distance to the table after the last tick.
    pub fn table_minima(&self) -> &[GroupMinimum] {
        &self.table_min[..self.spheres.group_count()]
    }

    /// The FK results of the last tick when they were computed at exactly
    /// (bit for bit) the free joints `q`, for a caller that needs FK of the
    /// same chain at the same joints this tick; `None` otherwise.
    pub fn kinematics_at(&self, q: &[f64]) -> Option<&ChainData> {
        let same = self.fk_ready
            && q.len() == self.chain.dof()
            && q.iter().zip(&self.fk_q).all(|(a, b)| a.to_bits() == b.to_bits());
        same.then_some(&self.data)
    }

    /// The point Jacobian (base frame, [`point_jacobian`]) at group `g`'s
    /// witness point on the robot, as the last [`step`](Self::step)
    /// computed it for the group's repulsion; `None` when the group had no
    /// minimum or the last call was a [`sense`](Self::sense) alone. The
    /// linear rows are those of `point_jacobian` at that point bit for bit
    /// (the angular rows are zeroed when `repulsion_zero_angular` is off).
    pub fn witness_jacobian(&self, g: usize) -> Option<&Jacobian> {
        self.witness_ready.get(g).copied().unwrap_or(false).then(|| &self.witness_jacobians[g])
    }

    /// Evaluates FK, places the spheres and computes the distances at `q`
    /// (the first half of [`step`](Self::step)).
    pub fn sense(&mut self, q: &[f64], operator: &OperatorCapsules) -> Result<(), ArmError> {
        self.sense_people(q, operator, &[])
    }

    /// [`sense`](Self::sense) with other people besides the operator (at
    /// most [`MAX_OTHERS`](crate::MAX_OTHERS)).
    pub fn sense_people(
        &mut self,
        q: &[f64],
        operator: &OperatorCapsules,
        others: &[OperatorCapsules],
    ) -> Result<(), ArmError> {
        if others.len() > crate::MAX_OTHERS {
            return Err(ArmError::Config(format!(
                "{} other people; the supervisor follows at most {}",
                others.len(),
                crate::MAX_OTHERS
            )));
        }
        self.witness_ready = [false; MAX_GROUPS];
        self.fk_ready = false;
        self.chain.check_q(q, false)?;
        forward_kinematics(&self.chain, &mut self.data, q)?;
        self.fk_q[..q.len()].copy_from_slice(q);
        self.fk_ready = true;
        self.spheres.place(&self.data, &self.world_from_base, &mut self.placed);
        people_minima(&self.spheres, &self.placed, operator, others, &mut self.operator_min)?;
        if let Some(table) = &self.table {
            box_minima(&self.spheres, &self.placed, table, &mut self.table_min)?;
        }
        Ok(())
    }

    /// One control tick of `dt` seconds: the joint velocities of eq. 5.15
    /// within the joint limits. Allocation-free.
    pub fn step(&mut self, input: &ArmInput, dt: f64) -> Result<ArmCommand, ArmError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ArmError::Config(format!("time step must be positive, got {dt}")));
        }
        self.sense_people(input.q, input.operator, input.others)?;
        let dof = self.chain.dof();
        let p = &self.params;
        let mut cmd = ArmCommand::zero(dof);

        // Task: q̇ = J⁺ (χ̇_d + K e), the correction saturated.
        let error = pose_error(&input.target_in_base, &self.data.base_from_tcp());
        cmd.pose_error = error;
        let lin = saturate(error.fixed_rows::<3>(0) * p.gain_position_1_s, p.max_correction_m_s);
        let ang = saturate(error.fixed_rows::<3>(3) * p.gain_orientation_1_s, p.max_correction_rad_s);
        let mut twist = input.feedforward_in_base;
        for i in 0..3 {
            twist[i] += lin[i];
            twist[i + 3] += ang[i];
        }
        tcp_jacobian(&self.chain, &self.data, &mut self.jacobian)?;
        dls_solve(&self.jacobian, dof, &twist, p.task_damping, &mut cmd.task_qdot[..dof]);
        cmd.qdot = cmd.task_qdot;

        // Repulsion per link group at its witness point (5.11–5.14).
        let base_from_world = self.world_from_base.inverse();
        for g in 0..self.spheres.group_count() {
            let m = self.operator_min[g];
            if !m.valid {
                continue;
            }
            let ratio = p.repulsion.ratio(m.distance_m);
            let speed = p.repulsion.v_max_m_s * ratio;
            cmd.repulsion_m_s[g] = speed;
            cmd.max_repulsion_ratio = cmd.max_repulsion_ratio.max(ratio);
            // Away from the operator: −normal (the normal points at it).
            let away_in_base = base_from_world.rotation * (-m.normal);
            let v = away_in_base * speed;
            let rep_twist = Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0);
            let link = self.spheres.spheres()[m.sphere].link;
            let witness_in_base = base_from_world * m.point_on_robot;
            let jacobian = &mut self.witness_jacobians[g];
            point_jacobian(&self.chain, &self.data, link, &witness_in_base, jacobian)?;
            self.witness_ready[g] = true;
            if !p.repulsion_zero_angular {
                jacobian.fixed_rows_mut::<3>(3).fill(0.0);
            }
            match p.repulsion_damping {
                DampingSchedule::Constant { lambda } => {
                    dls_solve_constant(jacobian, dof, &rep_twist, lambda, &mut self.scratch[..dof]);
                }
                schedule => {
                    dls_solve(jacobian, dof, &rep_twist, schedule, &mut self.scratch[..dof]);
                }
            }
            for (q, s) in cmd.qdot[..dof].iter_mut().zip(&self.scratch[..dof]) {
                *q += s;
            }
        }

        // Joint velocity limits (uniform scaling keeps the direction), then
        // position limits for the next step.
        let before = cmd.qdot;
        scale_to_velocity_limits(&self.chain, &mut cmd.qdot[..dof]);
        for ((qd, q), l) in cmd.qdot[..dof].iter_mut().zip(input.q).zip(self.chain.free_limits()) {
            let lo = l.lower + p.joint_limit_margin_rad;
            let hi = l.upper - p.joint_limit_margin_rad;
            let max_up = ((hi - q) / dt).max(0.0);
            let max_down = ((lo - q) / dt).min(0.0);
            *qd = qd.clamp(max_down, max_up);
        }
        cmd.limited = cmd.qdot[..dof] != before[..dof];
        Ok(cmd)
    }
}

/// `v` scaled down to length `max` if longer.
fn saturate(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max && n > 0.0 { v * (max / n) } else { v }
}

#[cfg(test)]
mod tests {
    use super::*;
    use recell_core::shapes::Capsule;
    use recell_core::skeleton::OperatorCapsules;
    use recell_kin::{Robot, fr3};

    fn controller(params: ControllerParams) -> ArmController {
        let chain = fr3().lock(7, 0.0).unwrap();
        let spheres = SphereModel::fr3_default(&fr3()).unwrap();
        ArmController::new(chain, spheres, params, Isometry3::identity(), None).unwrap()
    }

    fn home6() -> Vec<f64> {
        Robot::Fr3.home()[..6].to_vec()
    }

    fn one_capsule(a: Point3<f64>, b: Point3<f64>, r: f64) -> OperatorCapsules {
        let mut ops = OperatorCapsules::none(0.0);
        ops.capsules[3] = Capsule::new(a, b, r);
        ops.valid[3] = true;
        ops
    }

    #[test]
    fn holds_still_at_the_target_without_an_operator() {
        let mut c = controller(ControllerParams::default());
        let q = home6();
        let none = OperatorCapsules::none(0.0);
        c.sense(&q, &none).unwrap();
        let target = c.data().base_from_tcp();
        let input = ArmInput {
            q: &q,
            target_in_base: target,
            feedforward_in_base: Vector6::zeros(),
            operator: &none,
            others: &[],
        };
        let cmd = c.step(&input, 1e-3).unwrap();
        assert!(cmd.qdot().iter().all(|v| v.abs() < 1e-9));
        assert_eq!(cmd.max_repulsion_ratio, 0.0);
    }

    #[test]
    fn repulsion_moves_the_witness_point_away() {
        let params = ControllerParams::default();
        let mut c = controller(params);
        let q = home6();
        let none = OperatorCapsules::none(0.0);
        c.sense(&q, &none).unwrap();
        let target = c.data().base_from_tcp();
        // A forearm across the hand, 0.1 m beside the hand spheres.
        let hand = c.spheres_world()[14].center;
        let y = hand.y + 0.12 + 0.05 + 0.1;
        let ops = one_capsule(Point3::new(hand.x - 0.3, y, hand.z), Point3::new(hand.x + 0.3, y, hand.z), 0.05);
        let input = ArmInput {
            q: &q,
            target_in_base: target,
            feedforward_in_base: Vector6::zeros(),
            operator: &ops,
            others: &[],
        };
        let cmd = c.step(&input, 1e-3).unwrap();
        let g6 = c.operator_minima()[5];
        assert!(g6.valid && (g6.distance_m - 0.1).abs() < 1e-9, "{}", g6.distance_m);
        let expected = params.repulsion.speed(0.1);
        assert!((cmd.repulsion_m_s[5] - expected).abs() < 1e-12);
        // The TCP moves away from the operator (−y) when the command is applied.
        let mut q2 = q.clone();
        for (qi, v) in q2.iter_mut().zip(cmd.qdot()) {
            *qi += v * 1e-3;
        }
        c.sense(&q2, &ops).unwrap();
        let d2 = c.operator_minima()[5].distance_m;
        assert!(d2 > g6.distance_m, "{d2} <= {}", g6.distance_m);
        // The further away, the weaker: at ρ the push is 0.25 % of the maximum.
        assert!(params.repulsion.speed(params.repulsion.rho_m) < 0.003 * params.repulsion.v_max_m_s);
    }

    /// The witness Jacobians a step keeps are `point_jacobian`'s at each
    /// group's witness point, bit for bit, and none are offered after a
    /// sense alone.
    #[test]
    fn the_kept_witness_jacobians_are_the_point_jacobians() {
        let mut c = controller(ControllerParams::default());
        let q = home6();
        let none = OperatorCapsules::none(0.0);
        c.sense(&q, &none).unwrap();
        let target = c.data().base_from_tcp();
        let hand = c.spheres_world()[14].center;
        let ops =
            one_capsule(Point3::new(hand.x - 0.3, hand.y + 0.3, hand.z), Point3::new(hand.x + 0.3, hand.y, 0.0), 0.05);
        let input = ArmInput {
            q: &q,
            target_in_base: target,
            feedforward_in_base: Vector6::zeros(),
            operator: &ops,
            others: &[],
        };
        c.step(&input, 1e-3).unwrap();
        let base_from_world = c.world_from_base().inverse();
        let mut checked = 0;
        for (g, m) in c.operator_minima().iter().enumerate() {
            let Some(kept) = c.witness_jacobian(g) else {
                assert!(!m.valid, "group {}", g + 1);
                continue;
            };
            let mut fresh = Jacobian::zeros();
            let link = c.sphere_model().spheres()[m.sphere].link;
            point_jacobian(c.chain(), c.data(), link, &(base_from_world * m.point_on_robot), &mut fresh).unwrap();
            assert_eq!(kept, &fresh, "group {}", g + 1);
            checked += 1;
        }
        assert_eq!(checked, c.sphere_model().group_count());
        c.sense(&q, &ops).unwrap();
        assert!((0..MAX_GROUPS).all(|g| c.witness_jacobian(g).is_none()));
    }

    /// The FK results are offered for exactly the joints they were
    /// computed at, and are then those of a fresh FK at them.
    #[test]
    fn kinematics_are_offered_for_the_same_joints_only() {
        let mut c = controller(ControllerParams::default());
        let none = OperatorCapsules::none(0.0);
        assert!(c.kinematics_at(&home6()).is_none(), "before any tick");
        let mut q = home6();
        q[2] += 0.3;
        c.sense(&q, &none).unwrap();
        let mut fresh = ChainData::new(c.chain());
        forward_kinematics(c.chain(), &mut fresh, &q).unwrap();
        let kept = c.kinematics_at(&q).unwrap();
        for link in 0..=c.chain().joint_count() {
            assert_eq!(kept.base_from_link_matrix(link), fresh.base_from_link_matrix(link), "link {link}");
        }
        for j in 0..c.chain().joint_count() {
            assert_eq!(kept.joint_axis(j), fresh.joint_axis(j), "joint {j}");
        }
        assert_eq!(kept.base_from_tcp_matrix(), fresh.base_from_tcp_matrix());
        let mut moved = q.clone();
        moved[4] = moved[4].next_up();
        assert!(c.kinematics_at(&moved).is_none(), "one ulp away");
        assert!(c.kinematics_at(&q[..5]).is_none());
        assert!(c.sense(&[f64::NAN; 6], &none).is_err());
        assert!(c.kinematics_at(&q).is_none(), "after a failed tick");
    }

    #[test]
    fn joints_never_cross_their_limits() {
        let mut c = controller(ControllerParams::default());
        let mut q = home6();
        let none = OperatorCapsules::none(0.0);
        c.sense(&q, &none).unwrap();
        // An unreachable target far to the side keeps pushing the joints.
        let mut target = c.data().base_from_tcp();
        target.translation.vector += Vector3::new(-2.0, 3.0, 1.0);
        for _ in 0..5000 {
            let input = ArmInput {
                q: &q,
                target_in_base: target,
                feedforward_in_base: Vector6::zeros(),
                operator: &none,
                others: &[],
            };
            let cmd = c.step(&input, 1e-3).unwrap();
            for ((qi, v), l) in q.iter_mut().zip(cmd.qdot()).zip(c.chain().free_limits()) {
                assert!(v.abs() <= l.velocity + 1e-9);
                *qi += v * 1e-3;
            }
            c.chain().check_q(&q, true).unwrap();
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let mut c = controller(ControllerParams::default());
        let none = OperatorCapsules::none(0.0);
        let q = [f64::NAN, 0.0, 0.0, -2.0, 0.0, 1.5];
        let input = ArmInput {
            q: &q,
            target_in_base: Isometry3::identity(),
            feedforward_in_base: Vector6::zeros(),
            operator: &none,
            others: &[],
        };
        assert!(c.step(&input, 1e-3).is_err());
        let q = home6();
        let input = ArmInput { q: &q[..5], ..input };
        assert!(c.step(&input, 1e-3).is_err());
        let crowd = [none; crate::MAX_OTHERS + 1];
        let input = ArmInput { q: &q, others: &crowd, ..input };
        assert!(c.step(&input, 1e-3).is_err(), "more people than the supervisor follows");
        let bad = ControllerParams {
            repulsion: RepulsionParams { rho_m: 0.0, ..RepulsionParams::default() },
            ..Default::default()
        };
        let chain = fr3().lock(7, 0.0).unwrap();
        assert!(
            ArmController::new(chain, SphereModel::fr3_default(&fr3()).unwrap(), bad, Isometry3::identity(), None)
                .is_err()
        );
    }
}
