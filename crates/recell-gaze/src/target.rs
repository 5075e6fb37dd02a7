//! From an OpenFace sample to a target point on the work plane, in the robot
//! base frame.
//!
//! Two mappings, as in section 4.3:
//!
//! - [`GazeRayMapping`] (the experiments of 4.3.4): the gaze ray starts at the
//!   head position and points along the mean of the two eyes' gaze vectors,
//!   both in OpenFace's camera frame (x right, y down, z forward). The
//!   camera-to-robot calibration `base_from_camera` carries it into the base
//!   frame, where it is intersected with the horizontal plane `z = plane_z`.
//! - [`AngleMapping`] (the sphere test of 4.3.2): position linear in
//!   `gaze_angle_x`, `gaze_angle_y`, with configured gains.
//!
//! Either way the target is lifted to the height the TCP keeps (`tcp_z`):
//! the robot moves in the xy plane at fixed z.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::openface::GazeSample;

/// The gaze point of one sample, or why there is none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GazeTarget {
    /// Where the operator looks, lifted to the TCP height, base frame.
    Point(Point3<f64>),
    /// The ray does not meet the plane in front of the operator (looking up
    /// or parallel): the gaze is away from the work plane.
    Away,
}

/// Gaze ray intersected with a horizontal plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GazeRayMapping {
    /// Pose of the camera (OpenFace's frame) in the robot base frame.
    pub base_from_camera: Isometry3<f64>,
    /// Height of the plane the operator looks at (the work surface), base frame, m.
    pub plane_z: f64,
    /// Height at which the TCP moves, base frame, m.
    pub tcp_z: f64,
    /// Rays meeting the plane farther than this from the head are `Away`, m.
    pub max_range_m: f64,
}

impl GazeRayMapping {
    /// The gaze point for one sample; `Away` for a sample without head
    /// pose (a file written without `-pose` has no ray origin).
    pub fn target(&self, sample: &GazeSample) -> GazeTarget {
        let Some(head) = sample.head else { return GazeTarget::Away };
        let direction_in_camera = sample.gaze_0_in_camera + sample.gaze_1_in_camera;
        self.target_from_ray(&Point3::from(head.position_in_camera_m), &direction_in_camera)
    }

    /// The gaze point of a ray given in the camera frame (direction need not
    /// be unit).
    pub fn target_from_ray(&self, origin_in_camera: &Point3<f64>, direction_in_camera: &Vector3<f64>) -> GazeTarget {
        let norm = direction_in_camera.norm();
        if !norm.is_finite() || norm <= 1e-9 {
            return GazeTarget::Away;
        }
        let origin = self.base_from_camera * origin_in_camera;
        let direction = self.base_from_camera.rotation * (direction_in_camera / norm);
        // The ray must go towards the plane: o.z + s d.z = plane_z, s > 0.
        if direction.z.abs() < 1e-9 {
            return GazeTarget::Away;
        }
        let s = (self.plane_z - origin.z) / direction.z;
        if s.is_nan() || s <= 0.0 || s > self.max_range_m {
            return GazeTarget::Away;
        }
        let hit = origin + direction * s;
        GazeTarget::Point(Point3::new(hit.x, hit.y, self.tcp_z))
    }
}

/// Position linear in the gaze angles (the dissertation's sphere test):
/// `x = x₀ + gain_x · gaze_angle_x`, `y = y₀ + gain_y · gaze_angle_y`,
/// `z = tcp_z`. The gains carry the sign: with the camera facing the
/// operator, gaze to the operator's right (positive `gaze_angle_x`) moves the
/// target the way the set-up's axes say.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AngleMapping {
    /// Target for zero gaze angles, base frame (x, y), m.
    pub origin_xy: [f64; 2],
    /// Metres of x per radian of `gaze_angle_x`.
    pub gain_x_m_per_rad: f64,
    /// Metres of y per radian of `gaze_angle_y`.
    pub gain_y_m_per_rad: f64,
    /// Height at which the TCP moves, m.
    pub tcp_z: f64,
}

impl AngleMapping {
    /// The target for one sample.
    pub fn target(&self, sample: &GazeSample) -> GazeTarget {
        let a = sample.gaze_angle_rad;
        GazeTarget::Point(Point3::new(
            self.origin_xy[0] + self.gain_x_m_per_rad * a.x,
            self.origin_xy[1] + self.gain_y_m_per_rad * a.y,
            self.tcp_z,
        ))
    }
}

