//! Serial-chain kinematics.
//!
//! A [`Chain`] is the immutable model (joints from DH tables in either
//! convention or from URDF, a fixed flange and tool, joint limits, locked
//! joints). A [`ChainData`] holds every buffer a computation needs; after it is
//! built, [`forward_kinematics`], [`point_jacobian`] and the damped solve
//! allocate nothing, so they can run in a 1 kHz loop.
//!
//! Frames: `base` is the chain's base frame, `link i` the frame moved by
//! joint i (1-based, as the DH tables number them), `flange` and `tcp` the
//! fixed frames after the last joint.
#![warn(missing_docs)]

pub mod catalog;
pub mod chain;
pub mod dls;
pub mod error;
pub mod fk;
pub mod ik;
pub mod rnea;
pub mod urdf;

pub use catalog::{Robot, fr3, ur5, ur5e};
pub use chain::{Chain, DhConvention, Joint, JointGeometry, JointKind, JointLimits, MAX_DOF};
pub use dls::{DampingSchedule, dls_solve, dls_solve_constant};
pub use error::KinError;
pub use fk::{ChainData, Jacobian, forward_kinematics, point_jacobian, tcp_jacobian};
pub use ik::{IkSolution, ResolvedRateIk};
