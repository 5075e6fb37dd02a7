//! Distances between the robot's spheres and the operator's capsules (and
//! the table box), reduced to one minimum per link group with its witness
//! points (section 5.2: d_{L_i}, the minimum over the group's control points).

use nalgebra::{Point3, Vector3};
use recell_core::distance::{CapsuleAxis, Proximity, sphere_capsule_axis};
use recell_core::distance_box::{OrientedBox, sphere_box};
use recell_core::shapes::Sphere;
use recell_core::skeleton::{LIMB_COUNT, OperatorCapsules};

use crate::{ArmError, MAX_GROUPS, SphereModel};

/// Added to every pruning bound before it is compared with a distance:
/// covers the rounding of the bound (about 1e-15 m), so that no pair whose
/// exact distance could tie or beat the best is skipped, m.
const PRUNE_MARGIN_M: f64 = 1e-9;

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
    /// Index of the person the capsule belongs to: 0 the operator, `k` the
    /// `k`-th other person (see [`people_minima`]); 0 for the table.
    pub body: usize,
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
        body: 0,
        point_on_robot: Point3::new(0.0, 0.0, 0.0),
        point_on_obstacle: Point3::new(0.0, 0.0, 0.0),
        normal: Vector3::new(0.0, 0.0, 1.0),
    };
}

/// Per group, the minimum over its spheres and all valid capsules. `out`
/// has one slot per group (at least `model.group_count()`).
///
/// A pair is only evaluated exactly when a cheap lower bound (the distance
/// to the capsule's bounding ball) could beat the group's best so far; the
/// result is the same as evaluating every pair.
pub fn operator_minima(
    model: &SphereModel,
    spheres_world: &[Sphere],
    operator: &OperatorCapsules,
    out: &mut [GroupMinimum],
) -> Result<(), ArmError> {
    people_minima(model, spheres_world, operator, &[], out)
}

/// Per group, the minimum over its spheres and the valid capsules of every
/// person: the operator (`body` 0) and `others` (`body` 1, 2, …), so that
/// anyone near the cell is avoided. The result is that of evaluating every
/// pair in order (body, sphere, capsule) and keeping the first strict
/// minimum, but few pairs are evaluated: the pair that realised each
/// group's minimum in `out` before the call (the last tick's, when `out` is
/// kept from tick to tick) is evaluated first, and then every capsule
/// whose axis segment (less its radius) is farther from the group's
/// bounding ball, and every pair whose sphere is so far from the capsule's
/// axis, than the best so far is skipped. Whatever `out` held, the result
/// is the same.
pub fn people_minima(
    model: &SphereModel,
    spheres_world: &[Sphere],
    operator: &OperatorCapsules,
    others: &[OperatorCapsules],
    out: &mut [GroupMinimum],
) -> Result<(), ArmError> {
    let groups = model.group_count();
    let specs = model.spheres();
    // The last minima's pairs, where they still name a sphere of the group.
    let mut hints = [None; MAX_GROUPS];
    for (g, (hint, m)) in hints.iter_mut().zip(out.iter()).enumerate().take(groups) {
        if m.valid && m.obstacle < LIMB_COUNT && specs.get(m.sphere).is_some_and(|s| s.group == g + 1) {
            *hint = Some((m.body, m.sphere, m.obstacle));
        }
    }
    for slot in out.iter_mut().take(groups) {
        *slot = GroupMinimum::NONE;
    }
    let n = specs.len().min(spheres_world.len());
    let balls = GroupBalls::new(model, &spheres_world[..n]);
    for (body, person) in std::iter::once(operator).chain(others).enumerate() {
        fold_person(model, &spheres_world[..n], &balls, &hints, person, body, out)?;
    }
    Ok(())
}

/// Per link group, a ball that holds all of its spheres (centre at the
/// mean of their centres).
struct GroupBalls {
    centre: [Point3<f64>; MAX_GROUPS],
    radius: [f64; MAX_GROUPS],
}

