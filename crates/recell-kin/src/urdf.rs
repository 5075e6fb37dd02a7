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

/// The deepest element nesting a URDF may have (real files nest about 5
/// deep); checked in one pass before the XML parser sees the text.
pub const MAX_URDF_DEPTH: usize = 64;

/// The bundled Universal Robots UR5 description (`data/ur5.urdf`).
pub const UR5_URDF: &str = include_str!("../data/ur5.urdf");

/// The bundled Franka FR3 description (`data/fr3.urdf`).
pub const FR3_URDF: &str = include_str!("../data/fr3.urdf");

/// Refuses text whose elements nest deeper than [`MAX_URDF_DEPTH`], naming
/// the line, in time linear in its length.
fn check_nesting(text: &str) -> Result<(), KinError> {
    let b = text.as_bytes();
    let find = |from: usize, pat: &[u8]| -> usize {
        b[from.min(b.len())..].windows(pat.len()).position(|w| w == pat).map_or(b.len(), |p| from + p + pat.len())
    };
    let (mut i, mut depth) = (0, 0usize);
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i + 1..];
        if rest.starts_with(b"!--") {
            i = find(i + 4, b"-->");
        } else if rest.starts_with(b"![CDATA[") {
            i = find(i + 9, b"]]>");
        } else if rest.starts_with(b"?") || rest.starts_with(b"!") {
            i = find(i + 1, b">");
        } else if rest.starts_with(b"/") {
            depth = depth.saturating_sub(1);
            i = find(i + 1, b">");
        } else {
            // An opening tag: skip quoted attribute values, then see whether it closes itself.
            let mut k = i + 1;
            let mut quote = None;
            while k < b.len() {
                match (quote, b[k]) {
                    (None, q @ (b'"' | b'\'')) => quote = Some(q),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                k += 1;
            }
            if !(k > i + 1 && b.get(k - 1) == Some(&b'/')) {
                depth += 1;
                if depth > MAX_URDF_DEPTH {
                    let line = b[..i].iter().filter(|&&c| c == b'\n').count() + 1;
                    return Err(KinError::Urdf(format!("line {line}: elements nest more than {MAX_URDF_DEPTH} deep")));
                }
            }
            i = k + 1;
        }
    }
    Ok(())
}

/// Checks a joint's origin, axis and limits against their ranges; the
/// message names the joint, its line and the field.
fn check_joint_numbers(j: &urdf_rs::Joint, text: &str) -> Result<(), KinError> {
    use recell_core::limits::{self, Range};
    let line = || {
        let needle = format!("name=\"{}\"", j.name);
        let alt = format!("name='{}'", j.name);
        text.lines()
            .position(|l| l.contains("<joint") && (l.contains(&needle) || l.contains(&alt)))
            .map_or(String::new(), |n| format!("line {}: ", n + 1))
    };
    let err = |e: limits::OutOfRange| KinError::Urdf(format!("{}joint '{}': {e}", line(), j.name));
    limits::POSITION_M.check_all("origin xyz", &j.origin.xyz[..]).map_err(err)?;
    limits::ANGLE_RAD.check_all("origin rpy", &j.origin.rpy[..]).map_err(err)?;
    Range::closed(-1e6, 1e6, "").check_all("axis xyz", &j.axis.xyz[..]).map_err(err)?;
    if !matches!(j.joint_type, urdf_rs::JointType::Continuous | urdf_rs::JointType::Fixed) {
        let r =
            if matches!(j.joint_type, urdf_rs::JointType::Prismatic) { limits::POSITION_M } else { limits::ANGLE_RAD };
        r.check("limit lower", j.limit.lower).map_err(err)?;
        r.check("limit upper", j.limit.upper).map_err(err)?;
        if j.limit.lower > j.limit.upper {
            return Err(KinError::Urdf(format!(
                "{}joint '{}': limit lower {} is above upper {}",
                line(),
                j.name,
                j.limit.lower,
                j.limit.upper
            )));
        }
    }
    Range::closed(0.0, 1e6, "").check("limit velocity", j.limit.velocity).map_err(err)?;
    Ok(())
}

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
    let bytes = std::fs::read(path).map_err(|e| KinError::Urdf(format!("{}: {e}", path.display())))?;
    let text = recell_core::limits::utf8(&bytes).map_err(|e| KinError::Urdf(format!("{}: {e}", path.display())))?;
    chain_from_urdf_str(text, root, tip).map_err(|e| match e {
        KinError::Urdf(m) => KinError::Urdf(format!("{}: {m}", path.display())),
        other => other,
    })
}

/// Builds a chain from URDF text; see [`chain_from_urdf_file`].
pub fn chain_from_urdf_str(text: &str, root: Option<&str>, tip: Option<&str>) -> Result<Chain, KinError> {
    check_nesting(text)?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| KinError::Urdf(e.to_string()))?;
    for j in &robot.joints {
        check_joint_numbers(j, text)?;
    }
    let by_child: HashMap<&str, &urdf_rs::Joint> = robot.joints.iter().map(|j| (j.child.link.as_str(), j)).collect();
    let mut by_parent: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        by_parent.entry(j.parent.link.as_str()).or_default().push(j);
    }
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
            let mut hops = 0;
            loop {
                let children = by_parent.get(link.as_str()).map_or(&[][..], Vec::as_slice);
                match children.len() {
                    0 => break link,
                    1 if hops > robot.joints.len() => return Err(KinError::Urdf("the joints form a cycle".into())),
                    1 => {
                        hops += 1;
                        link = children[0].child.link.clone();
                    }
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
