//! Gradient-tracking controllers of a unicycle base (differential drive).
//!
//! - [`GradientTracker`] (eq. 4.17–4.19): heading along `−∇U`,
//!   `ω = K φ`, `v = min(a₀t, v₀, √(2a₀d))`, both saturated.
//! - [`PersonAvoidance`] (section 5.4.1): the same with a repulsor and a local
//!   attractor travelling with each person, `R_a = min(R_a, d_local-global)`
//!   (eq. 5.26), α = ratio · α̃ recomputed every tick, and the predictive
//!   speed limit of eq. 5.27–5.28 (as corrected in docs/errata.md,
//!   "Predictive speed limit of the base").
//! - [`Workbench`] (section 5.3.1): direction `λ_d = −∇U/‖∇U‖` (eq. 5.22),
//!   circumnavigation sense by the shorter arc around the table, escape from
//!   local minima along the tangent versor (eq. 5.23–5.25), and a final turn
//!   to the goal heading.
//!
//! Every controller is built once and then stepped with
//! `step(&mut self, input, dt)`; steps allocate nothing and perform no I/O.
//! A missing or stale pose (`None`) makes the base stop.

mod person;
mod predictive;
mod tracker;
mod workbench;

pub use person::{PersonAttractor, PersonAvoidance, PersonEstimate, PersonPrediction};
pub use predictive::PredictiveLimit;
pub use recell_core::planar::{PlanarTwist, Pose2, wrap_angle};
pub use tracker::{GradientTracker, TrackerParams};
pub use workbench::{Sense, Workbench, WorkbenchParams};
