//! The operator model: skeleton frames from Kinect-class cameras, their fusion
//! into the world frame, the capsules that stand for the operator's body in
//! the arm's collision avoidance (section 5.2), and the CSV format of
//! skeleton recordings.
//!
//! - Joints follow the Kinect V2 SDK: 25 joints in the order of Microsoft's
//!   `JointType` enumeration, each with a `TrackingState` (`NotTracked` 0,
//!   `Inferred` 1, `Tracked` 2, the SDK's numeric values).
//! - Azure-Kinect-style 32-joint bodies (the order of `k4abt_joint_id_t`) map
//!   onto the 25 joints with [`from_azure_kinect`].
//! - Fusion ([`fuse`]): every camera has its `world_from_camera`; per joint
//!   the fresh observations of the best tracking state present are averaged
//!   with the state's weight, so a joint one camera only infers (occluded) is
//!   taken from a camera that tracks it; cameras whose frame is older than
//!   the limit are ignored.
//! - Capsules ([`body_capsules`]): head, torso, upper arms, forearms, hands,
//!   thighs and shins from joint pairs, radii from a [`BodyProfile`].
//!
//! CSV recordings: a header line, then one row per frame: `time_s`,
//! `camera`, then for each joint in order `<Name>_x`, `<Name>_y`, `<Name>_z`
//! (metres, in the camera frame) and `<Name>_state` (0, 1 or 2). Times never
//! decrease. [`read_csv`] reports the 1-based line of any error.
//!
//! The parts, each in its own module and re-exported here: the joint set,
//! its order and tracking states and one camera's frame (`joints`); the
//! Azure Kinect mapping (`azure`); the fusion of several cameras
//! (`fusion`); the body model's capsules and radii (`capsules`); the CSV
//! format (`csv`); the errors (`error`).

mod azure;
mod capsules;
mod csv;
mod error;
mod fusion;
mod joints;
#[cfg(test)]
mod tests;

pub use azure::{AZURE_JOINT_COUNT, AZURE_TO_KINECT_V2, AzureSource, azure_confidence_to_state, from_azure_kinect};
pub use capsules::{BodyProfile, LIMB_COUNT, Limb, OperatorCapsules, body_capsules};
pub use csv::{csv_header, read_csv, write_csv};
pub use error::SkeletonError;
pub use fusion::{FusedSkeleton, FusionParams, fuse};
pub use joints::{JOINT_COUNT, JointId, SkeletonFrame, TrackingState};