/// Position linear in the gaze angles with a full 2×2 gain matrix:
/// `[x, y] = origin_xy + G [gaze_angle_x, gaze_angle_y]`, `z = tcp_z`.
/// [`AngleMapping`] is the diagonal case (the sphere test's x from the
/// horizontal angle, y from the vertical one); with the camera facing the
/// operator across the bench, the horizontal angle moves the target along
/// the base y axis and the vertical one along x, which needs the
/// off-diagonal terms ([`SetupGeometry::angle_mapping`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearAngleMapping {
    /// Target for zero gaze angles, base frame (x, y), m.
    pub origin_xy: [f64; 2],
    /// `G`: row 0 gives x, row 1 gives y; column 0 multiplies
    /// `gaze_angle_x`, column 1 `gaze_angle_y`; m/rad.
    pub gains_m_per_rad: [[f64; 2]; 2],
    /// Height at which the TCP moves, m.
    pub tcp_z: f64,
}

impl LinearAngleMapping {
    /// The target for one sample.
    pub fn target(&self, sample: &GazeSample) -> GazeTarget {
        let a = sample.gaze_angle_rad;
        let g = &self.gains_m_per_rad;
        GazeTarget::Point(Point3::new(
            self.origin_xy[0] + g[0][0] * a.x + g[0][1] * a.y,
            self.origin_xy[1] + g[1][0] * a.x + g[1][1] * a.y,
            self.tcp_z,
        ))
    }

    /// Checks that every value is finite.
    pub fn validate(&self) -> Result<(), crate::GazeError> {
        let values = [
            self.origin_xy[0],
            self.origin_xy[1],
            self.gains_m_per_rad[0][0],
            self.gains_m_per_rad[0][1],
            self.gains_m_per_rad[1][0],
            self.gains_m_per_rad[1][1],
            self.tcp_z,
        ];
        if values.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(crate::GazeError::BadConfig { field: "angle mapping", reason: "every value must be finite".into() })
        }
    }
}

impl From<AngleMapping> for LinearAngleMapping {
    fn from(m: AngleMapping) -> Self {
        Self {
            origin_xy: m.origin_xy,
            gains_m_per_rad: [[m.gain_x_m_per_rad, 0.0], [0.0, m.gain_y_m_per_rad]],
            tcp_z: m.tcp_z,
        }
    }
}

/// The geometry of the dissertation's set-up (4.3.1), in the UR5 base
/// frame: the robot on the bench (bench surface `z = 0`), its work side
/// towards −x (the home pose's TCP is at x ≈ −0.38 m); the camera on the
/// bench 1.3 m from the base, facing the operator; the operator 0.8 m beyond
/// the camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SetupGeometry {
    /// Camera distance from the robot base along −x, m (1.3 in 4.3.1).
    pub camera_distance_m: f64,
    /// Camera lens height above the bench, m.
    pub camera_height_m: f64,
    /// Operator's eyes distance from the camera along −x, m (0.8 in 4.3.1).
    pub operator_distance_m: f64,
    /// Operator's eye height above the bench, m.
    pub eye_height_m: f64,
    /// Height at which the TCP moves, m (the home pose's TCP height with the RG2).
    pub tcp_z: f64,
}

impl Default for SetupGeometry {
    /// 4.3.1's distances; the heights are our model of a standing operator at
    /// a bench (the text gives none): camera lens 0.15 m, eyes 0.7 m above it.
    fn default() -> Self {
        Self { camera_distance_m: 1.3, camera_height_m: 0.15, operator_distance_m: 0.8, eye_height_m: 0.7, tcp_z: 0.30 }
    }
}

impl SetupGeometry {
    /// Camera position in the base frame.
    pub fn camera_in_base(&self) -> Point3<f64> {
        Point3::new(-self.camera_distance_m, 0.0, self.camera_height_m)
    }

    /// Operator's eye midpoint in the base frame.
    pub fn eyes_in_base(&self) -> Point3<f64> {
        Point3::new(-(self.camera_distance_m + self.operator_distance_m), 0.0, self.eye_height_m)
    }

