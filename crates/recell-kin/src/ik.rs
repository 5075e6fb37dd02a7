//! Closed-loop resolved-rate inverse kinematics (eq. 5.5):
//! `q̇ = J⁺(q) (ẋ_d + K e)`, with the orientation error taken on SO(3) as the
//! rotation vector `log(R_d Rᵀ)` rather than a difference of Euler angles.

use nalgebra::{Isometry3, Point3, Vector3, Vector6};
use recell_core::frames::rotation_error;
use serde::{Deserialize, Serialize};

use crate::dls::{DampingSchedule, DlsInfo, dls_solve};
use crate::{Chain, ChainData, Jacobian, KinError, forward_kinematics, tcp_jacobian};

/// Parameters of the resolved-rate loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ResolvedRateIk {
    /// Gain on the position error, 1/s.
    pub gain_position: f64,
    /// Gain on the orientation error, 1/s.
    pub gain_orientation: f64,
    /// Damping of the pseudo-inverse.
    pub damping: DampingSchedule,
    /// Integration step of [`ResolvedRateIk::solve`], s.
    pub dt: f64,
    /// Iterations before `solve` gives up.
    pub max_iterations: usize,
    /// Position error accepted as converged, m.
    pub tolerance_position: f64,
    /// Orientation error accepted as converged, rad.
    pub tolerance_orientation: f64,
}

impl Default for ResolvedRateIk {
    fn default() -> Self {
        Self {
            gain_position: 10.0,
            gain_orientation: 10.0,
            damping: DampingSchedule::default(),
            dt: 0.05,
            max_iterations: 500,
            tolerance_position: 1e-6,
            tolerance_orientation: 1e-6,
        }
    }
}

/// The pose error of the TCP: `[p_d − p; log(R_d Rᵀ)]`, in the base frame.
pub fn pose_error(target: &Isometry3<f64>, current: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = rotation_error(&target.rotation, &current.rotation);
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Outcome of [`ResolvedRateIk::solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Final free-joint vector.
    pub q: Vec<f64>,
    /// Whether both tolerances were met.
    pub converged: bool,
    /// Iterations used.
    pub iterations: usize,
    /// Final position error, m.
    pub position_error: f64,
    /// Final orientation error, rad.
    pub orientation_error: f64,
}

impl ResolvedRateIk {
    /// One control step: with FK already evaluated in `data` at the current
    /// joints, the joint velocities `q̇ = J⁺ (feedforward + K e)` towards
    /// `target`, scaled down uniformly if any joint would exceed its velocity
    /// limit. Writes `q̇` into `qdot`, returns the pose error and the solve
    /// info. Allocation-free.
    pub fn velocity(
        &self,
        chain: &Chain,
        data: &ChainData,
        jacobian: &mut Jacobian,
        target: &Isometry3<f64>,
        feedforward: &Vector6<f64>,
        qdot: &mut [f64],
    ) -> Result<(Vector6<f64>, DlsInfo), KinError> {
        let error = pose_error(target, &data.base_from_tcp());
        tcp_jacobian(chain, data, jacobian)?;
        let mut twist = *feedforward;
        for i in 0..3 {
            twist[i] += self.gain_position * error[i];
            twist[i + 3] += self.gain_orientation * error[i + 3];
        }
        let info = dls_solve(jacobian, chain.dof(), &twist, self.damping, qdot);
        scale_to_velocity_limits(chain, qdot);
        Ok((error, info))
    }

    /// Integrates the loop from `q_start` until the TCP reaches `target`
    /// within tolerance or `max_iterations` pass (then `converged` is false,
    /// e.g. for an unreachable pose). Joint positions are kept inside limits.
    pub fn solve(&self, chain: &Chain, q_start: &[f64], target: &Isometry3<f64>) -> Result<IkSolution, KinError> {
        chain.check_q(q_start, false)?;
        let mut data = ChainData::new(chain);
        let mut jac = Jacobian::zeros();
        let mut q = q_start.to_vec();
        chain.clamp_q(&mut q);
        let mut qdot = vec![0.0; chain.dof()];
        let mut error = Vector6::zeros();
        for it in 0..=self.max_iterations {
            forward_kinematics(chain, &mut data, &q)?;
            error = pose_error(target, &data.base_from_tcp());
            let (ep, eo) = (error.fixed_rows::<3>(0).norm(), error.fixed_rows::<3>(3).norm());
            if ep <= self.tolerance_position && eo <= self.tolerance_orientation {
                return Ok(IkSolution {
                    q,
                    converged: true,
                    iterations: it,
                    position_error: ep,
                    orientation_error: eo,
                });
            }
            if it == self.max_iterations {
                break;
            }
            tcp_jacobian(chain, &data, &mut jac)?;
            let mut twist = error;
            for i in 0..3 {
                twist[i] *= self.gain_position;
                twist[i + 3] *= self.gain_orientation;
            }
            dls_solve(&jac, chain.dof(), &twist, self.damping, &mut qdot);
            for (qi, vi) in q.iter_mut().zip(&qdot) {
                *qi += vi * self.dt;
            }
            chain.clamp_q(&mut q);
        }
        Ok(IkSolution {
            q,
            converged: false,
            iterations: self.max_iterations,
            position_error: error.fixed_rows::<3>(0).norm(),
            orientation_error: error.fixed_rows::<3>(3).norm(),
        })
    }
}

/// Scales `qdot` uniformly so that no free joint exceeds its velocity limit
/// (keeping the direction of motion in task space).
pub fn scale_to_velocity_limits(chain: &Chain, qdot: &mut [f64]) {
    let mut worst: f64 = 1.0;
    for (v, l) in qdot.iter().zip(chain.free_limits()) {
        worst = worst.max(v.abs() / l.velocity);
    }
    if worst > 1.0 {
        for v in qdot.iter_mut() {
            *v /= worst;
        }
    }
}

/// Linear TCP velocity at a point: `v = J_v q̇` (for checks and plots).
pub fn point_velocity(jacobian: &Jacobian, qdot: &[f64]) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    for (c, qd) in qdot.iter().enumerate() {
        v += jacobian.fixed_view::<3, 1>(0, c) * *qd;
    }
    v
}

/// Straight-line Cartesian path with a quintic (minimum-jerk) timing law:
/// position at time t of a move from `start` to `end` taking `duration` s,
/// and its velocity. Orientation is held at the start's.
pub fn straight_line(start: &Point3<f64>, end: &Point3<f64>, duration: f64, t: f64) -> (Point3<f64>, Vector3<f64>) {
    let tau = if duration > 0.0 { (t / duration).clamp(0.0, 1.0) } else { 1.0 };
    let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    let ds = if duration > 0.0 && t < duration && t > 0.0 {
        30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / duration
    } else {
        0.0
    };
    let d = end - start;
    (start + d * s, d * ds)
}
