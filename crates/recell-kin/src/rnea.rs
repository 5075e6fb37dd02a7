//! Rigid-body inverse dynamics of a serial chain: the recursive Newton–Euler
//! algorithm (RNEA), allocation-free, plus the quantities built on it (mass
//! matrix, forward dynamics, energies) and the wrench the arm applies to the
//! body it is mounted on.
//!
//! Everything is computed in the chain's base frame from the link frames of
//! [`forward_kinematics`]: for link i (moved by joint i, axis `z_i` through
//! `p_i`), the forward pass propagates the angular velocity and acceleration
//! and the linear acceleration of the axis point,
//!
//! ```text
//! ω_i = ω_{i−1} + z_i q̇_i          α_i = α_{i−1} + z_i q̈_i + ω_{i−1} × z_i q̇_i
//! a_{p_i} = a_{p_{i−1}} + α_{i−1} × (p_i − p_{i−1}) + ω_{i−1} × (ω_{i−1} × (p_i − p_{i−1}))
//! a_{c_i} = a_{p_i} + α_i × (c_i − p_i) + ω_i × (ω_i × (c_i − p_i))
//! ```
//!
//! (prismatic joints add `2 ω_{i−1} × z_i q̇_i + z_i q̈_i` to the axis point and
//! leave the rotation unchanged), and the backward pass sums the forces and
//! moments about each axis point (Luh, Walker and Paul 1980; Siciliano et al.,
//! *Robotics*, §7.5):
//!
//! ```text
//! f_i = m_i a_{c_i} + f_{i+1}
//! n_i = I_i α_i + ω_i × I_i ω_i + (c_i − p_i) × m_i a_{c_i} + n_{i+1} + (p_{i+1} − p_i) × f_{i+1}
//! τ_i = z_i · n_i  (revolute)      τ_i = z_i · f_i  (prismatic)
//! ```
//!
//! Gravity enters as an upward acceleration of the base (`a_0 = a_base − g`).
//! The inertial parameters live in [`ArmInertials`]; the UR5e's ship in
//! `data/ur5e_dynamics.toml` with their source.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::Deserialize;
use thiserror::Error;

use crate::chain::{JointKind, MAX_DOF};
use crate::{Chain, ChainData, KinError, forward_kinematics};

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// The UR5e's inertial parameters (see the file for the sources).
pub const UR5E_DYNAMICS_TOML: &str = include_str!("../data/ur5e_dynamics.toml");

/// What went wrong in the dynamics routines.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RneaError {
    /// A kinematic error (wrong joint count, non-finite value).
    #[error(transparent)]
    Kin(#[from] KinError),
    /// The inertial parameters do not match the chain or are not physical.
    #[error("inertial parameters: {0}")]
    Inertials(String),
    /// A velocity or acceleration vector has the wrong length or a non-finite entry.
    #[error("{what}: {reason}")]
    BadInput {
        /// Which input.
        what: &'static str,
        /// Why.
        reason: String,
    },
}

/// Mass properties of one link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkInertia {
    /// Mass in kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com_in_link: Vector3<f64>,
    /// Inertia tensor about the centre of mass, axes of the link frame, kg·m².
    pub inertia_at_com_in_link: Matrix3<f64>,
}

impl LinkInertia {
    /// A point mass at `com_in_link` (zero rotational inertia about its centre).
    pub fn point_mass(mass: f64, com_in_link: Vector3<f64>) -> Self {
        Self { mass, com_in_link, inertia_at_com_in_link: Matrix3::zeros() }
    }
}