    /// The camera pose: optical axis (z) on the operator's eyes, image y
    /// pointing down as far as that allows.
    pub fn base_from_camera(&self) -> Isometry3<f64> {
        let camera = self.camera_in_base();
        let z = (self.eyes_in_base() - camera).normalize();
        let down = -Vector3::z();
        let y = (down - z * z.dot(&down)).normalize();
        let x = y.cross(&z);
        let rotation = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
        Isometry3::from_parts(Translation3::from(camera.coords), UnitQuaternion::from_rotation_matrix(&rotation))
    }

    /// The angle mapping that agrees with the ray mapping to first order
    /// about the bench point `centre_xy` (seen from the nominal eye
    /// position): the gains are the derivatives of the ray's bench point
    /// with respect to OpenFace's two gaze angles, by central differences,
    /// and the origin puts `centre_xy` at the angles it is seen under. A
    /// calibration of the sphere test's mapping for this set-up.
    pub fn angle_mapping(&self, centre_xy: [f64; 2]) -> LinearAngleMapping {
        let ray = self.ray_mapping();
        let camera_from_base = ray.base_from_camera.inverse();
        let eyes = camera_from_base * self.eyes_in_base();
        let centre = Point3::new(centre_xy[0], centre_xy[1], ray.plane_z);
        let d = camera_from_base.rotation * (centre - self.eyes_in_base());
        let a0 = [d.x.atan2(-d.z), d.y.atan2(-d.z)];
        let hit = |ax: f64, ay: f64| {
            let direction = Vector3::new(ax.tan(), ay.tan(), -1.0);
            match ray.target_from_ray(&eyes, &direction) {
                GazeTarget::Point(p) => [p.x, p.y],
                GazeTarget::Away => [f64::NAN, f64::NAN],
            }
        };
        let h = 1e-4;
        let mut gains = [[0.0; 2]; 2];
        for (axis, delta) in [[h, 0.0], [0.0, h]].iter().enumerate() {
            let plus = hit(a0[0] + delta[0], a0[1] + delta[1]);
            let minus = hit(a0[0] - delta[0], a0[1] - delta[1]);
            for row in 0..2 {
                gains[row][axis] = (plus[row] - minus[row]) / (2.0 * h);
            }
        }
        let origin_xy = [0, 1].map(|row| centre_xy[row] - gains[row][0] * a0[0] - gains[row][1] * a0[1]);
        LinearAngleMapping { origin_xy, gains_m_per_rad: gains, tcp_z: self.tcp_z }
    }

