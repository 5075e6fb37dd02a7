//! The robot as spheres fixed to its links, grouped by link (section 5.2:
//! control points with a group L_i per link).
//!
//! A sphere file (TOML) names the catalog robot and lists the spheres:
//!
//! ```toml
//! robot = "fr3"
//! [[sphere]]
//! group = 1            # link group, numbered 1..=G without gaps
//! link = 1             # chain frame the sphere is fixed to (1 = after joint 1)
//! center_m = [0.0, 0.0, -0.14]
//! radius_m = 0.10
//! ```
//!
//! The default FR3 model (Table 5.8) is `data/fr3_spheres.toml`.

use nalgebra::{Isometry3, Point3};
use recell_core::shapes::Sphere;
use recell_kin::{Chain, ChainData, Robot};
use serde::{Deserialize, Serialize};

use crate::{ArmError, MAX_GROUPS};

/// The FR3's bundled sphere file.
pub const FR3_SPHERES_TOML: &str = include_str!("../data/fr3_spheres.toml");
/// An example sphere file for the UR5e (any catalog chain can have one).
pub const UR5E_SPHERES_TOML: &str = include_str!("../data/ur5e_spheres.toml");

/// One sphere fixed to a link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    /// Link group (1-based), the L_i of section 5.2.
    pub group: usize,
    /// Chain frame the sphere is fixed to (1-based link, after that joint).
    pub link: usize,
    /// Centre in the link frame, m.
    pub center_m: [f64; 3],
    /// Radius, m.
    pub radius_m: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SphereFile {
    robot: String,
    sphere: Vec<SphereSpec>,
}

/// A validated sphere model for one chain.
#[derive(Debug, Clone, PartialEq)]
pub struct SphereModel {
    /// Name of the robot the model is for.
    pub robot: String,
    spheres: Vec<SphereSpec>,
    group_count: usize,
    /// The sphere indices ordered by group, each group's in file order.
    by_group: Vec<usize>,
    /// Group g's (0-based) indices are `by_group[group_start[g]..group_start[g + 1]]`.
    group_start: [usize; MAX_GROUPS + 1],
}

impl SphereModel {
    /// A model from its spheres, checked against `chain`: links exist,
    /// radii are finite and non-negative, groups are numbered 1..=G with
    /// none empty and G ≤ [`MAX_GROUPS`].
    pub fn new(robot: impl Into<String>, spheres: Vec<SphereSpec>, chain: &Chain) -> Result<Self, ArmError> {
        if spheres.is_empty() {
            return Err(ArmError::Config("a sphere model needs at least one sphere".into()));
        }
        let group_count = spheres.iter().map(|s| s.group).max().unwrap_or(0);
        if group_count > MAX_GROUPS {
            return Err(ArmError::Config(format!("{group_count} groups; at most {MAX_GROUPS} are supported")));
        }
        for (i, s) in spheres.iter().enumerate() {
            let n = i + 1;
            if s.group == 0 {
                return Err(ArmError::Config(format!("sphere {n}: groups are numbered from 1")));
            }
            if s.link == 0 || s.link > chain.joint_count() {
                return Err(ArmError::Config(format!(
                    "sphere {n}: link {} does not exist ({} has links 1..={})",
                    s.link,
                    chain.name,
                    chain.joint_count()
                )));
            }
            if !s.center_m.iter().all(|v| v.is_finite()) {
                return Err(ArmError::Config(format!("sphere {n}: centre must be finite")));
            }
            if !(s.radius_m.is_finite() && s.radius_m >= 0.0) {
                return Err(ArmError::Config(format!("sphere {n}: radius {} must be ≥ 0", s.radius_m)));
            }
        }
        for g in 1..=group_count {
            if !spheres.iter().any(|s| s.group == g) {
                return Err(ArmError::Config(format!("group {g} has no sphere (groups must be 1..={group_count})")));
            }
        }
        let mut by_group: Vec<usize> = (0..spheres.len()).collect();
        by_group.sort_by_key(|&i| spheres[i].group);
        let mut group_start = [spheres.len(); MAX_GROUPS + 1];
        for g in (0..group_count).rev() {
            group_start[g] = by_group.partition_point(|&i| spheres[i].group < g + 1);
        }
        Ok(Self { robot: robot.into(), spheres, group_count, by_group, group_start })
    }

    /// A model from a TOML sphere file, checked against `chain`.
    pub fn from_toml(text: &str, chain: &Chain) -> Result<Self, ArmError> {
        let file: SphereFile = toml::from_str(text).map_err(|e| ArmError::Toml(e.to_string()))?;
        let robot: Robot = file.robot.parse().map_err(|e: recell_kin::KinError| ArmError::Toml(e.to_string()))?;
        if robot.name() != chain.name {
            return Err(ArmError::Config(format!(
                "sphere file is for '{}', the chain is '{}'",
                file.robot, chain.name
            )));
        }
        Self::new(robot.name(), file.sphere, chain)
    }

    /// The FR3's 15 spheres of Table 5.8 (radius 0.10 m, 0.12 m on the hand).
    pub fn fr3_default(chain: &Chain) -> Result<Self, ArmError> {
        Self::from_toml(FR3_SPHERES_TOML, chain)
    }

