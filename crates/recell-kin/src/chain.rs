//! The chain model: joints, fixed transforms, limits and locked joints.

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Unit, Vector3};
use serde::{Deserialize, Serialize};

use crate::KinError;

/// Largest number of joints (free and locked) a chain may have; the
/// fixed-size buffers of [`crate::ChainData`] are sized by it.
pub const MAX_DOF: usize = 12;

/// Which Denavit–Hartenberg convention a table uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DhConvention {
    /// Standard (distal): `T_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`; joint i
    /// turns about the z axis of frame i−1. Universal Robots publish this.
    Standard,
    /// Craig's modified (proximal): `T_i = Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i)
    /// Tz(d_i)`; joint i turns about the z axis of frame i. Franka publishes
    /// this; a table row holds `a_{i−1}`, `d_i`, `α_{i−1}`.
    Modified,
}

/// Revolute or prismatic motion along the joint axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum JointKind {
    /// Rotation by q radians about the axis.
    Revolute,
    /// Translation by q metres along the axis.
    Prismatic,
}

/// The fixed geometry of a joint and its link.
#[derive(Debug, Clone, PartialEq)]
pub enum JointGeometry {
    /// A DH row. For [`DhConvention::Modified`] `a` and `alpha` are the
    /// previous link's `a_{i−1}`, `α_{i−1}` as Craig writes them.
    Dh {
        /// Convention of the row.
        convention: DhConvention,
        /// Link length a in metres.
        a: f64,
        /// Link offset d in metres.
        d: f64,
        /// Link twist α in radians.
        alpha: f64,
        /// Constant added to the joint value: θ = q + offset.
        offset: f64,
    },
    /// A URDF joint: a fixed `parent_from_joint` transform, then motion about
    /// (or along) `axis` given in the joint frame.
    Urdf {
        /// Pose of the joint frame in the parent link frame.
        parent_from_joint: IsometryMatrix3<f64>,
        /// Unit axis in the joint frame.
        axis: Unit<Vector3<f64>>,
    },
}

/// Position and velocity limits of a joint (radians or metres, per second).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointLimits {
    /// Lowest position.
    pub lower: f64,
    /// Highest position.
    pub upper: f64,
    /// Largest |velocity|.
    pub velocity: f64,
}

impl JointLimits {
    /// Whether `q` lies within the position limits.
    pub fn contains(&self, q: f64) -> bool {
        q >= self.lower && q <= self.upper
    }
}

/// One joint of a chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name (from the URDF or generated, `joint1`…).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Fixed geometry.
    pub geometry: JointGeometry,
    /// Limits.
    pub limits: JointLimits,
    /// `Some(value)` when the joint is locked at that value.
    pub locked: Option<f64>,
}

/// A serial kinematic chain: the immutable model.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// Name of the robot.
    pub name: String,
    joints: Vec<Joint>,
    /// Fixed transform from the chain's base frame to the frame the first
    /// joint is defined in (identity for DH tables).
    pub base_from_root: IsometryMatrix3<f64>,
    /// Fixed transform from the last link frame to the flange.
    pub last_link_from_flange: IsometryMatrix3<f64>,
    /// Fixed transform from the flange to the tool centre point.
    pub flange_from_tcp: IsometryMatrix3<f64>,
    /// Indices (0-based) of the free joints, in chain order.
    free: Vec<usize>,
}

impl Chain {
    /// A chain from its joints. Fails with more than [`MAX_DOF`] joints or
    /// inconsistent limits.
    pub fn new(name: impl Into<String>, joints: Vec<Joint>) -> Result<Self, KinError> {
        if joints.len() > MAX_DOF {
            return Err(KinError::TooManyJoints(joints.len()));
        }
        for (i, j) in joints.iter().enumerate() {
            let l = &j.limits;
            let ordered = l.lower <= l.upper && !l.lower.is_nan() && !l.upper.is_nan();
            if !ordered || l.velocity.is_nan() || l.velocity <= 0.0 {
                return Err(KinError::InvalidJoint {
                    joint: i + 1,
                    reason: format!("limits [{}, {}] with velocity {} are inconsistent", l.lower, l.upper, l.velocity),
                });
            }
        }
        let free = joints.iter().enumerate().filter(|(_, j)| j.locked.is_none()).map(|(i, _)| i).collect();
        Ok(Self {
            name: name.into(),
            joints,
            base_from_root: IsometryMatrix3::identity(),
            last_link_from_flange: IsometryMatrix3::identity(),
            flange_from_tcp: IsometryMatrix3::identity(),
            free,
        })
    }