impl GroupBalls {
    fn new(model: &SphereModel, spheres_world: &[Sphere]) -> Self {
        let mut sum = [Vector3::zeros(); MAX_GROUPS];
        let mut count = [0usize; MAX_GROUPS];
        for (spec, s) in model.spheres().iter().zip(spheres_world) {
            sum[spec.group - 1] += s.center.coords;
            count[spec.group - 1] += 1;
        }
        let mut centre = [Point3::origin(); MAX_GROUPS];
        for ((c, s), n) in centre.iter_mut().zip(&sum).zip(&count) {
            if *n > 0 {
                *c = Point3::from(s / *n as f64);
            }
        }
        let mut radius = [0.0f64; MAX_GROUPS];
        for (spec, s) in model.spheres().iter().zip(spheres_world) {
            let g = spec.group - 1;
            let reach = (s.center - centre[g]).norm() + s.radius;
            // NaN stays NaN, so that no pruning hides bad input.
            radius[g] = if reach.is_nan() || radius[g].is_nan() { f64::NAN } else { radius[g].max(reach) };
        }
        Self { centre, radius }
    }
}

/// The smallest distance between any of `spheres_world` and any valid
/// capsule of `operator` (infinity when there is none): the overall
/// minimum of [`operator_minima`]'s groups, found with one bound shared by
/// all groups, so that far fewer pairs are evaluated (for metrics that need
/// only the value).
pub fn operator_distance(spheres_world: &[Sphere], operator: &OperatorCapsules) -> Result<f64, ArmError> {
    let mut capsules = PreparedCapsules::new(operator);
    let mut best_m = f64::INFINITY;
    for sphere in spheres_world {
        best_m = capsules.nearest(sphere, best_m, |_, _| {})?;
    }
    Ok(best_m)
}

/// One person's capsules prepared for many sphere queries: bounding balls
/// (centre at the axis midpoint) and axes (worked out when first needed).
struct PreparedCapsules<'a> {
    operator: &'a OperatorCapsules,
    bound_centre: [Point3<f64>; LIMB_COUNT],
    bound_radius: [f64; LIMB_COUNT],
    /// Axis vector `b − a`, its squared length and the larger end radius,
    /// for lower bounds from the distance to the axis segment.
    axis: [Vector3<f64>; LIMB_COUNT],
    axis_len2: [f64; LIMB_COUNT],
    radius_max: [f64; LIMB_COUNT],
    axes: [Option<CapsuleAxis>; LIMB_COUNT],
}

impl<'a> PreparedCapsules<'a> {
    fn new(operator: &'a OperatorCapsules) -> Self {
        let mut bound_centre = [Point3::origin(); LIMB_COUNT];
        let mut bound_radius = [0.0; LIMB_COUNT];
        let mut axis = [Vector3::zeros(); LIMB_COUNT];
        let mut axis_len2 = [0.0; LIMB_COUNT];
        let mut radius_max = [0.0; LIMB_COUNT];
        for (k, cap) in operator.capsules.iter().enumerate() {
            bound_centre[k] = nalgebra::center(&cap.a, &cap.b);
            bound_radius[k] = 0.5 * (cap.b - cap.a).norm() + cap.radius_a.max(cap.radius_b);
            axis[k] = cap.b - cap.a;
            axis_len2[k] = axis[k].norm_squared();
            // NaN stays NaN (`f64::max` would drop it), so no bound prunes bad input.
            radius_max[k] =
                if cap.radius_a.is_nan() || cap.radius_b.is_nan() { f64::NAN } else { cap.radius_a.max(cap.radius_b) };
        }
        Self { operator, bound_centre, bound_radius, axis, axis_len2, radius_max, axes: [None; LIMB_COUNT] }
    }

    /// A lower bound of the distance between capsule `k` and a ball of
    /// radius `radius` about `p` (or any ball inside it): the distance from
    /// `p` to the capsule's axis segment minus the capsule's larger end
    /// radius and `radius` (the capsule lies within that radius of its
    /// axis).
    fn axis_lower(&self, k: usize, p: &Point3<f64>, radius: f64) -> f64 {
        let ap = p - self.operator.capsules[k].a;
        let along = ap.dot(&self.axis[k]);
        let t = if self.axis_len2[k] > 0.0 { (along / self.axis_len2[k]).clamp(0.0, 1.0) } else { 0.0 };
        (ap - self.axis[k] * t).norm() - self.radius_max[k] - radius
    }