    /// The model bundled for a catalog robot (FR3 and UR5e have one).
    pub fn bundled(robot: Robot, chain: &Chain) -> Result<Self, ArmError> {
        match robot {
            Robot::Fr3 => Self::from_toml(FR3_SPHERES_TOML, chain),
            Robot::Ur5e => Self::from_toml(UR5E_SPHERES_TOML, chain),
            Robot::Ur5 => Err(ArmError::Config("no bundled sphere file for the ur5; write one".into())),
        }
    }

    /// The spheres in file order.
    pub fn spheres(&self) -> &[SphereSpec] {
        &self.spheres
    }

    /// Number of link groups.
    pub fn group_count(&self) -> usize {
        self.group_count
    }

    /// The indices of group `g`'s spheres (`g` 0-based, the group numbered
    /// `g + 1`), ascending; empty past the last group.
    pub fn group_members(&self, g: usize) -> &[usize] {
        match (self.group_start.get(g), self.group_start.get(g + 1)) {
            (Some(&a), Some(&b)) if g < self.group_count => &self.by_group[a..b],
            _ => &[],
        }
    }

    /// Places every sphere in the world: `out[i]` is sphere i, with the FK
    /// already evaluated in `data`. `out` must have one slot per sphere.
    pub fn place(&self, data: &ChainData, world_from_base: &Isometry3<f64>, out: &mut [Sphere]) {
        for (spec, slot) in self.spheres.iter().zip(out.iter_mut()) {
            let c = Point3::new(spec.center_m[0], spec.center_m[1], spec.center_m[2]);
            *slot = Sphere::new(world_from_base * data.point_in_base(spec.link, &c), spec.radius_m);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use recell_kin::{forward_kinematics, fr3, ur5e};

    #[test]
    fn fr3_default_is_table_5_8() {
        let chain = fr3();
        let m = SphereModel::fr3_default(&chain).unwrap();
        assert_eq!(m.spheres().len(), 15);
        assert_eq!(m.group_count(), 6);
        let groups: Vec<usize> = m.spheres().iter().map(|s| s.group).collect();
        assert_eq!(groups, [1, 1, 2, 2, 3, 3, 4, 4, 4, 5, 5, 6, 6, 6, 6]);
        assert_eq!(m.group_members(0), [0, 1]);
        assert_eq!(m.group_members(3), [6, 7, 8]);
        assert_eq!(m.group_members(5), [11, 12, 13, 14]);
        assert!(m.group_members(6).is_empty() && m.group_members(MAX_GROUPS + 3).is_empty());
        let radii: Vec<f64> = m.spheres().iter().map(|s| s.radius_m).collect();
        assert!(radii[..13].iter().all(|r| *r == 0.10));
        assert_eq!(&radii[13..], &[0.12, 0.12]);
        // At the ready pose the hand spheres sit between the flange and the TCP.
        let mut data = ChainData::new(&chain);
        forward_kinematics(&chain, &mut data, &Robot::Fr3.home()).unwrap();
        let mut placed = vec![Sphere::new(Point3::origin(), 0.0); 15];
        m.place(&data, &Isometry3::identity(), &mut placed);
        let flange = data.base_from_flange().translation.vector;
        let tcp = data.base_from_tcp().translation.vector;
        for s in &placed[13..] {
            let along = (s.center.coords - flange).dot(&(tcp - flange).normalize());
            assert!(along > 0.0 && along < 0.1034, "{along}");
        }
        // Hand spheres do not move with q7 (they sit on its axis).
        let mut q = Robot::Fr3.home();
        q[6] += 1.0;
        forward_kinematics(&chain, &mut data, &q).unwrap();
        let mut moved = placed.clone();
        m.place(&data, &Isometry3::identity(), &mut moved);
        assert!((moved[14].center - placed[14].center).norm() < 1e-12);
    }

    #[test]
    fn ur5e_file_loads_and_bad_files_are_rejected() {
        let chain = ur5e();
        let m = SphereModel::bundled(Robot::Ur5e, &chain).unwrap();
        assert!(m.group_count() >= 4);
        assert!(SphereModel::from_toml(FR3_SPHERES_TOML, &chain).is_err());
        let fr3 = fr3();
        let bad_link = FR3_SPHERES_TOML.replacen("link = 7", "link = 9", 1);
        assert!(SphereModel::from_toml(&bad_link, &fr3).unwrap_err().to_string().contains("link 9"));
        let unknown = format!(
            "{FR3_SPHERES_TOML}\n[[sphere]]\ngroup = 1\nlink = 1\ncenter_m = [0,0,0]\nradius_m = 0.1\ncolour = 3\n"
        );
        assert!(SphereModel::from_toml(&unknown, &fr3).unwrap_err().to_string().contains("colour"));
        let gap = FR3_SPHERES_TOML.replace("group = 3", "group = 7");
        assert!(SphereModel::from_toml(&gap, &fr3).unwrap_err().to_string().contains("group 3"));
        let neg = FR3_SPHERES_TOML.replacen("radius_m = 0.12", "radius_m = -0.12", 1);
        assert!(SphereModel::from_toml(&neg, &fr3).is_err());
    }
}