/// The inertial parameters of every link of a chain, in chain order (locked
/// joints included: link i is the body moved by joint i).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmInertials {
    /// Robot name.
    pub robot: String,
    /// Where the numbers come from.
    pub source: String,
    /// One entry per joint.
    pub links: Vec<LinkInertia>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InertialsFile {
    robot: String,
    source: String,
    link: Vec<LinkEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LinkEntry {
    name: String,
    mass: f64,
    com: [f64; 3],
    inertia: [f64; 6],
}

impl ArmInertials {
    /// Reads the TOML format of `data/ur5e_dynamics.toml`: `robot`, `source`
    /// and one `[[link]]` per joint with `mass`, `com` (link frame) and
    /// `inertia = [ixx, iyy, izz, ixy, ixz, iyz]` about the centre of mass.
    /// Rejects negative masses and tensors that are not positive
    /// semi-definite or violate the triangle inequality.
    pub fn from_toml(text: &str) -> Result<Self, RneaError> {
        let file: InertialsFile = toml::from_str(text).map_err(|e| RneaError::Inertials(e.to_string()))?;
        let mut links = Vec::with_capacity(file.link.len());
        for entry in &file.link {
            let [ixx, iyy, izz, ixy, ixz, iyz] = entry.inertia;
            let tensor = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
            let finite = entry.mass.is_finite() && entry.com.iter().chain(&entry.inertia).all(|v| v.is_finite());
            if !finite || entry.mass < 0.0 {
                return Err(RneaError::Inertials(format!(
                    "link '{}': mass and numbers must be finite, mass ≥ 0",
                    entry.name
                )));
            }
            let eig = tensor.symmetric_eigenvalues();
            let (a, b, c) = (eig[0], eig[1], eig[2]);
            let tol = 1e-12;
            if eig.min() < -tol || a + b < c - tol || b + c < a - tol || a + c < b - tol {
                return Err(RneaError::Inertials(format!(
                    "link '{}': inertia tensor is not physical (principal moments {a:.3e}, {b:.3e}, {c:.3e})",
                    entry.name
                )));
            }
            links.push(LinkInertia {
                mass: entry.mass,
                com_in_link: Vector3::from(entry.com),
                inertia_at_com_in_link: tensor,
            });
        }
        Ok(Self { robot: file.robot, source: file.source, links })
    }

    /// The UR5e's parameters from the bundled data file.
    pub fn ur5e() -> Self {
        Self::from_toml(UR5E_DYNAMICS_TOML).expect("bundled UR5e dynamics file is valid")
    }

    /// Total mass of the moving links, kg.
    pub fn total_mass(&self) -> f64 {
        self.links.iter().map(|l| l.mass).sum()
    }

    /// Checks that there is one entry per chain joint.
    pub fn check(&self, chain: &Chain) -> Result<(), RneaError> {
        if self.links.len() != chain.joint_count() {
            return Err(RneaError::Inertials(format!(
                "{} links for a chain of {} joints",
                self.links.len(),
                chain.joint_count()
            )));
        }
        Ok(())
    }
}

/// Motion of the body the arm is mounted on, in the arm's base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseMotion {
    /// Angular velocity of the base, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Angular acceleration of the base, rad/s².
    pub angular_acceleration: Vector3<f64>,
    /// Linear acceleration of the base frame's origin, m/s² (gravity not included).
    pub linear_acceleration: Vector3<f64>,
    /// Gravity in the base frame, m/s² (`(0, 0, −9.80665)` for an upright arm).
    pub gravity: Vector3<f64>,
}

impl Default for BaseMotion {
    /// A base at rest, upright, with standard gravity along −z.
    fn default() -> Self {
        Self {
            angular_velocity: Vector3::zeros(),
            angular_acceleration: Vector3::zeros(),
            linear_acceleration: Vector3::zeros(),
            gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
        }
    }
}

impl BaseMotion {
    /// A fixed base without gravity (for the mass matrix and the bias terms).
    pub fn no_gravity() -> Self {
        Self { gravity: Vector3::zeros(), ..Self::default() }
    }
}

/// A force and a moment, in the arm's base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3<f64>,
    /// Moment about the base frame's origin, N·m.
    pub torque: Vector3<f64>,
}

/// Workspace and results of [`rnea`]; built once per chain, reused every tick.
#[derive(Debug, Clone)]
pub struct RneaData {
    /// Forward kinematics of the last call.
    pub kin: ChainData,
    omega: [Vector3<f64>; MAX_DOF],
    alpha: [Vector3<f64>; MAX_DOF],
    accel_axis: [Vector3<f64>; MAX_DOF],
    force: [Vector3<f64>; MAX_DOF],
    moment: [Vector3<f64>; MAX_DOF],
    com_in_base: [Vector3<f64>; MAX_DOF],
    inertia_in_base: [Matrix3<f64>; MAX_DOF],
    /// Joint torques (N·m) or forces (N) of the free joints, first `dof` entries.
    pub tau: [f64; MAX_DOF],
    /// The wrench the arm applies to its mount (the reaction of the base
    /// support), about the base frame's origin, in the base frame.
    pub wrench_on_base: Wrench,
    /// The arm's centre of mass in the base frame, m.
    pub arm_com_in_base: Vector3<f64>,
}

