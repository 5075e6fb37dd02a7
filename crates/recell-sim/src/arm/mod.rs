//! The arm simulation: the Franka FR3 working on the battery next to the
//! operator (sections 5.3.2 and 5.4.3), with the operator's skeleton seen by
//! Kinect-class cameras through the simulator's sensor models
//! ([`crate::sensor`]), fused, turned into capsules, and the arm driven by
//! `recell_arm`'s control law under its safety supervisor.

pub mod operator;
pub mod recorded;
pub mod run;
pub mod scenario;
pub mod sweep;

pub use recorded::{RecordedPeople, RecordingFit, RecordingView};
pub use run::{ArmMetrics, ArmRun, ArmRunError, ArmSample, Contact, ContactKind, RecordingStats, run, run_recorded};
pub use scenario::{ArmScenario, BUNDLED, PersonSpec, list};