    /// The ray mapping for this set-up, looking at the bench (`z = 0`).
    pub fn ray_mapping(&self) -> GazeRayMapping {
        GazeRayMapping { base_from_camera: self.base_from_camera(), plane_z: 0.0, tcp_z: self.tcp_z, max_range_m: 5.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A confident sample, eyes 0.8 m before the camera looking into it,
    /// with OpenFace's gaze angles (x, y).
    fn looking_ahead_with_angles(x: f64, y: f64) -> crate::openface::GazeSample {
        crate::openface::GazeSample {
            frame: 1,
            face_id: 0,
            timestamp_s: 0.0,
            confidence: 0.98,
            gaze_0_in_camera: -Vector3::z(),
            gaze_1_in_camera: -Vector3::z(),
            gaze_angle_rad: nalgebra::Vector2::new(x, y),
            head: Some(crate::openface::HeadPose {
                position_in_camera_m: Vector3::new(0.0, 0.0, 0.8),
                rotation_rad: Vector3::zeros(),
            }),
            eye_centres_in_camera_m: None,
            au45_intensity: None,
            au45_present: None,
        }
    }

    #[test]
    fn camera_frame_is_right_handed_and_faces_the_operator() {
        let g = SetupGeometry::default();
        let pose = g.base_from_camera();
        let r = pose.rotation.to_rotation_matrix();
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        // The eyes are straight ahead of the camera.
        let eyes_in_camera = pose.inverse() * g.eyes_in_base();
        assert!(eyes_in_camera.x.abs() < 1e-12 && eyes_in_camera.y.abs() < 1e-12 && eyes_in_camera.z > 0.0);
        // Image x (right) is +y of the base: the camera looks along −x.
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-12);
    }

    #[test]
    fn angle_mapping_is_linear_in_the_gaze_angles() {
        let mapping =
            AngleMapping { origin_xy: [-0.55, 0.0], gain_x_m_per_rad: -1.6, gain_y_m_per_rad: 2.0, tcp_z: 0.3 };
        let sample = looking_ahead_with_angles(0.1, -0.05);
        assert_eq!(mapping.target(&sample), GazeTarget::Point(Point3::new(-0.55 - 0.16, -0.1, 0.3)));
    }

    #[test]
    fn linear_angle_mapping_from_the_geometry_matches_the_ray_near_its_centre() {
        use crate::openface::GazeSample;
        use nalgebra::Vector2;
        let g = SetupGeometry::default();
        let centre = [-0.575, 0.0];
        let linear = g.angle_mapping(centre);
        let ray = g.ray_mapping();
        let camera_from_base = ray.base_from_camera.inverse();
        let eyes = camera_from_base * g.eyes_in_base();
        // The horizontal angle moves the target along base y, the vertical along x.
        let [[gxx, gxy], [gyx, gyy]] = linear.gains_m_per_rad;
        assert!(gxx.abs() < 1e-6 && gyy.abs() < 1e-6, "{linear:?}");
        assert!(gyx > 0.5 && gxy < -0.5, "gaze right → +y, gaze down → nearer the operator (−x): {linear:?}");
        for (point, tolerance) in [(centre, 1e-9), ([-0.60, 0.03], 0.01), ([-0.45, -0.2], 0.08)] {
            let d = camera_from_base.rotation * (Point3::new(point[0], point[1], 0.0) - g.eyes_in_base());
            let sample = GazeSample {
                frame: 1,
                face_id: 0,
                timestamp_s: 0.0,
                confidence: 0.98,
                gaze_0_in_camera: d.normalize(),
                gaze_1_in_camera: d.normalize(),
                gaze_angle_rad: Vector2::new(d.x.atan2(-d.z), d.y.atan2(-d.z)),
                head: Some(crate::openface::HeadPose {
                    position_in_camera_m: eyes.coords,
                    rotation_rad: Vector3::zeros(),
                }),
                eye_centres_in_camera_m: None,
                au45_intensity: None,
                au45_present: None,
            };
            let GazeTarget::Point(p) = linear.target(&sample) else { panic!("angle mapping is never away") };
            assert!((p.x - point[0]).hypot(p.y - point[1]) < tolerance, "{point:?} → {p}");
            assert_eq!(p.z, g.tcp_z);
        }
        // The diagonal mapping of the sphere test is a special case.
        let diagonal =
            AngleMapping { origin_xy: [0.1, 0.2], gain_x_m_per_rad: 2.0, gain_y_m_per_rad: -3.0, tcp_z: 0.3 };
        let as_linear = LinearAngleMapping::from(diagonal);
        let sample = looking_ahead_with_angles(0.05, 0.1);
        assert_eq!(as_linear.target(&sample), diagonal.target(&sample));
        assert!(as_linear.validate().is_ok());
        assert!(LinearAngleMapping { tcp_z: f64::NAN, ..as_linear }.validate().is_err());
    }

    #[test]
    fn ray_through_a_bench_point_hits_it() {
        let g = SetupGeometry::default();
        let mapping = g.ray_mapping();
        let point = Point3::new(-0.55, 0.2, 0.0);
        let camera_from_base = mapping.base_from_camera.inverse();
        let eyes = camera_from_base * g.eyes_in_base();
        let dir = camera_from_base * (point - g.eyes_in_base());
        match mapping.target_from_ray(&eyes, &(dir * 3.0)) {
            GazeTarget::Point(p) => assert!((p - Point3::new(-0.55, 0.2, g.tcp_z)).norm() < 1e-12, "{p}"),
            GazeTarget::Away => panic!("missed"),
        }
        // Looking up never meets the bench.
        let up = camera_from_base.rotation * Vector3::new(0.3, 0.0, 0.2);
        assert_eq!(mapping.target_from_ray(&eyes, &up), GazeTarget::Away);
        assert_eq!(mapping.target_from_ray(&eyes, &Vector3::new(f64::NAN, 0.0, 1.0)), GazeTarget::Away);
    }
}