impl RneaData {
    /// Buffers for `chain`.
    pub fn new(chain: &Chain) -> Self {
        let z = Vector3::zeros();
        Self {
            kin: ChainData::new(chain),
            omega: [z; MAX_DOF],
            alpha: [z; MAX_DOF],
            accel_axis: [z; MAX_DOF],
            force: [z; MAX_DOF],
            moment: [z; MAX_DOF],
            com_in_base: [z; MAX_DOF],
            inertia_in_base: [Matrix3::zeros(); MAX_DOF],
            tau: [0.0; MAX_DOF],
            wrench_on_base: Wrench { force: z, torque: z },
            arm_com_in_base: z,
        }
    }

    /// The free joints' torques as a slice.
    pub fn tau(&self, chain: &Chain) -> &[f64] {
        &self.tau[..chain.dof()]
    }

    /// Link i's (0-based chain index) centre of mass in the base frame, from
    /// the last [`rnea`] call.
    pub fn link_com_in_base(&self, link: usize) -> Vector3<f64> {
        self.com_in_base[link.min(MAX_DOF - 1)]
    }

    /// Link i's inertia tensor about its centre of mass in base-frame axes,
    /// from the last [`rnea`] call.
    pub fn link_inertia_in_base(&self, link: usize) -> Matrix3<f64> {
        self.inertia_in_base[link.min(MAX_DOF - 1)]
    }
}

fn check_vector(what: &'static str, v: &[f64], dof: usize) -> Result<(), RneaError> {
    if v.len() != dof {
        return Err(RneaError::BadInput { what, reason: format!("expected {dof} values, got {}", v.len()) });
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(RneaError::BadInput { what, reason: format!("entry {} is not finite", i + 1) });
    }
    Ok(())
}

