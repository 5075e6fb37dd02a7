//! Helpers around nalgebra's `Isometry3<f64>` for the `a_from_b` convention.

use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};

/// The homogeneous 4x4 matrix of a transform as row-major nested arrays (for
/// JSON output and for comparison with printed matrices).
pub fn to_rows(a_from_b: &Isometry3<f64>) -> [[f64; 4]; 4] {
    let m: Matrix4<f64> = a_from_b.to_homogeneous();
    let mut rows = [[0.0; 4]; 4];
    for (r, row) in rows.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    rows
}

/// A transform from a rotation matrix and a translation. The matrix is
/// re-orthonormalised, so slightly rounded inputs (0.707 for √2/2) still give
/// a proper rotation.
pub fn from_rotation_translation(rotation: &Matrix3<f64>, translation: Vector3<f64>) -> Isometry3<f64> {
    let rot = Rotation3::from_matrix(rotation);
    Isometry3::from_parts(Translation3::from(translation), UnitQuaternion::from_rotation_matrix(&rot))
}

/// The rotation vector (axis times angle, in the frame the rotations are
/// expressed in) that takes `from` onto `to`: `log(to · fromᵀ)`. This is the
/// orientation error on SO(3) used by closed-loop inverse kinematics; it is
/// well defined for every pair, with angle in [0, π].
pub fn rotation_error(to: &UnitQuaternion<f64>, from: &UnitQuaternion<f64>) -> Vector3<f64> {
    (to * from.inverse()).scaled_axis()
}

/// The transform as (x, y, z, roll, pitch, yaw), roll-pitch-yaw being the
/// extrinsic x-y-z angles (URDF convention), for human-readable output.
pub fn to_xyz_rpy(a_from_b: &Isometry3<f64>) -> [f64; 6] {
    let t = a_from_b.translation.vector;
    let (r, p, y) = a_from_b.rotation.euler_angles();
    [t.x, t.y, t.z, r, p, y]
}

/// A transform from (x, y, z) and roll-pitch-yaw (URDF convention).
pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_row_major() {
        let t = from_xyz_rpy([1.0, 2.0, 3.0], [0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let rows = to_rows(&t);
        assert!((rows[0][3] - 1.0).abs() < 1e-12);
        assert!((rows[1][3] - 2.0).abs() < 1e-12);
        assert!((rows[2][3] - 3.0).abs() < 1e-12);
        // Rz(90°): first column is +y.
        assert!((rows[1][0] - 1.0).abs() < 1e-12);
        assert!((rows[0][1] + 1.0).abs() < 1e-12);
        assert_eq!(rows[3], [0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn rounded_rotation_is_orthonormalised() {
        let m = Matrix3::new(0.707, 0.707, 0.0, -0.707, 0.707, 0.0, 0.0, 0.0, 1.0);
        let t = from_rotation_translation(&m, Vector3::zeros());
        let angle = t.rotation.angle();
        assert!((angle - std::f64::consts::FRAC_PI_4).abs() < 1e-9);
        // Rotation about -z.
        assert!(t.rotation.axis().unwrap().z < -0.999);
    }

    #[test]
    fn rotation_error_recovers_relative_rotation() {
        let a = UnitQuaternion::from_euler_angles(0.1, -0.4, 1.2);
        let delta = Vector3::new(0.3, -0.2, 0.5);
        let b = UnitQuaternion::from_scaled_axis(delta) * a;
        let e = rotation_error(&b, &a);
        assert!((e - delta).norm() < 1e-12);
    }

    #[test]
    fn rpy_round_trip() {
        let t = from_xyz_rpy([0.1, -0.2, 0.3], [0.4, -0.5, 0.6]);
        let v = to_xyz_rpy(&t);
        let back = from_xyz_rpy([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
        assert!((back.to_homogeneous() - t.to_homogeneous()).norm() < 1e-12);
    }
}
