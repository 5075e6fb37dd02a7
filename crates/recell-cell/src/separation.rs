//! The runtime's separation metric evaluated exactly only when it can
//! matter (sweep mode, [`crate::runtime::RuntimeOptions::metrics_only`]).
//!
//! The separation is the smallest signed distance between the robot (arm
//! spheres, base disc) and the operator's capsules. Each pair's distance is
//! 1-Lipschitz in the shapes' motion: a sphere–capsule distance is
//! `min_t |c − (a + t(b − a))| − r(t) − r_s`, so it changes by at most how far
//! the sphere's centre and the capsule's ends moved plus how much their radii
//! changed; the base disc's distance likewise in the base's position. So
//! between two exact evaluations the separation is at least the last exact
//! value minus the largest such motion since ([`SeparationReference::lower_bound`]).
//! While that bound is above every threshold the metrics compare the
//! separation with (the running minimum, the near-miss distance, contact at
//! zero), none of them can change and the exact value is not needed.
//!
//! The robot's motion is measured, not assumed from a speed limit: with
//! the joints where they were, the arm moved rigidly with the base (a
//! translation plus a turn about the vertical, so no sphere moved more than
//! `|Δp| + |Δθ|·ρ`, ρ the spheres' largest horizontal distance from the
//! base's centre); otherwise the spheres are placed anew and compared one by
//! one. The operator's capsules are compared end by end.

use recell_core::shapes::Sphere;
use recell_core::skeleton::OperatorCapsules;
use recell_kin::MAX_DOF;
use recell_nav::Pose2;

/// Added to every bound: covers rounding and the base distance's
/// treatment of a limb seen end-on from above (a capsule shorter than 1 µm
/// in plan is taken as its end point), m.
const MARGIN_M: f64 = 1e-5;

/// The last exact evaluation: what the robot and the operator were then and
/// the separations found.
#[derive(Debug, Clone)]
pub(crate) struct SeparationReference {
    set: bool,
    q_free: [f64; MAX_DOF],
    dof: usize,
    pose: Pose2,
    spheres: Vec<Sphere>,
    reach_xy_m: f64,
    operator: OperatorCapsules,
    arm_m: f64,
    base_m: f64,
}

impl SeparationReference {
    /// No reference yet (the first evaluation is exact), for `spheres` arm spheres.
    pub(crate) fn new(spheres: usize) -> Self {
        Self {
            set: false,
            q_free: [0.0; MAX_DOF],
            dof: 0,
            pose: Pose2::new(0.0, 0.0, 0.0),
            spheres: vec![Sphere::new(nalgebra::Point3::origin(), 0.0); spheres],
            reach_xy_m: 0.0,
            operator: OperatorCapsules::none(0.0),
            arm_m: f64::NEG_INFINITY,
            base_m: f64::NEG_INFINITY,
        }
    }

    /// Keeps an exact evaluation: the free joints, the base pose, the placed
    /// spheres and the operator it was made with, and the arm's and the
    /// base's separations it found, m.
    pub(crate) fn keep(
        &mut self,
        q_free: &[f64],
        pose: &Pose2,
        placed: &[Sphere],
        operator: &OperatorCapsules,
        arm_m: f64,
        base_m: f64,
    ) {
        self.dof = q_free.len().min(MAX_DOF);
        self.q_free[..self.dof].copy_from_slice(&q_free[..self.dof]);
        self.pose = *pose;
        self.spheres.clear();
        self.spheres.extend_from_slice(placed);
        let (px, py) = (pose.position.x, pose.position.y);
        self.reach_xy_m = placed.iter().map(|s| (s.center.x - px).hypot(s.center.y - py)).fold(0.0, max_or_nan);
        self.operator = *operator;
        self.arm_m = arm_m;
        self.base_m = base_m;
        self.set = true;
    }

    /// The reference's arm and base separations, m, when the robot and the
    /// operator are bit for bit where they were then (a cell standing
    /// still): the exact evaluation would repeat the same arithmetic on the
    /// same numbers. `placed` as for [`Self::lower_bound`].
    pub(crate) fn unchanged(
        &self,
        pose: &Pose2,
        placed: Option<&[Sphere]>,
        operator: &OperatorCapsules,
    ) -> Option<(f64, f64)> {
        let same_pose = same_bits(
            &[pose.position.x, pose.position.y, pose.heading_rad],
            &[self.pose.position.x, self.pose.position.y, self.pose.heading_rad],
        );
        let same_spheres = placed.is_none_or(|now| {
            now.len() == self.spheres.len()
                && now.iter().zip(&self.spheres).all(|(s, r)| same_bits(&sphere_numbers(s), &sphere_numbers(r)))
        });
        let same_operator = operator.valid == self.operator.valid
            && operator
                .capsules
                .iter()
                .zip(&self.operator.capsules)
                .all(|(c, r)| same_bits(&capsule_numbers(c), &capsule_numbers(r)));
        (self.set && same_pose && same_spheres && same_operator).then_some((self.arm_m, self.base_m))
    }