/// Inverse dynamics: the joint torques that produce `qdd` at `(q, qd)` with
/// the base moving as `base`, written to `data.tau`, and the wrench the arm
/// applies to its mount, written to `data.wrench_on_base`. Vectors hold the
/// free joints; locked joints do not move. Allocates nothing.
pub fn rnea(
    chain: &Chain,
    inertials: &ArmInertials,
    data: &mut RneaData,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    base: &BaseMotion,
) -> Result<(), RneaError> {
    inertials.check(chain)?;
    let dof = chain.dof();
    check_vector("joint velocities", qd, dof)?;
    check_vector("joint accelerations", qdd, dof)?;
    forward_kinematics(chain, &mut data.kin, q)?;
    let n = chain.joint_count();

    // Forward pass: velocities and accelerations of each link.
    let mut omega_prev = base.angular_velocity;
    let mut alpha_prev = base.angular_acceleration;
    let mut accel_prev = base.linear_acceleration - base.gravity;
    let mut point_prev = Vector3::zeros();
    let mut free = 0;
    for (i, joint) in chain.joints().iter().enumerate() {
        let (vel, acc) = match joint.locked {
            Some(_) => (0.0, 0.0),
            None => {
                let v = (qd[free], qdd[free]);
                free += 1;
                v
            }
        };
        let (z, p) = data.kin.joint_axis(i);
        let p = p.coords;
        let r = p - point_prev;
        let accel_point = accel_prev + alpha_prev.cross(&r) + omega_prev.cross(&omega_prev.cross(&r));
        let (omega, alpha, accel) = match joint.kind {
            JointKind::Revolute => {
                (omega_prev + z * vel, alpha_prev + z * acc + omega_prev.cross(&(z * vel)), accel_point)
            }
            JointKind::Prismatic => {
                (omega_prev, alpha_prev, accel_point + 2.0 * omega_prev.cross(&(z * vel)) + z * acc)
            }
        };
        data.omega[i] = omega;
        data.alpha[i] = alpha;
        data.accel_axis[i] = accel;
        let link = data.kin.base_from_link_matrix(i + 1);
        let rot = link.rotation.matrix();
        let inertia = &inertials.links[i];
        data.com_in_base[i] = link.translation.vector + rot * inertia.com_in_link;
        data.inertia_in_base[i] = rot * inertia.inertia_at_com_in_link * rot.transpose();
        omega_prev = omega;
        alpha_prev = alpha;
        accel_prev = accel;
        point_prev = p;
    }

    // Backward pass: forces and moments about each axis point.
    let mut f_next = Vector3::zeros();
    let mut n_next = Vector3::zeros();
    let mut p_next = Vector3::zeros();
    let mut mass_sum = 0.0;
    let mut mass_moment = Vector3::zeros();
    for i in (0..n).rev() {
        let inertia = &inertials.links[i];
        let (_, p) = data.kin.joint_axis(i);
        let p = p.coords;
        let c = data.com_in_base[i] - p;
        let a_com = data.accel_axis[i] + data.alpha[i].cross(&c) + data.omega[i].cross(&data.omega[i].cross(&c));
        let f_inertial = inertia.mass * a_com;
        let i_base = &data.inertia_in_base[i];
        let n_inertial = i_base * data.alpha[i] + data.omega[i].cross(&(i_base * data.omega[i]));
        let f = f_inertial + f_next;
        let m = n_inertial + c.cross(&f_inertial) + n_next + (p_next - p).cross(&f_next);
        data.force[i] = f;
        data.moment[i] = m;
        f_next = f;
        n_next = m;
        p_next = p;
        mass_sum += inertia.mass;
        mass_moment += inertia.mass * data.com_in_base[i];
    }
    let mut free = chain.dof();
    for (i, joint) in chain.joints().iter().enumerate().rev() {
        if joint.locked.is_some() {
            continue;
        }
        free -= 1;
        let (z, _) = data.kin.joint_axis(i);
        data.tau[free] = match joint.kind {
            JointKind::Revolute => z.dot(&data.moment[i]),
            JointKind::Prismatic => z.dot(&data.force[i]),
        };
    }
    for t in data.tau.iter_mut().skip(dof) {
        *t = 0.0;
    }
    if n > 0 {
        // The base supports the first link with (f_0, n_0 about p_0); the arm
        // pushes back on the base with the opposite wrench.
        let (_, p0) = data.kin.joint_axis(0);
        let torque_about_origin = data.moment[0] + p0.coords.cross(&data.force[0]);
        data.wrench_on_base = Wrench { force: -data.force[0], torque: -torque_about_origin };
    } else {
        data.wrench_on_base = Wrench { force: Vector3::zeros(), torque: Vector3::zeros() };
    }
    data.arm_com_in_base = if mass_sum > 0.0 { mass_moment / mass_sum } else { Vector3::zeros() };
    Ok(())
}

/// A square matrix sized for the largest chain; only the leading `dof × dof`
/// block is meaningful.
pub type DofMatrix = SMatrix<f64, MAX_DOF, MAX_DOF>;
/// A vector sized for the largest chain; only the leading `dof` entries are meaningful.
pub type DofVector = SVector<f64, MAX_DOF>;

/// The joint-space mass matrix M(q), column by column from RNEA with unit
/// accelerations, no velocity and no gravity. The block outside `dof × dof`
/// is set to the identity so the whole matrix stays invertible.
pub fn mass_matrix(
    chain: &Chain,
    inertials: &ArmInertials,
    data: &mut RneaData,
    q: &[f64],
    out: &mut DofMatrix,
) -> Result<(), RneaError> {
    let dof = chain.dof();
    let zero = [0.0; MAX_DOF];
    let mut unit = [0.0; MAX_DOF];
    out.fill_with_identity();
    for col in 0..dof {
        unit[col] = 1.0;
        rnea(chain, inertials, data, q, &zero[..dof], &unit[..dof], &BaseMotion::no_gravity())?;
        unit[col] = 0.0;
        for row in 0..dof {
            out[(row, col)] = data.tau[row];
        }
    }
    Ok(())
}

