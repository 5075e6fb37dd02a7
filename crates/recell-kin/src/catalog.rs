//! The robots of the dissertation, with their published parameters.
//!
//! - UR5 CB3: Table 4.3 (Universal Robots' standard DH parameters).
//! - UR5e: Table 3.2 (same convention).
//! - Franka FR3: Table 5.7 (Craig's modified DH, as Franka publishes it),
//!   flange 0.107 m after joint 7, TCP of eq. 5.1 (Franka Hand: −π/4 about z,
//!   0.1034 m along z), joint limits from Franka's FR3 datasheet (not the
//!   Panda's).
//!
//! The UR robots' TCP is their flange (`tool0`) unless a tool is attached
//! (e.g. [`rg2_tool`] for the gaze experiments).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};
use std::str::FromStr;

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Vector3};

use crate::chain::{DhConvention, JointLimits, translation_z};
use crate::{Chain, KinError};

/// A robot of the catalog.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Robot {
    /// Universal Robots UR5, CB3 series.
    Ur5,
    /// Universal Robots UR5e.
    Ur5e,
    /// Franka Research 3 with the Franka Hand.
    Fr3,
}

impl FromStr for Robot {
    type Err = KinError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "ur5" | "ur5-cb3" | "ur5cb3" => Ok(Self::Ur5),
            "ur5e" => Ok(Self::Ur5e),
            "fr3" | "franka" | "franka-fr3" => Ok(Self::Fr3),
            _ => Err(KinError::UnknownRobot(s.to_string())),
        }
    }
}

impl Robot {
    /// Every robot of the catalog.
    pub const ALL: [Robot; 3] = [Robot::Ur5, Robot::Ur5e, Robot::Fr3];

    /// Short name as the CLI takes it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ur5 => "ur5",
            Self::Ur5e => "ur5e",
            Self::Fr3 => "fr3",
        }
    }

    /// The chain.
    pub fn chain(self) -> Chain {
        match self {
            Self::Ur5 => ur5(),
            Self::Ur5e => ur5e(),
            Self::Fr3 => fr3(),
        }
    }

    /// The home configuration: for the UR5 the gaze experiments' home
    /// (−180°, −70°, −100°, −90°, 90°, 0°) of section 4.3.4, used for the UR5e
    /// too; for the FR3 Franka's "ready" pose (0, −π/4, 0, −3π/4, 0, π/2, π/4).
    pub fn home(self) -> Vec<f64> {
        match self {
            Self::Ur5 | Self::Ur5e => {
                [-180.0_f64, -70.0, -100.0, -90.0, 90.0, 0.0].iter().map(|d| d.to_radians()).collect()
            }
            Self::Fr3 => vec![0.0, -FRAC_PI_4, 0.0, -3.0 * FRAC_PI_4, 0.0, FRAC_PI_2, FRAC_PI_4],
        }
    }
}

/// UR joint limits: ±2π on every joint, 180°/s (UR5 CB3 and e-series data sheets).
fn ur_limits() -> [JointLimits; 6] {
    [JointLimits { lower: -TAU, upper: TAU, velocity: PI }; 6]
}

/// The UR5 CB3 (Table 4.3); TCP at the flange.
pub fn ur5() -> Chain {
    let rows = [
        (0.0, 0.089159, FRAC_PI_2),
        (-0.425, 0.0, 0.0),
        (-0.39225, 0.0, 0.0),
        (0.0, 0.10915, FRAC_PI_2),
        (0.0, 0.09465, -FRAC_PI_2),
        (0.0, 0.0823, 0.0),
    ];
    Chain::from_dh("ur5", DhConvention::Standard, &rows, &ur_limits()).expect("catalog chain is valid")
}

/// The UR5e (Table 3.2); TCP at the flange.
pub fn ur5e() -> Chain {
    let rows = [
        (0.0, 0.1625, FRAC_PI_2),
        (-0.425, 0.0, 0.0),
        (-0.3922, 0.0, 0.0),
        (0.0, 0.1333, FRAC_PI_2),
        (0.0, 0.0997, -FRAC_PI_2),
        (0.0, 0.0996, 0.0),
    ];
    Chain::from_dh("ur5e", DhConvention::Standard, &rows, &ur_limits()).expect("catalog chain is valid")
}

/// FR3 joint limits (Franka FR3 datasheet): positions in rad, velocities in rad/s.
pub const FR3_Q_MIN: [f64; 7] = [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159];
/// Upper position limits of the FR3.
pub const FR3_Q_MAX: [f64; 7] = [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159];
/// Velocity limits of the FR3.
pub const FR3_DQ_MAX: [f64; 7] = [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26];

/// The flange-to-TCP transform of the Franka Hand (eq. 5.1): a rotation of
/// −π/4 about z (the printed 0.707 is √2/2) and 0.1034 m along z.
pub fn franka_hand_tcp() -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(
        Translation3::new(0.0, 0.0, 0.1034),
        Rotation3::from_axis_angle(&Vector3::z_axis(), -FRAC_PI_4),
    )
}

/// The Franka FR3 (Table 5.7, modified DH), flange 0.107 m after joint 7,
/// TCP between the Franka Hand's fingertips (eq. 5.1).
pub fn fr3() -> Chain {
    let rows = [
        (0.0, 0.333, 0.0),
        (0.0, 0.0, -FRAC_PI_2),
        (0.0, 0.316, FRAC_PI_2),
        (0.0825, 0.0, FRAC_PI_2),
        (-0.0825, 0.384, -FRAC_PI_2),
        (0.0, 0.0, FRAC_PI_2),
        (0.088, 0.0, FRAC_PI_2),
    ];
    let limits: Vec<JointLimits> =
        (0..7).map(|i| JointLimits { lower: FR3_Q_MIN[i], upper: FR3_Q_MAX[i], velocity: FR3_DQ_MAX[i] }).collect();
    Chain::from_dh("fr3", DhConvention::Modified, &rows, &limits)
        .expect("catalog chain is valid")
        .with_flange(translation_z(0.107))
        .with_tool(franka_hand_tcp())
}

/// The OnRobot RG2 gripper as a tool for the UR robots (the gaze tests of
/// section 4.3): TCP between the fingertips, 0.195 m along the flange's z.
/// The length is a model value for the RG2 at its default finger
/// configuration; configure another if your fingers differ.
pub fn rg2_tool() -> IsometryMatrix3<f64> {
    translation_z(0.195)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ChainData, forward_kinematics};

    #[test]
    fn ur5_zero_pose_tcp() {
        let chain = ur5();
        let mut data = ChainData::new(&chain);
        forward_kinematics(&chain, &mut data, &[0.0; 6]).unwrap();
        let p = data.base_from_tcp().translation.vector;
        assert!((p - Vector3::new(-0.81725, -0.19145, -0.005491)).norm() < 1e-12, "{p}");
    }

    #[test]
    fn fr3_ready_pose_flange() {
        let chain = fr3();
        let mut data = ChainData::new(&chain);
        forward_kinematics(&chain, &mut data, &Robot::Fr3.home()).unwrap();
        let p = data.base_from_flange().translation.vector;
        // Franka documents the ready pose's flange at about (0.307, 0, 0.590).
        assert!((p - Vector3::new(0.307, 0.0, 0.590)).norm() < 2e-3, "{p}");
    }

    #[test]
    fn names_parse() {
        for r in Robot::ALL {
            assert_eq!(r.name().parse::<Robot>().unwrap(), r);
        }
        assert!("kuka".parse::<Robot>().is_err());
    }
}