    /// Whether a ball of radius `radius` about `p` (or any ball inside it)
    /// is farther than `limit_m` from capsule `k` by the capsule's bounding
    /// ball: `|p − c| − r_bound − radius > limit_m`, tested squared (no root;
    /// its rounding, about 1e-16 of the distances, lies far within
    /// [`PRUNE_MARGIN_M`], which `limit_m` includes). False when the reach
    /// is negative or any number is undefined, so that nothing is pruned
    /// then.
    fn ball_beyond(&self, k: usize, p: &Point3<f64>, radius: f64, limit_m: f64) -> bool {
        let reach = limit_m + self.bound_radius[k] + radius;
        reach >= 0.0 && (p - self.bound_centre[k]).norm_squared() > reach * reach
    }

    /// The exact pair of `sphere` and capsule `k`.
    fn pair(&mut self, sphere: &Sphere, k: usize) -> Result<Proximity, ArmError> {
        let operator = self.operator;
        Ok(sphere_capsule_axis(sphere, self.axes[k].get_or_insert_with(|| CapsuleAxis::new(&operator.capsules[k])))?)
    }

    /// Lowers `best_m` by the pairs of `sphere` with the valid capsules,
    /// calling `better(k, pair)` for each pair (in capsule order) that
    /// lowers it, and returns the new best. Only pairs whose bound can
    /// beat the best are evaluated: the capsule with the smallest bound (or
    /// an undefined one, so that bad input is reported) first, and then no
    /// pair whose bound exceeds that pair's exact distance (it cannot be
    /// the minimum). The minimum, and the first pair in order that
    /// realises it, are those of evaluating every pair.
    fn nearest(
        &mut self,
        sphere: &Sphere,
        mut best_m: f64,
        mut better: impl FnMut(usize, &Proximity),
    ) -> Result<f64, ArmError> {
        let operator = self.operator;
        let mut lower = [f64::INFINITY; LIMB_COUNT];
        let mut seed: Option<usize> = None;
        for k in 0..LIMB_COUNT {
            if !operator.valid[k] {
                continue;
            }
            lower[k] = (sphere.center - self.bound_centre[k]).norm() - self.bound_radius[k] - sphere.radius;
            if seed.is_none_or(|s| lower[k] < lower[s] || lower[k].is_nan()) {
                seed = Some(k);
            }
        }
        let Some(first) = seed else { return Ok(best_m) };
        if lower[first] >= best_m {
            return Ok(best_m);
        }
        let first_pair = sphere_capsule_axis(
            sphere,
            self.axes[first].get_or_insert_with(|| CapsuleAxis::new(&operator.capsules[first])),
        )?;
        let upper = first_pair.distance;
        for (k, axis) in self.axes.iter_mut().enumerate() {
            if !operator.valid[k] || lower[k] >= best_m || lower[k] > upper {
                continue;
            }
            let p = if k == first {
                first_pair
            } else {
                sphere_capsule_axis(sphere, axis.get_or_insert_with(|| CapsuleAxis::new(&operator.capsules[k])))?
            };
            if p.distance < best_m {
                best_m = p.distance;
                better(k, &p);
            }
        }
        Ok(best_m)
    }
}

