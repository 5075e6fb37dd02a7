//! Errors of the kinematics routines.

use thiserror::Error;

/// What went wrong when building a chain or evaluating it.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KinError {
    /// The joint vector has the wrong length.
    #[error("expected {expected} joint values, got {got}")]
    WrongJointCount {
        /// Free joints of the chain.
        expected: usize,
        /// Values supplied.
        got: usize,
    },
    /// A joint value is NaN or infinite.
    #[error("joint {joint} is not a finite number ({value})")]
    NonFinite {
        /// 1-based joint number.
        joint: usize,
        /// The value.
        value: f64,
    },
    /// A joint value lies outside its limits.
    #[error("joint {joint} = {value:.6} is outside its limits [{lower:.6}, {upper:.6}]")]
    OutsideLimits {
        /// 1-based joint number.
        joint: usize,
        /// The value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A joint number does not exist or cannot be locked.
    #[error("invalid joint {joint}: {reason}")]
    InvalidJoint {
        /// 1-based joint number.
        joint: usize,
        /// Why.
        reason: String,
    },
    /// The chain has more joints than the fixed-size buffers hold.
    #[error("chain has {0} joints; at most {max} are supported", max = crate::MAX_DOF)]
    TooManyJoints(usize),
    /// A link index does not exist.
    #[error("link {link} does not exist (the chain has links 0..={last})")]
    InvalidLink {
        /// Requested link.
        link: usize,
        /// Last link index.
        last: usize,
    },
    /// The URDF could not be read or does not describe a serial chain.
    #[error("URDF: {0}")]
    Urdf(String),
    /// The robot name is not in the catalog.
    #[error("unknown robot '{0}' (known: ur5, ur5e, fr3)")]
    UnknownRobot(String),
}
