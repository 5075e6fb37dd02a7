//! Azure Kinect bodies (32 joints, `k4abt_joint_id_t`) mapped onto the 25 Kinect V2 joints.

use nalgebra::Point3;

use super::{JOINT_COUNT, SkeletonFrame, TrackingState};

/// Number of joints of an Azure Kinect body (`K4ABT_JOINT_COUNT`).
pub const AZURE_JOINT_COUNT: usize = 32;

/// Azure Kinect body-tracking joint indices (`k4abt_joint_id_t`).
pub(super) mod ids {
    pub const PELVIS: usize = 0;
    pub const SPINE_NAVEL: usize = 1;
    pub const NECK: usize = 3;
    pub const CLAVICLE_LEFT: usize = 4;
    pub const SHOULDER_LEFT: usize = 5;
    pub const ELBOW_LEFT: usize = 6;
    pub const WRIST_LEFT: usize = 7;
    pub const HAND_LEFT: usize = 8;
    pub const HANDTIP_LEFT: usize = 9;
    pub const THUMB_LEFT: usize = 10;
    pub const CLAVICLE_RIGHT: usize = 11;
    pub const SHOULDER_RIGHT: usize = 12;
    pub const ELBOW_RIGHT: usize = 13;
    pub const WRIST_RIGHT: usize = 14;
    pub const HAND_RIGHT: usize = 15;
    pub const HANDTIP_RIGHT: usize = 16;
    pub const THUMB_RIGHT: usize = 17;
    pub const HIP_LEFT: usize = 18;
    pub const KNEE_LEFT: usize = 19;
    pub const ANKLE_LEFT: usize = 20;
    pub const FOOT_LEFT: usize = 21;
    pub const HIP_RIGHT: usize = 22;
    pub const KNEE_RIGHT: usize = 23;
    pub const ANKLE_RIGHT: usize = 24;
    pub const FOOT_RIGHT: usize = 25;
    pub const HEAD: usize = 26;
}

/// Where a Kinect V2 joint comes from in an Azure Kinect body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AzureSource {
    /// The Azure joint with this index.
    Joint(usize),
    /// The midpoint of two Azure joints (state: the worse of the two).
    Midpoint(usize, usize),
}

/// The mapping from Azure Kinect's 32 joints onto Kinect V2's 25, in
/// `JointType` order. Kinect V2's `SpineMid` is taken from `SPINE_NAVEL`
/// and `SpineShoulder` (the top of the sternum, between the shoulders) as the
/// midpoint of the two clavicle joints; the chest, nose, eye and ear joints
/// have no Kinect V2 counterpart and are dropped.
pub const AZURE_TO_KINECT_V2: [AzureSource; JOINT_COUNT] = {
    use AzureSource::{Joint as J, Midpoint as M};
    use ids::*;
    [
        J(PELVIS),
        J(SPINE_NAVEL),
        J(NECK),
        J(HEAD),
        J(SHOULDER_LEFT),
        J(ELBOW_LEFT),
        J(WRIST_LEFT),
        J(HAND_LEFT),
        J(SHOULDER_RIGHT),
        J(ELBOW_RIGHT),
        J(WRIST_RIGHT),
        J(HAND_RIGHT),
        J(HIP_LEFT),
        J(KNEE_LEFT),
        J(ANKLE_LEFT),
        J(FOOT_LEFT),
        J(HIP_RIGHT),
        J(KNEE_RIGHT),
        J(ANKLE_RIGHT),
        J(FOOT_RIGHT),
        M(CLAVICLE_LEFT, CLAVICLE_RIGHT),
        J(HANDTIP_LEFT),
        J(THUMB_LEFT),
        J(HANDTIP_RIGHT),
        J(THUMB_RIGHT),
    ]
};

/// Azure Kinect's confidence level (`k4abt_joint_confidence_level_t`) as a
/// Kinect V2 tracking state: `NONE` (0) → not tracked, `LOW` (1, a joint
/// the SDK predicts because it is occluded) → inferred, `MEDIUM` (2) and
/// `HIGH` (3) → tracked. Unknown levels count as not tracked.
pub fn azure_confidence_to_state(level: u8) -> TrackingState {
    match level {
        1 => TrackingState::Inferred,
        2 | 3 => TrackingState::Tracked,
        _ => TrackingState::NotTracked,
    }
}

/// A Kinect V2 frame from an Azure Kinect body: `joints_m` in metres (the
/// Azure SDK reports millimetres: divide by 1000 first) and the SDK's
/// confidence level per joint.
pub fn from_azure_kinect(
    time_s: f64,
    camera: u32,
    joints_m: &[Point3<f64>; AZURE_JOINT_COUNT],
    confidence: &[u8; AZURE_JOINT_COUNT],
) -> SkeletonFrame {
    let mut frame = SkeletonFrame::empty(time_s, camera);
    for (k, source) in AZURE_TO_KINECT_V2.iter().enumerate() {
        let (p, state) = match *source {
            AzureSource::Joint(i) => (joints_m[i], azure_confidence_to_state(confidence[i])),
            AzureSource::Midpoint(i, j) => (
                nalgebra::center(&joints_m[i], &joints_m[j]),
                azure_confidence_to_state(confidence[i]).min(azure_confidence_to_state(confidence[j])),
            ),
        };
        frame.joints[k] = p;
        frame.states[k] = state;
    }
    frame
}
