//! The capsules that stand for the operator's body (section 5.2) and their radii.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use super::{FusedSkeleton, JointId};
use crate::shapes::Capsule;

/// The body parts modelled as capsules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[allow(missing_docs)]
pub enum Limb {
    Head,
    Torso,
    UpperArmLeft,
    ForearmLeft,
    HandLeft,
    UpperArmRight,
    ForearmRight,
    HandRight,
    ThighLeft,
    ShinLeft,
    ThighRight,
    ShinRight,
}

/// Number of capsules of a body.
pub const LIMB_COUNT: usize = 12;

impl Limb {
    /// Every limb, in the order of [`OperatorCapsules::capsules`].
    pub const ALL: [Limb; LIMB_COUNT] = [
        Self::Head,
        Self::Torso,
        Self::UpperArmLeft,
        Self::ForearmLeft,
        Self::HandLeft,
        Self::UpperArmRight,
        Self::ForearmRight,
        Self::HandRight,
        Self::ThighLeft,
        Self::ShinLeft,
        Self::ThighRight,
        Self::ShinRight,
    ];

    /// The two joints the capsule's axis joins.
    pub fn joints(self) -> (JointId, JointId) {
        use JointId as J;
        match self {
            Self::Head => (J::Neck, J::Head),
            Self::Torso => (J::SpineBase, J::SpineShoulder),
            Self::UpperArmLeft => (J::ShoulderLeft, J::ElbowLeft),
            Self::ForearmLeft => (J::ElbowLeft, J::WristLeft),
            Self::HandLeft => (J::WristLeft, J::HandTipLeft),
            Self::UpperArmRight => (J::ShoulderRight, J::ElbowRight),
            Self::ForearmRight => (J::ElbowRight, J::WristRight),
            Self::HandRight => (J::WristRight, J::HandTipRight),
            Self::ThighLeft => (J::HipLeft, J::KneeLeft),
            Self::ShinLeft => (J::KneeLeft, J::AnkleLeft),
            Self::ThighRight => (J::HipRight, J::KneeRight),
            Self::ShinRight => (J::KneeRight, J::AnkleRight),
        }
    }

    /// Whether the limb is part of an arm (ISO 13855 uses a higher approach
    /// speed for arms and hands).
    pub fn is_arm(self) -> bool {
        matches!(
            self,
            Self::UpperArmLeft
                | Self::ForearmLeft
                | Self::HandLeft
                | Self::UpperArmRight
                | Self::ForearmRight
                | Self::HandRight
        )
    }

    /// Short name (`forearm_left`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::Head => "head",
            Self::Torso => "torso",
            Self::UpperArmLeft => "upper_arm_left",
            Self::ForearmLeft => "forearm_left",
            Self::HandLeft => "hand_left",
            Self::UpperArmRight => "upper_arm_right",
            Self::ForearmRight => "forearm_right",
            Self::HandRight => "hand_right",
            Self::ThighLeft => "thigh_left",
            Self::ShinLeft => "shin_left",
            Self::ThighRight => "thigh_right",
            Self::ShinRight => "shin_right",
        }
    }
}

/// Radii of the operator's capsules, metres. The defaults are model values
/// for an adult of average build (half the typical limb breadth plus a
/// little clothing), not measurements; measure the operator for real use.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyProfile {
    /// Head (neck to head joint).
    pub head_radius_m: f64,
    /// Torso (spine base to spine shoulder).
    pub torso_radius_m: f64,
    /// Shoulder to elbow.
    pub upper_arm_radius_m: f64,
    /// Elbow to wrist.
    pub forearm_radius_m: f64,
    /// Wrist to hand tip.
    pub hand_radius_m: f64,
    /// Hip to knee.
    pub thigh_radius_m: f64,
    /// Knee to ankle.
    pub shin_radius_m: f64,
}

impl Default for BodyProfile {
    fn default() -> Self {
        Self {
            head_radius_m: 0.11,
            torso_radius_m: 0.17,
            upper_arm_radius_m: 0.06,
            forearm_radius_m: 0.05,
            hand_radius_m: 0.05,
            thigh_radius_m: 0.08,
            shin_radius_m: 0.06,
        }
    }
}

impl BodyProfile {
    /// The radius of a limb's capsule.
    pub fn radius(&self, limb: Limb) -> f64 {
        match limb {
            Limb::Head => self.head_radius_m,
            Limb::Torso => self.torso_radius_m,
            Limb::UpperArmLeft | Limb::UpperArmRight => self.upper_arm_radius_m,
            Limb::ForearmLeft | Limb::ForearmRight => self.forearm_radius_m,
            Limb::HandLeft | Limb::HandRight => self.hand_radius_m,
            Limb::ThighLeft | Limb::ThighRight => self.thigh_radius_m,
            Limb::ShinLeft | Limb::ShinRight => self.shin_radius_m,
        }
    }
}

/// The operator as capsules, in [`Limb::ALL`] order. A capsule whose end
/// joints are not both known is marked invalid and must not be used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorCapsules {
    /// Capsules in world coordinates.
    pub capsules: [Capsule; LIMB_COUNT],
    /// Whether each capsule was built from known joints.
    pub valid: [bool; LIMB_COUNT],
    /// Time of the skeleton the capsules come from, s.
    pub time_s: f64,
}

impl OperatorCapsules {
    /// No operator: every capsule invalid.
    pub fn none(time_s: f64) -> Self {
        Self {
            capsules: [Capsule::new(Point3::origin(), Point3::origin(), 0.0); LIMB_COUNT],
            valid: [false; LIMB_COUNT],
            time_s,
        }
    }

    /// The valid capsules with their limb.
    pub fn iter_valid(&self) -> impl Iterator<Item = (Limb, &Capsule)> + '_ {
        Limb::ALL.iter().zip(&self.capsules).zip(&self.valid).filter(|(_, v)| **v).map(|((l, c), _)| (*l, c))
    }

    /// Number of valid capsules.
    pub fn valid_count(&self) -> usize {
        self.valid.iter().filter(|v| **v).count()
    }
}

/// Builds the operator's capsules from a fused skeleton. Coincident joints
/// give a ball (a zero-length capsule), never NaN; a limb with a joint that
/// is not tracked, or a non-finite joint, is invalid.
pub fn body_capsules(skeleton: &FusedSkeleton, profile: &BodyProfile) -> OperatorCapsules {
    let mut out = OperatorCapsules::none(skeleton.time_s);
    for (k, limb) in Limb::ALL.iter().enumerate() {
        let (ja, jb) = limb.joints();
        let (a, b) = (skeleton.joint(ja), skeleton.joint(jb));
        let finite = a.coords.iter().chain(b.coords.iter()).all(|v| v.is_finite());
        let r = profile.radius(*limb);
        out.capsules[k] = Capsule::new(a, b, r);
        out.valid[k] = finite && r.is_finite() && r >= 0.0 && skeleton.is_known(ja) && skeleton.is_known(jb);
    }
    out
}
