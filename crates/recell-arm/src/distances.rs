//! Distances between the robot's spheres and the operator's capsules (and
//! the table box), reduced to one minimum per link group with its witness
//! points (section 5.2: d_{L_i}, the minimum over the group's control points).

use nalgebra::{Point3, Vector3};
use recell_core::distance::sphere_capsule;
use recell_core::distance_box::{OrientedBox, sphere_box};
use recell_core::shapes::Sphere;
use recell_core::skeleton::OperatorCapsules;

use crate::{ArmError, SphereModel};

/// The closest approach of one link group to an obstacle set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupMinimum {
    /// Whether any obstacle was present (otherwise the rest is meaningless).
    pub valid: bool,
    /// Signed surface-to-surface distance, m (negative = contact).
    pub distance_m: f64,
    /// Index of the sphere (in the model's order) that realises it.
    pub sphere: usize,
    /// Index of the obstacle (capsule index in `Limb::ALL` order, 0 for the table).
    pub obstacle: usize,
    /// Witness point on the robot sphere's surface, world frame.
    pub point_on_robot: Point3<f64>,
    /// Witness point on the obstacle's surface, world frame.
    pub point_on_obstacle: Point3<f64>,
    /// Unit direction from the robot towards the obstacle, world frame.
    pub normal: Vector3<f64>,
}

impl GroupMinimum {
    /// No obstacle.
    pub const NONE: Self = Self {
        valid: false,
        distance_m: f64::INFINITY,
        sphere: 0,
        obstacle: 0,
        point_on_robot: Point3::new(0.0, 0.0, 0.0),
        point_on_obstacle: Point3::new(0.0, 0.0, 0.0),
        normal: Vector3::new(0.0, 0.0, 1.0),
    };
}

/// Per group, the minimum over its spheres and all valid capsules. `out`
/// has one slot per group (at least `model.group_count()`).
pub fn operator_minima(
    model: &SphereModel,
    spheres_world: &[Sphere],
    operator: &OperatorCapsules,
    out: &mut [GroupMinimum],
) -> Result<(), ArmError> {
    for slot in out.iter_mut().take(model.group_count()) {
        *slot = GroupMinimum::NONE;
    }
    for (i, (spec, sphere)) in model.spheres().iter().zip(spheres_world).enumerate() {
        let best = &mut out[spec.group - 1];
        for (k, cap) in operator.capsules.iter().enumerate() {
            if !operator.valid[k] {
                continue;
            }
            let p = sphere_capsule(sphere, cap)?;
            if p.distance < best.distance_m {
                *best = GroupMinimum {
                    valid: true,
                    distance_m: p.distance,
                    sphere: i,
                    obstacle: k,
                    point_on_robot: p.point_on_a,
                    point_on_obstacle: p.point_on_b,
                    normal: p.normal,
                };
            }
        }
    }
    Ok(())
}

/// Per group, the minimum distance to the table box.
pub fn box_minima(
    model: &SphereModel,
    spheres_world: &[Sphere],
    table: &OrientedBox,
    out: &mut [GroupMinimum],
) -> Result<(), ArmError> {
    for slot in out.iter_mut().take(model.group_count()) {
        *slot = GroupMinimum::NONE;
    }
    for (i, (spec, sphere)) in model.spheres().iter().zip(spheres_world).enumerate() {
        let p = sphere_box(sphere, table)?;
        let best = &mut out[spec.group - 1];
        if p.distance < best.distance_m {
            *best = GroupMinimum {
                valid: true,
                distance_m: p.distance,
                sphere: i,
                obstacle: 0,
                point_on_robot: p.point_on_a,
                point_on_obstacle: p.point_on_b,
                normal: p.normal,
            };
        }
    }
    Ok(())
}

/// The overall minimum of a set of group minima (an invalid minimum if none is valid).
pub fn overall(minima: &[GroupMinimum]) -> GroupMinimum {
    minima.iter().filter(|m| m.valid).fold(GroupMinimum::NONE, |a, m| if m.distance_m < a.distance_m { *m } else { a })
}