/// Forward dynamics: the joint accelerations `M(q)⁻¹ (τ − b(q, q̇))` under the
/// torques `tau`, written to `qdd_out`. Fails when M is not positive definite.
#[allow(clippy::too_many_arguments)]
pub fn forward_dynamics(
    chain: &Chain,
    inertials: &ArmInertials,
    data: &mut RneaData,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    base: &BaseMotion,
    qdd_out: &mut [f64],
) -> Result<(), RneaError> {
    let dof = chain.dof();
    check_vector("joint torques", tau, dof)?;
    if qdd_out.len() != dof {
        return Err(RneaError::BadInput { what: "acceleration output", reason: format!("expected {dof} slots") });
    }
    let zero = [0.0; MAX_DOF];
    rnea(chain, inertials, data, q, qd, &zero[..dof], base)?;
    let mut rhs = DofVector::zeros();
    for i in 0..dof {
        rhs[i] = tau[i] - data.tau[i];
    }
    let mut m = DofMatrix::zeros();
    mass_matrix(chain, inertials, data, q, &mut m)?;
    let chol = m.cholesky().ok_or_else(|| RneaError::Inertials("mass matrix is not positive definite".into()))?;
    let sol = chol.solve(&rhs);
    qdd_out.copy_from_slice(&sol.as_slice()[..dof]);
    Ok(())
}

/// Kinetic energy ½ Σ (m v_c² + ωᵀ I ω) of the links at `(q, qd)` on a fixed base, J.
pub fn kinetic_energy(
    chain: &Chain,
    inertials: &ArmInertials,
    data: &mut RneaData,
    q: &[f64],
    qd: &[f64],
) -> Result<f64, RneaError> {
    inertials.check(chain)?;
    check_vector("joint velocities", qd, chain.dof())?;
    forward_kinematics(chain, &mut data.kin, q)?;
    let mut omega = Vector3::zeros();
    let mut vel_point = Vector3::zeros();
    let mut point_prev = Vector3::zeros();
    let mut energy = 0.0;
    let mut free = 0;
    for (i, joint) in chain.joints().iter().enumerate() {
        let vel = match joint.locked {
            Some(_) => 0.0,
            None => {
                free += 1;
                qd[free - 1]
            }
        };
        let (z, p) = data.kin.joint_axis(i);
        let p = p.coords;
        vel_point += omega.cross(&(p - point_prev));
        match joint.kind {
            JointKind::Revolute => omega += z * vel,
            JointKind::Prismatic => vel_point += z * vel,
        }
        let link = data.kin.base_from_link_matrix(i + 1);
        let rot = link.rotation.matrix();
        let inertia = &inertials.links[i];
        let com = link.translation.vector + rot * inertia.com_in_link;
        let v_com = vel_point + omega.cross(&(com - p));
        let i_base = rot * inertia.inertia_at_com_in_link * rot.transpose();
        energy += 0.5 * inertia.mass * v_com.norm_squared() + 0.5 * omega.dot(&(i_base * omega));
        point_prev = p;
    }
    Ok(energy)
}

/// Potential energy −Σ m_i g·c_i of the links at `q`, J (zero at the base origin).
pub fn potential_energy(
    chain: &Chain,
    inertials: &ArmInertials,
    data: &mut RneaData,
    q: &[f64],
    gravity: &Vector3<f64>,
) -> Result<f64, RneaError> {
    inertials.check(chain)?;
    forward_kinematics(chain, &mut data.kin, q)?;
    let mut energy = 0.0;
    for (i, inertia) in inertials.links.iter().enumerate() {
        let link = data.kin.base_from_link_matrix(i + 1);
        let com = link.translation.vector + link.rotation.matrix() * inertia.com_in_link;
        energy -= inertia.mass * gravity.dot(&com);
    }
    Ok(energy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_file_parses_with_published_masses() {
        let arm = ArmInertials::ur5e();
        let masses: Vec<f64> = arm.links.iter().map(|l| l.mass).collect();
        assert_eq!(masses, vec![3.761, 8.058, 2.846, 1.37, 1.3, 0.365]);
        assert!(arm.source.contains("Universal Robots"));
    }

    #[test]
    fn unphysical_tensor_is_rejected() {
        let text = "robot = \"x\"\nsource = \"test\"\n[[link]]\nname = \"a\"\nmass = 1.0\ncom = [0.0, 0.0, 0.0]\ninertia = [1.0, 0.1, 0.1, 0.0, 0.0, 0.0]\n";
        assert!(matches!(ArmInertials::from_toml(text), Err(RneaError::Inertials(_))));
    }
}
