//! The localisation chain of the cell (dissertation §5.1.4, eq. 5.2–5.4, and
//! §5.4.3, eq. 5.29), with every transform named `a_from_b` (`ᵃA_b`).
//!
//! Frames: `base` = the arm base (FR), `camera` = the RealSense (RS),
//! `marker` = one ArUco marker (AM), `pack` = the pack frame (the
//! dissertation's battery frame b), `object` = a component of the battery
//! pack (obj), `kinect` = the Kinect frame (K).

use nalgebra::Isometry3;

use crate::VisionError;
use crate::map::{MapPose, MarkerMap};

/// Eq. 5.2: `ᴬᴹA_obj = (ᵇA_AM)⁻¹ ᵇA_obj`, the object seen from a marker.
pub fn marker_from_object(pack_from_marker: &Isometry3<f64>, pack_from_object: &Isometry3<f64>) -> Isometry3<f64> {
    pack_from_marker.inverse() * pack_from_object
}

/// Eq. 5.3: `ᴿˢA_obj = ᴿˢA_AM ᴬᴹA_obj`, the object in the camera frame.
pub fn camera_from_object(camera_from_marker: &Isometry3<f64>, marker_from_object: &Isometry3<f64>) -> Isometry3<f64> {
    camera_from_marker * marker_from_object
}

/// Eq. 5.4: `ᶠᴿA_obj = ᶠᴿA_RS ᴿˢA_obj`, the object in the arm base frame.
pub fn base_from_object(base_from_camera: &Isometry3<f64>, camera_from_object: &Isometry3<f64>) -> Isometry3<f64> {
    base_from_camera * camera_from_object
}

/// Eq. 5.29: `ᶠᴿA_K = ᶠᴿA_RS ᴿˢA_AM ᴬᴹA_K`, the Kinect frame in the arm base
/// frame, from a marker whose pose relative to the Kinect frame is measured.
pub fn base_from_kinect(
    base_from_camera: &Isometry3<f64>,
    camera_from_marker: &Isometry3<f64>,
    marker_from_kinect: &Isometry3<f64>,
) -> Isometry3<f64> {
    base_from_camera * camera_from_marker * marker_from_kinect
}

/// An object located through the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Located {
    /// The object's name in the map.
    pub name: String,
    /// `ᴿˢA_obj`.
    pub camera_from_object: Isometry3<f64>,
    /// `ᶠᴿA_obj`.
    pub base_from_object: Isometry3<f64>,
}

/// Locates a map object from the map's pose in the camera: with
/// `ᴿˢA_b` from all markers, `ᴿˢA_obj = ᴿˢA_b ᵇA_obj`, which equals eq. 5.3
/// for every single marker (`ᴿˢA_AM = ᴿˢA_b ᵇA_AM`), then eq. 5.4.
pub fn locate(
    map: &MarkerMap,
    map_pose: &MapPose,
    base_from_camera: &Isometry3<f64>,
    object: &str,
) -> Result<Located, VisionError> {
    let obj = map.object(object).ok_or_else(|| VisionError::InvalidField {
        field: "object".into(),
        reason: format!(
            "'{object}' is not in the map (objects: {})",
            map.objects.iter().map(|o| o.name.as_str()).collect::<Vec<_>>().join(", ")
        ),
    })?;
    let cam_obj = map_pose.camera_from_pack * obj.pack_from_object;
    Ok(Located {
        name: obj.name.clone(),
        camera_from_object: cam_obj,
        base_from_object: base_from_object(base_from_camera, &cam_obj),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
    use std::f64::consts::FRAC_PI_2;

    /// Worked by hand: the marker sits 0.5 m along the pack's x, turned
    /// 90° about z; the bolt is at (0.5, 0.2, 0) in the pack frame, so it
    /// is 0.2 m along the marker's −x … (see the comments per step).
    #[test]
    fn chain_on_a_hand_built_example() {
        let pack_from_marker = Isometry3::from_parts(
            Translation3::new(0.5, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2),
        );
        let pack_from_object = Isometry3::translation(0.5, 0.2, 0.0);
        // Marker axes in the pack: x_m = y_b, y_m = −x_b. The bolt is
        // 0.2 m along y_b from the marker, i.e. 0.2 m along x_m.
        let m_obj = marker_from_object(&pack_from_marker, &pack_from_object);
        assert!((m_obj.translation.vector - Vector3::new(0.2, 0.0, 0.0)).norm() < 1e-12);
        // The camera sees the marker 1 m ahead (z), marker axes = camera axes.
        let camera_from_marker = Isometry3::translation(0.0, 0.0, 1.0);
        let c_obj = camera_from_object(&camera_from_marker, &m_obj);
        assert!((c_obj.translation.vector - Vector3::new(0.2, 0.0, 1.0)).norm() < 1e-12);
        // The camera is 0.3 m above the base looking along the base's x:
        // camera z = base x, camera x = −base y, camera y = −base z.
        let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
            0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
        ));
        let base_from_camera =
            Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.3), UnitQuaternion::from_rotation_matrix(&rot));
        let b_obj = base_from_object(&base_from_camera, &c_obj);
        // Camera point (0.2, 0, 1) → base (1, −0.2, 0.3).
        assert!((b_obj.translation.vector - Vector3::new(1.0, -0.2, 0.3)).norm() < 1e-12);
        assert!((b_obj * Point3::origin() - Point3::new(1.0, -0.2, 0.3)).norm() < 1e-12);
        // Eq. 5.29 with the Kinect frame 0.1 m behind the marker (−z).
        let b_k = base_from_kinect(&base_from_camera, &camera_from_marker, &Isometry3::translation(0.0, 0.0, -0.1));
        // Camera point (0, 0, 0.9) → base (0.9, 0, 0.3).
        assert!((b_k.translation.vector - Vector3::new(0.9, 0.0, 0.3)).norm() < 1e-12);
    }
}
