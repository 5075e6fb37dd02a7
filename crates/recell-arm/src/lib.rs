//! Arm collision avoidance with the operator (sections 5.2, 5.3.2, 5.4.3 of
//! the dissertation) and speed-and-separation monitoring after ISO/TS 15066.
//!
//! - [`spheres`]: the robot as spheres fixed to its links, grouped by link
//!   (the FR3's 15 spheres of Table 5.8 by default, any catalog chain from
//!   TOML).
//! - [`distances`]: every robot sphere against every operator capsule and
//!   the table box; per link group the minimum with its witness points.
//! - [`repulsion`]: the repulsive speed of eq. 5.12 in the form docs/errata.md ("Repulsive speed of the arm")
//!   gives (the printed eq. 5.8 is wrong).
//! - [`controller`]: the control law, eq. 5.5 + 5.11–5.15: resolved-rate
//!   tracking plus per-group repulsion through partial Jacobians and a damped
//!   pseudo-inverse, with joint velocity and position limits.
//! - [`task`]: the task cycle of 5.4.3 (home → above the bolt → wait →
//!   lift → home).
//! - [`ssm`] and [`supervisor`]: the protective separation distance with
//!   every term, and the supervisor that wraps every arm and base command.
//!
//! After construction nothing here allocates per tick
//! (`tests/no_alloc.rs` counts).
#![warn(missing_docs)]

pub mod controller;
pub mod distances;
pub mod error;
pub mod repulsion;
pub mod spheres;
pub mod ssm;
pub mod supervisor;
pub mod task;

pub use controller::{ArmCommand, ArmController, ArmInput, ControllerParams};
pub use distances::GroupMinimum;
pub use error::ArmError;
pub use repulsion::RepulsionParams;
pub use spheres::{SphereModel, SphereSpec};
pub use ssm::{HumanSpeedModel, SeparationTerms, SsmParams, StoppingModel};
pub use supervisor::{Decision, SafetySupervisor, StopReason, SupervisorParams, Verdict};
pub use task::{Phase, TaskCycle, TaskCycleParams};

/// Most link groups a sphere model may have; per-group buffers are sized by it.
pub const MAX_GROUPS: usize = recell_kin::MAX_DOF;

/// Most people besides the operator that the controller and the supervisor
/// follow at once.
pub const MAX_OTHERS: usize = 7;
