//! The cell's transforms: the pack, the arm and the marker camera on the
//! base, the base on the floor.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use recell_nav::Pose2;

use super::Cell;

/// An isometry from a position and roll, pitch, yaw (radians).
pub fn iso(xyz: [f64; 3], rpy_rad: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy_rad[0], rpy_rad[1], rpy_rad[2]),
    )
}

impl Cell {
    /// `world_from_pack`.
    pub fn world_from_pack(&self) -> Isometry3<f64> {
        let p = self.file.workbench.pack_origin_in_world_m;
        Isometry3::translation(p[0], p[1], p[2])
    }

    /// `base_from_arm`: the arm base on the mobile base.
    pub fn base_from_arm(&self) -> Isometry3<f64> {
        let p = self.file.robot.arm_mount_m;
        Isometry3::translation(p[0], p[1], p[2])
    }

    /// `base_from_camera` of the marker camera (as calibrated).
    pub fn base_from_camera(&self) -> Isometry3<f64> {
        let c = &self.file.robot.camera;
        // Camera axes: x right (−y of the base), y down (−z), z forward (+x).
        let look_forward = UnitQuaternion::from_basis_unchecked(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
        let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), c.pitch_down_deg.to_radians());
        Isometry3::from_parts(
            Translation3::new(c.position_m[0], c.position_m[1], c.position_m[2]),
            pitch * look_forward,
        )
    }

    /// The robot's start pose.
    pub fn robot_start(&self) -> Pose2 {
        let s = self.file.robot.start;
        Pose2::new(s[0], s[1], s[2].to_radians())
    }
}

/// The base pose as a 3-D isometry on the floor.
pub fn world_from_base(pose: &Pose2) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(pose.position.x, pose.position.y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), pose.heading_rad),
    )
}