    /// A chain from DH rows `(a, d, alpha)` in one convention, with limits
    /// per joint.
    pub fn from_dh(
        name: impl Into<String>,
        convention: DhConvention,
        rows: &[(f64, f64, f64)],
        limits: &[JointLimits],
    ) -> Result<Self, KinError> {
        if rows.len() != limits.len() {
            return Err(KinError::WrongJointCount { expected: rows.len(), got: limits.len() });
        }
        let joints = rows
            .iter()
            .zip(limits)
            .enumerate()
            .map(|(i, (&(a, d, alpha), &limits))| Joint {
                name: format!("joint{}", i + 1),
                kind: JointKind::Revolute,
                geometry: JointGeometry::Dh { convention, a, d, alpha, offset: 0.0 },
                limits,
                locked: None,
            })
            .collect();
        Self::new(name, joints)
    }

    /// The same chain with a different tool (flange → TCP transform).
    pub fn with_tool(mut self, flange_from_tcp: IsometryMatrix3<f64>) -> Self {
        self.flange_from_tcp = flange_from_tcp;
        self
    }

    /// The same chain with a flange offset after the last joint.
    pub fn with_flange(mut self, last_link_from_flange: IsometryMatrix3<f64>) -> Self {
        self.last_link_from_flange = last_link_from_flange;
        self
    }

    /// A reduced chain with joint `joint` (1-based) locked at `value`: the
    /// joint no longer appears in joint vectors or Jacobian columns. Locking
    /// the FR3's joint 3 or 7 gives the 6-dof arm of section 5.2.
    pub fn lock(&self, joint: usize, value: f64) -> Result<Self, KinError> {
        let idx = joint.checked_sub(1).filter(|&i| i < self.joints.len()).ok_or_else(|| KinError::InvalidJoint {
            joint,
            reason: format!("the chain has joints 1..={}", self.joints.len()),
        })?;
        let j = &self.joints[idx];
        if j.locked.is_some() {
            return Err(KinError::InvalidJoint { joint, reason: "already locked".into() });
        }
        if !value.is_finite() {
            return Err(KinError::NonFinite { joint, value });
        }
        if !j.limits.contains(value) {
            return Err(KinError::OutsideLimits { joint, value, lower: j.limits.lower, upper: j.limits.upper });
        }
        let mut joints = self.joints.clone();
        joints[idx].locked = Some(value);
        let mut reduced = Self::new(self.name.clone(), joints)?;
        reduced.base_from_root = self.base_from_root;
        reduced.last_link_from_flange = self.last_link_from_flange;
        reduced.flange_from_tcp = self.flange_from_tcp;
        Ok(reduced)
    }

    /// All joints, locked ones included, in chain order.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Number of joints including locked ones (= number of links after the base).
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// Number of free joints: the length of joint vectors and the number of
    /// Jacobian columns.
    pub fn dof(&self) -> usize {
        self.free.len()
    }

    /// 0-based chain indices of the free joints.
    pub fn free_joints(&self) -> &[usize] {
        &self.free
    }

    /// The free joints' limits in order.
    pub fn free_limits(&self) -> impl Iterator<Item = &JointLimits> + '_ {
        self.free.iter().map(|&i| &self.joints[i].limits)
    }

    /// Checks a free-joint vector: length, finiteness and (when
    /// `check_limits`) position limits. Errors name the 1-based chain joint.
    pub fn check_q(&self, q: &[f64], check_limits: bool) -> Result<(), KinError> {
        if q.len() != self.dof() {
            return Err(KinError::WrongJointCount { expected: self.dof(), got: q.len() });
        }
        for (&v, &i) in q.iter().zip(&self.free) {
            if !v.is_finite() {
                return Err(KinError::NonFinite { joint: i + 1, value: v });
            }
            let l = &self.joints[i].limits;
            if check_limits && !l.contains(v) {
                return Err(KinError::OutsideLimits { joint: i + 1, value: v, lower: l.lower, upper: l.upper });
            }
        }
        Ok(())
    }

    /// Clamps a free-joint vector into the position limits, in place.
    pub fn clamp_q(&self, q: &mut [f64]) {
        for (v, &i) in q.iter_mut().zip(&self.free) {
            let l = &self.joints[i].limits;
            *v = v.clamp(l.lower, l.upper);
        }
    }
}

/// Homogeneous-free helpers to build fixed transforms.
pub(crate) fn translation_z(d: f64) -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(Translation3::new(0.0, 0.0, d), Rotation3::identity())
}