    /// Whether the free joints are bit for bit those of the reference (then
    /// the arm spheres moved with the base alone).
    pub(crate) fn same_joints(&self, q_free: &[f64]) -> bool {
        self.set && q_free.len() == self.dof && q_free.iter().zip(&self.q_free).all(|(a, b)| a.to_bits() == b.to_bits())
    }

    /// A lower bound of the separation now, m: the reference's minus the
    /// largest motion of a robot part plus the largest motion of an operator
    /// capsule since, minus [`MARGIN_M`]. `placed` are the arm spheres now,
    /// or `None` when the joints are the reference's ([`Self::same_joints`]).
    /// Minus infinity without a reference, when the set of valid capsules
    /// changed (a capsule may have appeared anywhere) or when any input is
    /// not finite.
    pub(crate) fn lower_bound(&self, pose: &Pose2, placed: Option<&[Sphere]>, operator: &OperatorCapsules) -> f64 {
        if !self.set || operator.valid != self.operator.valid {
            return f64::NEG_INFINITY;
        }
        let base_moved_m = (pose.position - self.pose.position).norm();
        let arm_moved_m = match placed {
            None => base_moved_m + (pose.heading_rad - self.pose.heading_rad).abs() * self.reach_xy_m,
            Some(now) if now.len() == self.spheres.len() => {
                let mut worst2 = 0.0f64;
                let mut radii = 0.0f64;
                for (s, r) in now.iter().zip(&self.spheres) {
                    worst2 = max_or_nan(worst2, (s.center - r.center).norm_squared());
                    radii = max_or_nan(radii, (s.radius - r.radius).abs());
                }
                worst2.sqrt() + radii
            }
            Some(_) => return f64::NEG_INFINITY,
        };
        let mut ends2 = 0.0f64;
        let mut radii = 0.0f64;
        for ((c, r), valid) in operator.capsules.iter().zip(&self.operator.capsules).zip(&operator.valid) {
            if *valid {
                ends2 = max_or_nan(max_or_nan(ends2, (c.a - r.a).norm_squared()), (c.b - r.b).norm_squared());
                radii = max_or_nan(max_or_nan(radii, (c.radius_a - r.radius_a).abs()), (c.radius_b - r.radius_b).abs());
            }
        }
        let operator_moved_m = ends2.sqrt() + radii;
        if base_moved_m.is_nan() || arm_moved_m.is_nan() || operator_moved_m.is_nan() {
            return f64::NEG_INFINITY;
        }
        let bound = (self.arm_m - arm_moved_m).min(self.base_m - base_moved_m) - operator_moved_m - MARGIN_M;
        if bound.is_nan() { f64::NEG_INFINITY } else { bound }
    }
}

/// Whether the two slices hold bit for bit the same numbers.
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The numbers of a sphere.
fn sphere_numbers(s: &Sphere) -> [f64; 4] {
    [s.center.x, s.center.y, s.center.z, s.radius]
}

/// The numbers of a capsule.
fn capsule_numbers(c: &recell_core::shapes::Capsule) -> [f64; 8] {
    [c.a.x, c.a.y, c.a.z, c.b.x, c.b.y, c.b.z, c.radius_a, c.radius_b]
}

