//! Mobile-base navigation with artificial potential fields and local
//! attractors (dissertation sections 4.2.2, 4.4, 5.3.1 and 5.4.1).
//!
//! - [`field`]: the goal attractor (eq. 4.1), Gaussian obstacle repulsors
//!   (eq. 4.2), local attractors (eq. 4.5), the workbench field (eq. 5.20) and
//!   their sum, each with value, gradient and Hessian.
//! - [`lambert`]: the Lambert W function, both real branches.
//! - [`angle`]: the direction angle of a vector (`atan2`) for the
//!   controllers' tick, within two units in the last place.
//! - [`analysis`]: active radii, the critical attractor strength α̃ and the
//!   placement constraints (eq. 4.3, 4.6, 4.8–4.15, corrected as in docs/errata.md).
//! - [`control`]: gradient tracking of a unicycle (eq. 4.17–4.19), its
//!   moving-person variant (eq. 5.26–5.28) and its workbench variant
//!   (eq. 5.22–5.25).
//!
//! All positions are metres in the world plane, angles radians, velocities
//! m/s and rad/s.
#![warn(missing_docs)]

pub mod analysis;
pub mod angle;
pub mod control;
pub mod field;
pub mod lambert;

pub use analysis::{ActiveRadius, ConstraintCheck, CriticalStrength, FieldReport, analyse};
pub use control::{
    GradientTracker, PersonAttractor, PersonAvoidance, PersonEstimate, PersonPrediction, PlanarTwist, Pose2,
    PredictiveLimit, Sense, TrackerParams, Workbench, WorkbenchParams,
};
pub use field::{Eval, Field, Goal, LocalAttractor, Repulsor, TableField};
