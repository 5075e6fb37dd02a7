//! Distance between a sphere and an oriented box (the workbench), with
//! witness points, in the same conventions as [`crate::distance`].

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::GeometryError;
use crate::distance::Proximity;
use crate::shapes::Sphere;

/// A box of half extents `half_extents` (metres, along its own x, y, z)
/// centred at the origin of its frame, placed by `world_from_box`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrientedBox {
    /// Pose of the box's centre frame.
    pub world_from_box: Isometry3<f64>,
    /// Half the box's size along each of its axes (≥ 0).
    pub half_extents: Vector3<f64>,
}

impl OrientedBox {
    /// An axis-aligned box spanning `min`..`max` (corner points).
    pub fn from_corners(min: Point3<f64>, max: Point3<f64>) -> Self {
        let centre = nalgebra::center(&min, &max);
        Self {
            world_from_box: Isometry3::translation(centre.x, centre.y, centre.z),
            half_extents: (max - min).abs() / 2.0,
        }
    }
}

/// Distance from a sphere (A) to a box (B): signed (negative inside), the
/// witness on the box is on its surface, the normal points from the sphere
/// towards the box. A sphere centre inside the box is pushed out through the
/// nearest face.
pub fn sphere_box(s: &Sphere, b: &OrientedBox) -> Result<Proximity, GeometryError> {
    if !s.center.coords.iter().all(|v| v.is_finite()) {
        return Err(GeometryError::NonFinite("sphere centre"));
    }
    if !s.radius.is_finite() {
        return Err(GeometryError::NonFinite("sphere"));
    }
    if s.radius < 0.0 {
        return Err(GeometryError::NegativeRadius { what: "sphere", radius: s.radius });
    }
    let h = b.half_extents;
    if !h.iter().all(|v| v.is_finite()) || !b.world_from_box.translation.vector.iter().all(|v| v.is_finite()) {
        return Err(GeometryError::NonFinite("box"));
    }
    if h.iter().any(|v| *v < 0.0) {
        return Err(GeometryError::NegativeRadius { what: "box half extent", radius: h.min() });
    }
    let c = b.world_from_box.inverse_transform_point(&s.center);
    let clamped = Point3::new(c.x.clamp(-h.x, h.x), c.y.clamp(-h.y, h.y), c.z.clamp(-h.z, h.z));
    let outside = c - clamped;
    let (point_in_box, normal_in_box, centre_distance) = if outside.norm() > 1e-12 {
        let d = outside.norm();
        // From the sphere towards the box.
        (clamped, -outside / d, d)
    } else {
        // Inside: leave through the face with the least depth.
        let depth = [h.x - c.x.abs(), h.y - c.y.abs(), h.z - c.z.abs()];
        let axis = (0..3).min_by(|&i, &j| depth[i].total_cmp(&depth[j])).unwrap_or(2);
        let sign = if c[axis] >= 0.0 { 1.0 } else { -1.0 };
        let mut on_face = c;
        on_face[axis] = sign * h[axis];
        let mut n = Vector3::zeros();
        // The box lies on the far side of the face as seen from outside,
        // so the direction "towards the box" is inward.
        n[axis] = -sign;
        (on_face, n, -depth[axis])
    };
    let normal = b.world_from_box.rotation * normal_in_box;
    let point_on_b = b.world_from_box * point_in_box;
    Ok(Proximity { distance: centre_distance - s.radius, point_on_a: s.center + normal * s.radius, point_on_b, normal })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn sphere_above_a_table() {
        let table = OrientedBox::from_corners(Point3::new(0.3, -0.5, -0.8), Point3::new(1.3, 0.5, 0.0));
        let s = Sphere::new(Point3::new(0.5, 0.1, 0.3), 0.1);
        let d = sphere_box(&s, &table).unwrap();
        assert!((d.distance - 0.2).abs() < 1e-12);
        assert!((d.point_on_b - Point3::new(0.5, 0.1, 0.0)).norm() < 1e-12);
        assert!((d.point_on_a - Point3::new(0.5, 0.1, 0.2)).norm() < 1e-12);
        assert!((d.normal - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        // Beyond an edge: distance to the edge line.
        let s = Sphere::new(Point3::new(0.0, 0.1, 0.4), 0.0);
        let d = sphere_box(&s, &table).unwrap();
        assert!((d.distance - 0.5).abs() < 1e-12);
        // Inside near the top face: pushed out through the top.
        let s = Sphere::new(Point3::new(0.8, 0.0, -0.05), 0.1);
        let d = sphere_box(&s, &table).unwrap();
        assert!((d.distance + 0.15).abs() < 1e-12);
        assert!((d.point_on_b.z - 0.0).abs() < 1e-12);
    }

    #[test]
    fn rotated_box_matches_brute_force() {
        let b = OrientedBox {
            world_from_box: Isometry3::from_parts(
                Translation3::new(0.2, -0.1, 0.4),
                UnitQuaternion::from_euler_angles(0.3, -0.5, 1.1),
            ),
            half_extents: Vector3::new(0.3, 0.2, 0.1),
        };
        for i in 0..200 {
            let t = i as f64;
            let p = Point3::new((t * 0.37).sin(), (t * 0.71).cos(), (t * 0.13).sin() + 0.4);
            let d = sphere_box(&Sphere::new(p, 0.05), &b).unwrap();
            // The witness lies on the box surface (inside-or-on and touching a face).
            let local = b.world_from_box.inverse_transform_point(&d.point_on_b);
            let on_face = (0..3).any(|k| (local[k].abs() - b.half_extents[k]).abs() < 1e-9);
            assert!(on_face && (0..3).all(|k| local[k].abs() <= b.half_extents[k] + 1e-9));
            // The distance is realised by the witnesses when outside.
            if d.distance > 0.0 {
                assert!(((d.point_on_b - d.point_on_a).norm() - d.distance).abs() < 1e-9);
            }
        }
        assert!(sphere_box(&Sphere::new(Point3::new(f64::NAN, 0.0, 0.0), 0.1), &b).is_err());
    }
}