/// The larger of `a` and `b`, NaN when either is (`f64::max` drops a NaN,
/// which would hide a bad input from the bound).
fn max_or_nan(a: f64, b: f64) -> f64 {
    if b > a || b.is_nan() { b } else { a }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Point3, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use recell_arm::SphereModel;
    use recell_arm::distances::operator_distance;
    use recell_core::shapes::Capsule;
    use recell_kin::{ChainData, Robot, forward_kinematics, fr3};

    use super::*;
    use crate::cell::world_from_base;
    use crate::executive::base_operator_distance;

    fn person(rng: &mut ChaCha8Rng, at: Vector3<f64>) -> OperatorCapsules {
        let mut op = OperatorCapsules::none(0.0);
        for k in 0..op.capsules.len() {
            let a = Point3::from(at) + Vector3::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), 0.2);
            let b = a + Vector3::new(rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3), 0.4);
            op.capsules[k] =
                Capsule { a, b, radius_a: rng.random_range(0.03..0.1), radius_b: rng.random_range(0.03..0.1) };
            op.valid[k] = k % 5 != 3;
        }
        op
    }

    /// The bound never exceeds the exact separation, for random motions
    /// of the base, the joints and the operator (large and small), and it
    /// is tight for no motion.
    #[test]
    fn the_bound_is_below_the_exact_separation() {
        let chain = fr3();
        let model = SphereModel::fr3_default(&chain).unwrap();
        let mut data = ChainData::new(&chain);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = model.spheres().len();
        let (mut placed, mut moved) = (vec![Sphere::new(Point3::origin(), 0.0); n], vec![]);
        let exact = |pose: &Pose2, q: &[f64], op: &OperatorCapsules, data: &mut ChainData, out: &mut Vec<Sphere>| {
            forward_kinematics(&chain, data, q).unwrap();
            out.resize(n, Sphere::new(Point3::origin(), 0.0));
            let world_from_arm = world_from_base(pose) * nalgebra::Isometry3::translation(0.1, 0.05, 0.4);
            model.place(data, &world_from_arm, out);
            let arm = operator_distance(out, op).unwrap();
            let base = base_operator_distance(pose, 0.3, op);
            (arm, base)
        };
        let mut tight = 0;
        for case in 0..400 {
            let scale = [1e-4, 1e-2, 0.3][case % 3];
            let pose =
                Pose2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-3.0..3.0));
            let q: Vec<f64> = Robot::Fr3.home().iter().map(|v| v + rng.random_range(-0.5..0.5)).collect();
            let op = person(&mut rng, Vector3::new(pose.position.x + 0.8, pose.position.y, 0.0));
            let (arm, base) = exact(&pose, &q, &op, &mut data, &mut placed);
            let mut reference = SeparationReference::new(n);
            reference.keep(&q, &pose, &placed, &op, arm, base);
            assert!(reference.lower_bound(&pose, None, &op) <= arm.min(base));
            tight += usize::from(reference.lower_bound(&pose, None, &op) >= arm.min(base) - 2.0 * MARGIN_M);
            // Now everything moves a little.
            let pose2 = Pose2::new(
                pose.position.x + scale * rng.random_range(-1.0..1.0),
                pose.position.y + scale * rng.random_range(-1.0..1.0),
                pose.heading_rad + scale * rng.random_range(-1.0..1.0),
            );
            let joints_move = case % 2 == 0;
            let q2: Vec<f64> = if joints_move {
                q.iter().map(|v| v + scale * rng.random_range(-1.0..1.0)).collect()
            } else {
                q.clone()
            };
            let mut op2 = op;
            for c in op2.capsules.iter_mut() {
                c.a += Vector3::new(rng.random(), rng.random(), rng.random()) * scale;
                c.b -= Vector3::new(rng.random(), rng.random(), rng.random()) * scale;
                c.radius_b = (c.radius_b + scale * rng.random_range(-0.1..0.1)).max(0.0);
            }
            let (arm2, base2) = exact(&pose2, &q2, &op2, &mut data, &mut moved);
            assert_eq!(reference.same_joints(&q2), !joints_move);
            let bound = reference.lower_bound(&pose2, joints_move.then_some(&moved[..]), &op2);
            assert!(bound <= arm2.min(base2), "case {case}: bound {bound} above {} ", arm2.min(base2));
            assert!(bound > arm.min(base) - 10.0 * scale - 1.0, "case {case}: a useless bound {bound}");
        }
        assert_eq!(tight, 400);
    }

    /// A capsule that appears, a non-finite input or no reference give no bound.
    #[test]
    fn no_bound_without_a_comparable_reference() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let op = person(&mut rng, Vector3::new(1.0, 0.0, 0.0));
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let spheres = [Sphere::new(Point3::new(0.1, 0.0, 0.5), 0.1)];
        let mut reference = SeparationReference::new(1);
        assert_eq!(reference.lower_bound(&pose, None, &op), f64::NEG_INFINITY);
        assert!(!reference.same_joints(&[0.0]));
        reference.keep(&[0.0], &pose, &spheres, &op, 0.7, 0.5);
        assert!((reference.lower_bound(&pose, None, &op) - 0.5).abs() <= 2.0 * MARGIN_M);
        assert_eq!(reference.unchanged(&pose, None, &op), Some((0.7, 0.5)));
        assert_eq!(reference.unchanged(&pose, Some(&spheres), &op), Some((0.7, 0.5)));
        let mut nudged = op;
        nudged.capsules[7].radius_b += 1e-15;
        assert_eq!(reference.unchanged(&pose, None, &nudged), None);
        assert_eq!(reference.unchanged(&Pose2::new(0.0, -0.0, 0.0), None, &op), None);
        let moved = [Sphere::new(Point3::new(0.1, 0.0, 0.5 + 1e-12), 0.1)];
        assert_eq!(reference.unchanged(&pose, Some(&moved), &op), None);
        let mut appeared = op;
        appeared.valid[3] = true;
        assert_eq!(reference.lower_bound(&pose, None, &appeared), f64::NEG_INFINITY);
        let mut bad = op;
        bad.capsules[0].a.x = f64::NAN;
        assert_eq!(reference.lower_bound(&pose, None, &bad), f64::NEG_INFINITY);
        let nan_sphere = [Sphere::new(Point3::new(f64::NAN, 0.0, 0.5), 0.1)];
        assert_eq!(reference.lower_bound(&pose, Some(&nan_sphere), &op), f64::NEG_INFINITY);
        assert!(max_or_nan(f64::NAN, 1.0).is_nan());
        assert!(max_or_nan(1.0, f64::NAN).is_nan() && max_or_nan(2.0, 1.0) == 2.0);
        assert_eq!(reference.lower_bound(&Pose2::new(f64::INFINITY, 0.0, 0.0), None, &op), f64::NEG_INFINITY);
        assert_eq!(reference.lower_bound(&pose, Some(&[]), &op), f64::NEG_INFINITY);
    }
}
