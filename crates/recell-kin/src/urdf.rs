//! Serial chains from URDF files (read with `urdf-rs`), so users can bring
//! another arm.
//!
//! The chain runs from a root link to a tip link along the URDF's joints.
//! Fixed joints are folded into the next moving joint's origin; fixed joints
//! after the last moving joint become the flange transform. Revolute,
//! continuous and prismatic joints are supported.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Unit, Vector3};

use crate::chain::{Joint, JointGeometry, JointKind, JointLimits};
use crate::{Chain, KinError};

fn origin(pose: &urdf_rs::Pose) -> IsometryMatrix3<f64> {
    IsometryMatrix3::from_parts(
        Translation3::new(pose.xyz[0], pose.xyz[1], pose.xyz[2]),
        Rotation3::from_euler_angles(pose.rpy[0], pose.rpy[1], pose.rpy[2]),
    )
}

/// Reads a URDF file and builds the chain from `root` to `tip` (link names).
/// With `None`, the root is the link that is no joint's child and the tip the
/// end of the single path from it (the URDF must then be a serial chain).
pub fn chain_from_urdf_file(path: &Path, root: Option<&str>, tip: Option<&str>) -> Result<Chain, KinError> {
    let text = std::fs::read_to_string(path).map_err(|e| KinError::Urdf(format!("{}: {e}", path.display())))?;
    chain_from_urdf_str(&text, root, tip).map_err(|e| match e {
        KinError::Urdf(m) => KinError::Urdf(format!("{}: {m}", path.display())),
        other => other,
    })
}

/// Builds a chain from URDF text; see [`chain_from_urdf_file`].
pub fn chain_from_urdf_str(text: &str, root: Option<&str>, tip: Option<&str>) -> Result<Chain, KinError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| KinError::Urdf(e.to_string()))?;
    let by_child: HashMap<&str, &urdf_rs::Joint> = robot.joints.iter().map(|j| (j.child.link.as_str(), j)).collect();
    let root_name = match root {
        Some(r) => r.to_string(),
        None => robot
            .links
            .iter()
            .find(|l| !by_child.contains_key(l.name.as_str()))
            .map(|l| l.name.clone())
            .ok_or_else(|| KinError::Urdf("no root link (every link is a child)".into()))?,
    };
    let tip_name = match tip {
        Some(t) => t.to_string(),
        None => {
            // Follow the unique child joint from the root.
            let mut link = root_name.clone();
            loop {
                let children: Vec<_> = robot.joints.iter().filter(|j| j.parent.link == link).collect();
                match children.len() {
                    0 => break link,
                    1 => link = children[0].child.link.clone(),
                    _ => {
                        return Err(KinError::Urdf(format!(
                            "link '{link}' has {} child joints; name the tip link",
                            children.len()
                        )));
                    }
                }
            }
        }
    };
    // Walk from the tip up to the root.
    let mut path = Vec::new();
    let mut link = tip_name.as_str();
    while link != root_name {
        let joint = by_child
            .get(link)
            .ok_or_else(|| KinError::Urdf(format!("link '{tip_name}' is not below link '{root_name}'")))?;
        path.push(*joint);
        link = joint.parent.link.as_str();
        if path.len() > robot.joints.len() {
            return Err(KinError::Urdf("the joints form a cycle".into()));
        }
    }
    path.reverse();

    let mut joints = Vec::new();
    let mut pending = IsometryMatrix3::identity();
    for j in path {
        let kind = match j.joint_type {
            urdf_rs::JointType::Fixed => {
                pending *= origin(&j.origin);
                continue;
            }
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            ref other => return Err(KinError::Urdf(format!("joint '{}' has unsupported type {other:?}", j.name))),
        };
        let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
        let axis =
            Unit::try_new(axis, 1e-9).ok_or_else(|| KinError::Urdf(format!("joint '{}' has a zero axis", j.name)))?;
        let (lower, upper) = if matches!(j.joint_type, urdf_rs::JointType::Continuous) {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            (j.limit.lower, j.limit.upper)
        };
        let velocity = if j.limit.velocity > 0.0 { j.limit.velocity } else { f64::INFINITY };
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            geometry: JointGeometry::Urdf { parent_from_joint: pending * origin(&j.origin), axis },
            limits: JointLimits { lower, upper, velocity },
            locked: None,
        });
        pending = IsometryMatrix3::identity();
    }
    if joints.is_empty() {
        return Err(KinError::Urdf(format!("no moving joint between '{root_name}' and '{tip_name}'")));
    }
    Ok(Chain::new(robot.name, joints)?.with_flange(pending))
}