/// Lowers each group's minimum in `out` by one person's (`body`'s)
/// capsules, as the pairs in order (sphere, capsule) would with strict
/// improvements: a pair of this body replaces the best when nearer, or
/// when as near and earlier in that order than the best pair of this body.
/// `hints[g]` is a pair to evaluate first for group g.
fn fold_person(
    model: &SphereModel,
    spheres_world: &[Sphere],
    balls: &GroupBalls,
    hints: &[Option<(usize, usize, usize)>; MAX_GROUPS],
    operator: &OperatorCapsules,
    body: usize,
    out: &mut [GroupMinimum],
) -> Result<(), ArmError> {
    let mut capsules = PreparedCapsules::new(operator);
    for (g, best) in out.iter_mut().enumerate().take(model.group_count()) {
        let hint = hints[g].filter(|&(b, i, k)| b == body && i < spheres_world.len() && operator.valid[k]);
        if let Some((_, i, k)) = hint {
            let p = capsules.pair(&spheres_world[i], k)?;
            offer(best, body, i, k, &p);
        }
        for k in 0..LIMB_COUNT {
            if !operator.valid[k] {
                continue;
            }
            // The bounding balls first (cheap), then the capsule's axis.
            let limit_m = best_or_infinity(best) + PRUNE_MARGIN_M;
            if capsules.ball_beyond(k, &balls.centre[g], balls.radius[g], limit_m)
                || capsules.axis_lower(k, &balls.centre[g], balls.radius[g]) > limit_m
            {
                continue;
            }
            // The group's spheres in index order, as a scan of all would meet them.
            for &i in model.group_members(g) {
                let Some(sphere) = spheres_world.get(i) else { break };
                if hint.is_some_and(|(_, hi, hk)| (hi, hk) == (i, k)) {
                    continue;
                }
                let limit_m = best_or_infinity(best) + PRUNE_MARGIN_M;
                if capsules.ball_beyond(k, &sphere.center, sphere.radius, limit_m)
                    || capsules.axis_lower(k, &sphere.center, sphere.radius) > limit_m
                {
                    continue;
                }
                let p = capsules.pair(sphere, k)?;
                offer(best, body, i, k, &p);
            }
        }
    }
    Ok(())
}

/// Keeps pair (`i`, `k`) of `body` in `best` if it comes first in the
/// order of [`people_minima`] among the pairs as near.
fn offer(best: &mut GroupMinimum, body: usize, i: usize, k: usize, p: &Proximity) {
    let earlier = best.valid && best.body == body && (i, k) < (best.sphere, best.obstacle);
    if p.distance < best.distance_m || (p.distance == best.distance_m && earlier) {
        *best = GroupMinimum {
            valid: true,
            distance_m: p.distance,
            sphere: i,
            obstacle: k,
            body,
            point_on_robot: p.point_on_a,
            point_on_obstacle: p.point_on_b,
            normal: p.normal,
        };
    }
}

