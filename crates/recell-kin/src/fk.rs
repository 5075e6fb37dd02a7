//! Forward kinematics and geometric Jacobians, allocation-free.

use nalgebra::{
    Isometry3, IsometryMatrix3, Matrix3, Point3, Rotation3, SMatrix, Translation3, UnitQuaternion, Vector3,
};

use crate::chain::{DhConvention, JointGeometry, JointKind, MAX_DOF};
use crate::{Chain, KinError};

/// A geometric Jacobian: rows (vx, vy, vz, ωx, ωy, ωz) in the base frame, one
/// column per free joint (the first `chain.dof()` columns; the rest are zero).
pub type Jacobian = SMatrix<f64, 6, MAX_DOF>;

/// Workspace and results of forward kinematics for one chain. Built once,
/// reused every tick.
#[derive(Debug, Clone)]
pub struct ChainData {
    joint_count: usize,
    dof: usize,
    /// `base_from_link[i]`: link i's frame in the base frame; index 0 is the
    /// root frame the first joint is defined in.
    base_from_link: [IsometryMatrix3<f64>; MAX_DOF + 1],
    /// Each joint's axis (unit) and a point on it, in the base frame.
    axis_dir: [Vector3<f64>; MAX_DOF],
    axis_point: [Point3<f64>; MAX_DOF],
    kind: [JointKind; MAX_DOF],
    base_from_flange: IsometryMatrix3<f64>,
    base_from_tcp: IsometryMatrix3<f64>,
}

impl ChainData {
    /// Buffers for `chain`. The pose data is meaningful after the first call
    /// of [`forward_kinematics`].
    pub fn new(chain: &Chain) -> Self {
        let mut kind = [JointKind::Revolute; MAX_DOF];
        for (k, j) in kind.iter_mut().zip(chain.joints()) {
            *k = j.kind;
        }
        Self {
            joint_count: chain.joint_count(),
            dof: chain.dof(),
            base_from_link: [IsometryMatrix3::identity(); MAX_DOF + 1],
            axis_dir: [Vector3::z(); MAX_DOF],
            axis_point: [Point3::origin(); MAX_DOF],
            kind,
            base_from_flange: IsometryMatrix3::identity(),
            base_from_tcp: IsometryMatrix3::identity(),
        }
    }

    /// Link i's frame in the base frame (0 = root, i = after joint i).
    pub fn base_from_link(&self, link: usize) -> Isometry3<f64> {
        to_quat(&self.base_from_link[link.min(self.joint_count)])
    }

    /// Link i's frame in rotation-matrix form (no conversion cost).
    pub fn base_from_link_matrix(&self, link: usize) -> &IsometryMatrix3<f64> {
        &self.base_from_link[link.min(self.joint_count)]
    }

    /// The flange in the base frame.
    pub fn base_from_flange(&self) -> Isometry3<f64> {
        to_quat(&self.base_from_flange)
    }

    /// The tool centre point in the base frame.
    pub fn base_from_tcp(&self) -> Isometry3<f64> {
        to_quat(&self.base_from_tcp)
    }

    /// The tool centre point in rotation-matrix form.
    pub fn base_from_tcp_matrix(&self) -> &IsometryMatrix3<f64> {
        &self.base_from_tcp
    }

    /// A point fixed to link `link`, given in that link's frame, in the base frame.
    pub fn point_in_base(&self, link: usize, point_in_link: &Point3<f64>) -> Point3<f64> {
        self.base_from_link[link.min(self.joint_count)] * point_in_link
    }

    /// Joint `j`'s (0-based chain index) axis direction and a point on it.
    pub fn joint_axis(&self, j: usize) -> (Vector3<f64>, Point3<f64>) {
        (self.axis_dir[j], self.axis_point[j])
    }
}

fn to_quat(m: &IsometryMatrix3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(m.translation, UnitQuaternion::from_rotation_matrix(&m.rotation))
}

/// Local transform of a standard DH row.
#[inline]
fn dh_standard(theta: f64, a: f64, d: f64, sa: f64, ca: f64) -> IsometryMatrix3<f64> {
    let (st, ct) = theta.sin_cos();
    let r = Matrix3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca);
    IsometryMatrix3::from_parts(Translation3::new(a * ct, a * st, d), Rotation3::from_matrix_unchecked(r))
}

/// Local transform of a modified (Craig) DH row.
#[inline]
fn dh_modified(theta: f64, a: f64, d: f64, sa: f64, ca: f64) -> IsometryMatrix3<f64> {
    let (st, ct) = theta.sin_cos();
    let r = Matrix3::new(ct, -st, 0.0, st * ca, ct * ca, -sa, st * sa, ct * sa, ca);
    IsometryMatrix3::from_parts(Translation3::new(a, -sa * d, ca * d), Rotation3::from_matrix_unchecked(r))
}

