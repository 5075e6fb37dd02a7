//! The Kinect V2 joints, their tracking states and one camera's skeleton frame.

use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

/// Number of joints of a Kinect V2 body.
pub const JOINT_COUNT: usize = 25;

/// The Kinect V2 joints, in the order (and with the values) of Microsoft's
/// `JointType` enumeration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[allow(missing_docs)]
pub enum JointId {
    SpineBase = 0,
    SpineMid,
    Neck,
    Head,
    ShoulderLeft,
    ElbowLeft,
    WristLeft,
    HandLeft,
    ShoulderRight,
    ElbowRight,
    WristRight,
    HandRight,
    HipLeft,
    KneeLeft,
    AnkleLeft,
    FootLeft,
    HipRight,
    KneeRight,
    AnkleRight,
    FootRight,
    SpineShoulder,
    HandTipLeft,
    ThumbLeft,
    HandTipRight,
    ThumbRight,
}

impl JointId {
    /// Every joint in `JointType` order.
    pub const ALL: [JointId; JOINT_COUNT] = [
        Self::SpineBase,
        Self::SpineMid,
        Self::Neck,
        Self::Head,
        Self::ShoulderLeft,
        Self::ElbowLeft,
        Self::WristLeft,
        Self::HandLeft,
        Self::ShoulderRight,
        Self::ElbowRight,
        Self::WristRight,
        Self::HandRight,
        Self::HipLeft,
        Self::KneeLeft,
        Self::AnkleLeft,
        Self::FootLeft,
        Self::HipRight,
        Self::KneeRight,
        Self::AnkleRight,
        Self::FootRight,
        Self::SpineShoulder,
        Self::HandTipLeft,
        Self::ThumbLeft,
        Self::HandTipRight,
        Self::ThumbRight,
    ];

    /// Position in the joint arrays (= Microsoft's `JointType` value).
    pub fn index(self) -> usize {
        self as usize
    }

    /// Microsoft's name of the joint (`JointType_<name>`).
    pub fn name(self) -> &'static str {
        match self {
            Self::SpineBase => "SpineBase",
            Self::SpineMid => "SpineMid",
            Self::Neck => "Neck",
            Self::Head => "Head",
            Self::ShoulderLeft => "ShoulderLeft",
            Self::ElbowLeft => "ElbowLeft",
            Self::WristLeft => "WristLeft",
            Self::HandLeft => "HandLeft",
            Self::ShoulderRight => "ShoulderRight",
            Self::ElbowRight => "ElbowRight",
            Self::WristRight => "WristRight",
            Self::HandRight => "HandRight",
            Self::HipLeft => "HipLeft",
            Self::KneeLeft => "KneeLeft",
            Self::AnkleLeft => "AnkleLeft",
            Self::FootLeft => "FootLeft",
            Self::HipRight => "HipRight",
            Self::KneeRight => "KneeRight",
            Self::AnkleRight => "AnkleRight",
            Self::FootRight => "FootRight",
            Self::SpineShoulder => "SpineShoulder",
            Self::HandTipLeft => "HandTipLeft",
            Self::ThumbLeft => "ThumbLeft",
            Self::HandTipRight => "HandTipRight",
            Self::ThumbRight => "ThumbRight",
        }
    }
}

/// How well a camera sees a joint (Kinect V2 `TrackingState`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum TrackingState {
    /// Not seen: the position is meaningless.
    NotTracked = 0,
    /// Estimated from the other joints (typically occluded).
    Inferred = 1,
    /// Seen directly.
    Tracked = 2,
}

impl TrackingState {
    /// The state from its SDK value 0, 1 or 2.
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::NotTracked),
            1 => Some(Self::Inferred),
            2 => Some(Self::Tracked),
            _ => None,
        }
    }

    /// The SDK value.
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// One body as one camera saw it at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkeletonFrame {
    /// Acquisition time, s.
    pub time_s: f64,
    /// Which camera (an index into the list of cameras).
    pub camera: u32,
    /// Joint positions in the camera's frame (metres), `JointType` order.
    pub joints: [Point3<f64>; JOINT_COUNT],
    /// Tracking state per joint.
    pub states: [TrackingState; JOINT_COUNT],
}

impl SkeletonFrame {
    /// A frame with every joint at the origin and not tracked.
    pub fn empty(time_s: f64, camera: u32) -> Self {
        Self {
            time_s,
            camera,
            joints: [Point3::origin(); JOINT_COUNT],
            states: [TrackingState::NotTracked; JOINT_COUNT],
        }
    }

    /// The position of one joint.
    pub fn joint(&self, id: JointId) -> Point3<f64> {
        self.joints[id.index()]
    }

    /// The tracking state of one joint.
    pub fn state(&self, id: JointId) -> TrackingState {
        self.states[id.index()]
    }

    /// The same frame with every joint moved by `to_from_this` (e.g.
    /// `world_from_camera`).
    pub fn transformed(&self, to_from_this: &Isometry3<f64>) -> Self {
        let mut out = *self;
        for p in out.joints.iter_mut() {
            *p = to_from_this * *p;
        }
        out
    }
}