/// The best distance so far (infinity before any).
fn best_or_infinity(best: &GroupMinimum) -> f64 {
    if best.valid { best.distance_m } else { f64::INFINITY }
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
                body: 0,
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

#[cfg(test)]
mod tests {
    use super::*;
    use recell_core::distance::sphere_capsule;
    use recell_core::shapes::Capsule;
    use recell_kin::{ChainData, Robot, forward_kinematics, fr3};

    /// The culled search finds exactly the minimum of all pairs, realised by
    /// the same pair (the first in order) with the same witness points, on
    /// scattered, crowded and symmetric (tied) operators.
    #[test]
    fn culling_gives_the_exhaustive_minimum() {
        let chain = fr3();
        let fr3_model = SphereModel::fr3_default(&chain).unwrap();
        // The same spheres with the groups interleaved in file order.
        let specs = fr3_model.spheres();
        let shuffled = specs.iter().step_by(2).chain(specs.iter().skip(1).step_by(2)).copied().collect();
        let interleaved = SphereModel::new("fr3", shuffled, &chain).unwrap();
        assert_eq!(interleaved.group_members(0), [0, 8]);
        assert_eq!(interleaved.group_members(5), [6, 7, 13, 14]);
        for model in [fr3_model, interleaved] {
            check_culling(&chain, &model);
        }
    }

    fn check_culling(chain: &recell_kin::Chain, model: &SphereModel) {
        let model = model.clone();
        let mut data = ChainData::new(chain);
        forward_kinematics(chain, &mut data, &Robot::Fr3.home()).unwrap();
        let mut spheres = vec![Sphere::new(Point3::origin(), 0.0); 15];
        model.place(&data, &nalgebra::Isometry3::identity(), &mut spheres);
        let mut scenes = Vec::new();
        for scene in 0..40 {
            let (spread, shift) = (0.05 + 0.01 * scene as f64, 0.02 * scene as f64);
            let mut ops = OperatorCapsules::none(0.0);
            for k in 0..LIMB_COUNT {
                let f = k as f64 + 0.37 * scene as f64;
                let a = Point3::new(
                    0.6 - shift + spread * (f * 1.3).sin(),
                    -0.4 + 0.07 * f - shift,
                    0.1 + spread * (f * 0.9).cos(),
                );
                ops.capsules[k] =
                    Capsule::new(a, a + Vector3::new(-0.1 * (f * 0.7).cos(), 0.1, 0.05), 0.05 + 0.005 * k as f64);
                ops.valid[k] = k != 4;
            }
            scenes.push(ops);
        }
        // Two equal capsules: every group's minimum is tied between them.
        let mut tied = OperatorCapsules::none(0.0);
        for k in [2, 7] {
            tied.capsules[k] = Capsule::new(Point3::new(0.5, 0.0, 0.2), Point3::new(0.5, 0.0, 0.9), 0.1);
            tied.valid[k] = true;
        }
        scenes.push(tied);
        // A later, longer capsule over an earlier one: the later one has the
        // smaller bound and is evaluated first; near ties in its favour.
        let mut nested = tied;
        nested.capsules[7] = Capsule::new(Point3::new(0.5, 0.0, -0.5), Point3::new(0.5, 0.0, 1.6), 0.1);
        scenes.push(nested);
        for (n, ops) in scenes.iter().enumerate() {
            let mut out = [GroupMinimum::NONE; crate::MAX_GROUPS];
            operator_minima(&model, &spheres, ops, &mut out).unwrap();
            for (g, found) in out.iter().enumerate().take(model.group_count()) {
                let mut brute = (f64::INFINITY, 0, 0, Point3::origin());
                for (i, (spec, s)) in model.spheres().iter().zip(&spheres).enumerate() {
                    if spec.group != g + 1 {
                        continue;
                    }
                    for (k, c) in ops.capsules.iter().enumerate() {
                        let p = sphere_capsule(s, c).unwrap();
                        if ops.valid[k] && p.distance < brute.0 {
                            brute = (p.distance, i, k, p.point_on_b);
                        }
                    }
                }
                let got = (found.distance_m, found.sphere, found.obstacle, found.point_on_obstacle);
                assert_eq!(got, brute, "scene {n}, group {}", g + 1);
                assert_ne!(found.obstacle, 4);
            }
            // The overall minimum alone, with the bound shared by all groups.
            let all = overall(&out[..model.group_count()]).distance_m;
            assert_eq!(operator_distance(&spheres, ops).unwrap(), all, "scene {n}");
        }
        // Bad input is still reported.
        let mut bad = scenes[0];
        bad.capsules[9].a.x = f64::NAN;
        let mut out = [GroupMinimum::NONE; crate::MAX_GROUPS];
        assert!(operator_minima(&model, &spheres, &bad, &mut out).is_err());
        assert!(operator_distance(&spheres, &bad).is_err());
        assert_eq!(operator_distance(&spheres, &OperatorCapsules::none(0.0)).unwrap(), f64::INFINITY);
    }

    /// The pairs evaluated first (the minima `out` held, as from the last
    /// tick, or anything else) change nothing: on people moving past the
    /// arm tick by tick, with limbs appearing and vanishing and a tie
    /// between two people, every group's minimum, pair, person and witness
    /// points are those of evaluating every pair in order.
    #[test]
    fn the_last_ticks_pairs_change_nothing() {
        let chain = fr3();
        let model = SphereModel::fr3_default(&chain).unwrap();
        let mut data = ChainData::new(&chain);
        let mut spheres = vec![Sphere::new(Point3::origin(), 0.0); 15];
        let mut kept = [GroupMinimum::NONE; crate::MAX_GROUPS];
        let mut agreed = 0;
        for tick in 0..300 {
            let t = tick as f64 * 0.02;
            let q: Vec<f64> =
                Robot::Fr3.home().iter().enumerate().map(|(j, v)| v + 0.4 * (t + j as f64).sin()).collect();
            forward_kinematics(&chain, &mut data, &q).unwrap();
            model.place(&data, &nalgebra::Isometry3::identity(), &mut spheres);
            let person = |phase: f64, skip: usize| {
                let mut ops = OperatorCapsules::none(t);
                for k in 0..LIMB_COUNT {
                    let f = k as f64 + phase;
                    let a = Point3::new(
                        0.3 + 0.5 * (0.7 * t + f).cos(),
                        -0.5 + 0.08 * f + 0.3 * (0.5 * t).sin(),
                        0.2 + 0.3 * (f * 0.9 + t).sin(),
                    );
                    ops.capsules[k] =
                        Capsule::new(a, a + Vector3::new(0.1, -0.05 * f.cos(), 0.2), 0.04 + 0.01 * (k % 3) as f64);
                    ops.valid[k] = (k + tick / 25) % 7 != skip;
                }
                ops
            };
            let operator = person(0.0, 3);
            // Another person, and a copy of the operator from tick 150 on
            // (every minimum tied between two bodies).
            let other = if tick < 150 { person(2.5, 5) } else { operator };
            let others = [other];
            if tick % 40 == 39 {
                // Hints that name pairs the last tick did not find.
                for (g, m) in kept.iter_mut().enumerate() {
                    *m = GroupMinimum {
                        valid: true,
                        sphere: (g * 7 + tick) % 15,
                        obstacle: (g + tick) % LIMB_COUNT,
                        ..*m
                    };
                }
            }
            people_minima(&model, &spheres, &operator, &others, &mut kept).unwrap();
            let mut fresh = [GroupMinimum::NONE; crate::MAX_GROUPS];
            people_minima(&model, &spheres, &operator, &others, &mut fresh).unwrap();
            for g in 0..model.group_count() {
                let mut brute = GroupMinimum::NONE;
                for (body, ops) in [&operator, &other].into_iter().enumerate() {
                    for (i, (spec, s)) in model.spheres().iter().zip(&spheres).enumerate() {
                        for (k, c) in ops.capsules.iter().enumerate() {
                            if spec.group != g + 1 || !ops.valid[k] {
                                continue;
                            }
                            let p = sphere_capsule(s, c).unwrap();
                            if p.distance < brute.distance_m {
                                brute = GroupMinimum {
                                    valid: true,
                                    distance_m: p.distance,
                                    sphere: i,
                                    obstacle: k,
                                    body,
                                    point_on_robot: p.point_on_a,
                                    point_on_obstacle: p.point_on_b,
                                    normal: p.normal,
                                };
                            }
                        }
                    }
                }
                assert_eq!(kept[g], brute, "tick {tick}, group {}", g + 1);
                assert_eq!(fresh[g], brute, "tick {tick}, group {}", g + 1);
                agreed += 1;
            }
        }
        assert_eq!(agreed, 300 * model.group_count());
    }

    /// With several people, each group's minimum is the nearest person's,
    /// and says whose it is.
    #[test]
    fn every_person_enters_and_the_nearest_one_wins() {
        let chain = fr3();
        let model = SphereModel::fr3_default(&chain).unwrap();
        let mut data = ChainData::new(&chain);
        forward_kinematics(&chain, &mut data, &Robot::Fr3.home()).unwrap();
        let mut spheres = vec![Sphere::new(Point3::origin(), 0.0); 15];
        model.place(&data, &nalgebra::Isometry3::identity(), &mut spheres);
        let person = |x: f64| {
            let mut p = OperatorCapsules::none(0.0);
            p.capsules[1] = Capsule::new(Point3::new(x, -0.3, 0.0), Point3::new(x, -0.3, 0.8), 0.15);
            p.valid[1] = true;
            p
        };
        let (operator, far, near) = (person(1.2), person(2.0), person(0.5));
        let mut alone = [GroupMinimum::NONE; crate::MAX_GROUPS];
        let mut each = [GroupMinimum::NONE; crate::MAX_GROUPS];
        let mut all = [GroupMinimum::NONE; crate::MAX_GROUPS];
        operator_minima(&model, &spheres, &operator, &mut alone).unwrap();
        operator_minima(&model, &spheres, &near, &mut each).unwrap();
        people_minima(&model, &spheres, &operator, &[far, OperatorCapsules::none(0.0), near], &mut all).unwrap();
        for g in 0..model.group_count() {
            let want = alone[g].distance_m.min(each[g].distance_m);
            assert_eq!(all[g].distance_m, want, "group {}", g + 1);
            assert_eq!(all[g].body, if each[g].distance_m < alone[g].distance_m { 3 } else { 0 });
        }
        assert!(all.iter().take(model.group_count()).any(|m| m.body == 3));
    }
}