/// Computes every link frame, the joint axes, the flange and the TCP for the
/// free-joint vector `q` (length `chain.dof()`, radians or metres). Checks
/// the length and finiteness of `q`, not its limits.
pub fn forward_kinematics(chain: &Chain, data: &mut ChainData, q: &[f64]) -> Result<(), KinError> {
    if q.len() != chain.dof() || data.dof != chain.dof() || data.joint_count != chain.joint_count() {
        return Err(KinError::WrongJointCount { expected: chain.dof(), got: q.len() });
    }
    let mut free = 0;
    let mut current = chain.base_from_root;
    data.base_from_link[0] = current;
    for (i, joint) in chain.joints().iter().enumerate() {
        let value = match joint.locked {
            Some(v) => v,
            None => {
                let v = q[free];
                free += 1;
                if !v.is_finite() {
                    return Err(KinError::NonFinite { joint: i + 1, value: v });
                }
                v
            }
        };
        let (local, axis_before) = match (&joint.geometry, joint.kind) {
            (JointGeometry::Dh { convention, a, d, alpha, offset }, kind) => {
                let (sa, ca) = alpha.sin_cos();
                let (theta, d) = match kind {
                    JointKind::Revolute => (value + offset, *d),
                    JointKind::Prismatic => (*offset, d + value),
                };
                match convention {
                    DhConvention::Standard => (dh_standard(theta, *a, d, sa, ca), true),
                    DhConvention::Modified => (dh_modified(theta, *a, d, sa, ca), false),
                }
            }
            (JointGeometry::Urdf { parent_from_joint, axis }, kind) => {
                let motion = match kind {
                    JointKind::Revolute => {
                        IsometryMatrix3::from_parts(Translation3::identity(), Rotation3::from_axis_angle(axis, value))
                    }
                    JointKind::Prismatic => IsometryMatrix3::from_parts(
                        Translation3::from(axis.into_inner() * value),
                        Rotation3::identity(),
                    ),
                };
                // The axis is fixed in the joint frame, before the motion.
                let base_from_joint = current * parent_from_joint;
                data.axis_dir[i] = base_from_joint.rotation * axis.into_inner();
                data.axis_point[i] = Point3::from(base_from_joint.translation.vector);
                current = base_from_joint * motion;
                data.base_from_link[i + 1] = current;
                continue;
            }
        };
        if axis_before {
            // Standard DH: joint i turns about z of frame i−1.
            data.axis_dir[i] = current.rotation.matrix().column(2).into_owned();
            data.axis_point[i] = Point3::from(current.translation.vector);
            current *= local;
        } else {
            // Modified DH: joint i turns about z of frame i.
            current *= local;
            data.axis_dir[i] = current.rotation.matrix().column(2).into_owned();
            data.axis_point[i] = Point3::from(current.translation.vector);
        }
        data.base_from_link[i + 1] = current;
    }
    data.base_from_flange = current * chain.last_link_from_flange;
    data.base_from_tcp = data.base_from_flange * chain.flange_from_tcp;
    Ok(())
}

/// The geometric Jacobian of a point fixed to link `link` (1-based; the point
/// given in the base frame, e.g. a witness point), written into `out`: column
/// c is free joint c's contribution `[z × (p − o); z]` for revolute and
/// `[z; 0]` for prismatic joints, zero for joints after the link. Call
/// [`forward_kinematics`] first.
pub fn point_jacobian(
    chain: &Chain,
    data: &ChainData,
    link: usize,
    point_in_base: &Point3<f64>,
    out: &mut Jacobian,
) -> Result<(), KinError> {
    if link > chain.joint_count() {
        return Err(KinError::InvalidLink { link, last: chain.joint_count() });
    }
    // A whole-matrix store (`fill` walks the entries one by one).
    *out = Jacobian::zeros();
    for (col, &j) in chain.free_joints().iter().enumerate() {
        if j >= link {
            break;
        }
        let z = data.axis_dir[j];
        let (lin, ang) = match data.kind[j] {
            JointKind::Revolute => (z.cross(&(point_in_base - data.axis_point[j])), z),
            JointKind::Prismatic => (z, Vector3::zeros()),
        };
        out.fixed_view_mut::<3, 1>(0, col).copy_from(&lin);
        out.fixed_view_mut::<3, 1>(3, col).copy_from(&ang);
    }
    Ok(())
}

/// The geometric Jacobian at the TCP in the base frame.
pub fn tcp_jacobian(chain: &Chain, data: &ChainData, out: &mut Jacobian) -> Result<(), KinError> {
    let tcp = Point3::from(data.base_from_tcp.translation.vector);
    point_jacobian(chain, data, chain.joint_count(), &tcp, out)
}
