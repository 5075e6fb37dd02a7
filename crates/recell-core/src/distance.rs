//! Distances between shapes, with witness points.
//!
//! Every query returns a [`Proximity`]: the signed surface-to-surface distance
//! (negative when the shapes overlap: minus the penetration along the centre
//! line) and one point on each shape's surface that realises it. Inputs that
//! are NaN, infinite or have a negative radius give an error; degenerate but
//! finite inputs (zero-length segments, coincident centres) give a
//! well-defined answer, with the witness direction falling back to a fixed
//! axis where it is not determined by the geometry.

use nalgebra::{Point3, Vector3};

use crate::GeometryError;
use crate::shapes::{Capsule, Segment, Sphere};

/// Lengths under this are treated as zero (metres).
const EPS: f64 = 1e-12;

/// The result of a distance query between shape A and shape B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Proximity {
    /// Signed surface distance in metres; negative when A and B overlap.
    pub distance: f64,
    /// Witness point on A's surface.
    pub point_on_a: Point3<f64>,
    /// Witness point on B's surface.
    pub point_on_b: Point3<f64>,
    /// Unit direction from A towards B along which the distance is measured
    /// (the direction in which B should move to get away from A).
    pub normal: Vector3<f64>,
}

impl Proximity {
    /// The same proximity seen from B: witness points swapped, normal flipped.
    pub fn swapped(&self) -> Self {
        Self { distance: self.distance, point_on_a: self.point_on_b, point_on_b: self.point_on_a, normal: -self.normal }
    }
}

fn check_point(p: &Point3<f64>, what: &'static str) -> Result<(), GeometryError> {
    if p.x.is_finite() && p.y.is_finite() && p.z.is_finite() { Ok(()) } else { Err(GeometryError::NonFinite(what)) }
}

fn check_radius(r: f64, what: &'static str) -> Result<(), GeometryError> {
    if !r.is_finite() {
        Err(GeometryError::NonFinite(what))
    } else if r < 0.0 {
        Err(GeometryError::NegativeRadius { what, radius: r })
    } else {
        Ok(())
    }
}

fn check_sphere(s: &Sphere) -> Result<(), GeometryError> {
    check_point(&s.center, "sphere centre")?;
    check_radius(s.radius, "sphere")
}

fn check_capsule(c: &Capsule) -> Result<(), GeometryError> {
    check_point(&c.a, "capsule end a")?;
    check_point(&c.b, "capsule end b")?;
    check_radius(c.radius_a, "capsule end a")?;
    check_radius(c.radius_b, "capsule end b")
}

/// `v` normalised, or `fallback` when `v` is (almost) zero.
fn unit_or(v: Vector3<f64>, fallback: Vector3<f64>) -> Vector3<f64> {
    let n = v.norm();
    if n > EPS { v / n } else { fallback }
}

/// A unit vector perpendicular to `axis` (any one), for undetermined normals.
fn any_perpendicular(axis: &Vector3<f64>) -> Vector3<f64> {
    let trial = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    unit_or(axis.cross(&trial), Vector3::z())
}

/// Distance between two balls given by centre and radius; the core of most
/// queries below. `fallback` gives the normal used when the centres
/// coincide (only then is it called: it costs a cross product and a root).
fn ball_ball(
    ca: &Point3<f64>,
    ra: f64,
    cb: &Point3<f64>,
    rb: f64,
    fallback: impl FnOnce() -> Vector3<f64>,
) -> Proximity {
    let d = cb - ca;
    let length = d.norm();
    let n = if length > EPS { d / length } else { fallback() };
    Proximity { distance: length - ra - rb, point_on_a: ca + n * ra, point_on_b: cb - n * rb, normal: n }
}

/// Distance from a point (shape A, radius zero) to a sphere (shape B).
pub fn point_sphere(p: &Point3<f64>, s: &Sphere) -> Result<Proximity, GeometryError> {
    check_point(p, "point")?;
    check_sphere(s)?;
    Ok(ball_ball(p, 0.0, &s.center, s.radius, Vector3::z))
}

/// Distance between two spheres.
pub fn sphere_sphere(a: &Sphere, b: &Sphere) -> Result<Proximity, GeometryError> {
    check_sphere(a)?;
    check_sphere(b)?;
    Ok(ball_ball(&a.center, a.radius, &b.center, b.radius, Vector3::z))
}

/// Parameter in [0, 1] of the point of `seg` closest to `p`.
pub fn closest_parameter_on_segment(p: &Point3<f64>, seg: &Segment) -> f64 {
    let ab = seg.b - seg.a;
    let len2 = ab.norm_squared();
    if len2 < EPS * EPS { 0.0 } else { ((p - seg.a).dot(&ab) / len2).clamp(0.0, 1.0) }
}

/// Distance from a point (A) to a segment (B).
pub fn point_segment(p: &Point3<f64>, seg: &Segment) -> Result<Proximity, GeometryError> {
    check_point(p, "point")?;
    check_point(&seg.a, "segment end a")?;
    check_point(&seg.b, "segment end b")?;
    let q = seg.at(closest_parameter_on_segment(p, seg));
    Ok(ball_ball(p, 0.0, &q, 0.0, || any_perpendicular(&(seg.b - seg.a))))
}

/// Parameters (s on `p`, t on `q`) of the closest points between two
/// segments (Ericson, Real-Time Collision Detection, 5.1.9), handling
/// zero-length and parallel segments.
pub fn closest_parameters_segment_segment(p: &Segment, q: &Segment) -> (f64, f64) {
    let d1 = p.b - p.a;
    let d2 = q.b - q.a;
    let r = p.a - q.a;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let tiny = EPS * EPS;
    if a <= tiny && e <= tiny {
        return (0.0, 0.0);
    }
    if a <= tiny {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(&r);
    if e <= tiny {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(&d2);
    let denom = a * e - b * b;
    // Parallel segments: any s works; take 0 and fix t below.
    let mut s = if denom > tiny * (a * e).max(1.0) { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

/// Distance between two segments.
pub fn segment_segment(p: &Segment, q: &Segment) -> Result<Proximity, GeometryError> {
    for (pt, what) in
        [(&p.a, "segment end a"), (&p.b, "segment end b"), (&q.a, "segment end a"), (&q.b, "segment end b")]
    {
        check_point(pt, what)?;
    }
    let (s, t) = closest_parameters_segment_segment(p, q);
    let (pa, qb) = (p.at(s), q.at(t));
    let fallback = || any_perpendicular(&unit_or(p.b - p.a, Vector3::x()));
    Ok(ball_ball(&pa, 0.0, &qb, 0.0, fallback))
}

/// A capsule with what every nearest-ball query on it needs worked out
/// once (axis length and direction, taper slope): for many spheres against
/// one capsule, as the arm's spheres against an operator limb each tick.
/// Queries through it give bit for bit the results of the plain ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CapsuleAxis {
    capsule: Capsule,
    axis: Vector3<f64>,
    length: f64,
    unit: Vector3<f64>,
    taper: f64,
    slope: f64,
    root: f64,
    one_ball: bool,
}

impl CapsuleAxis {
    /// The axis quantities of `capsule` (any capsule; bad ones are reported by the queries).
    pub fn new(capsule: &Capsule) -> Self {
        let axis = capsule.b - capsule.a;
        let length = axis.norm();
        let taper = capsule.radius_b - capsule.radius_a;
        let slope = -taper / length;
        Self {
            capsule: *capsule,
            axis,
            length,
            unit: axis / length,
            taper,
            slope,
            root: (1.0 - slope * slope).sqrt(),
            one_ball: length < EPS || taper.abs() >= length,
        }
    }

    /// The capsule.
    pub fn capsule(&self) -> &Capsule {
        &self.capsule
    }

    /// The ball of the capsule (centre and radius on the axis) nearest to
    /// `p`. The capsule is the union of balls `B(a + t(b−a), r_a +
    /// t(r_b−r_a))`, `t ∈ [0,1]`; the surface distance `|p − c(t)| − r(t)`
    /// is convex in t, and its minimiser has the closed form used here.
    fn nearest_ball(&self, p: &Point3<f64>) -> (Point3<f64>, f64) {
        let cap = &self.capsule;
        if self.one_ball {
            // One end ball contains the other: the capsule is the bigger ball.
            return if cap.radius_b > cap.radius_a { (cap.b, cap.radius_b) } else { (cap.a, cap.radius_a) };
        }
        let ap = p - cap.a;
        let x = ap.dot(&self.unit);
        let h = (ap - self.unit * x).norm();
        // Stationarity: (x − tL)/√((x − tL)² + h²) = −Δr/L =: k.
        let w = self.slope * h / self.root;
        let t = ((x - w) / self.length).clamp(0.0, 1.0);
        (cap.a + self.axis * t, cap.radius_a + self.taper * t)
    }
}

/// The ball of `cap` nearest to `p` (see [`CapsuleAxis`]).
fn nearest_ball(p: &Point3<f64>, cap: &Capsule) -> (Point3<f64>, f64) {
    CapsuleAxis::new(cap).nearest_ball(p)
}

/// Distance from a point (A) to a capsule (B), tapered or not.
pub fn point_capsule(p: &Point3<f64>, cap: &Capsule) -> Result<Proximity, GeometryError> {
    check_point(p, "point")?;
    check_capsule(cap)?;
    let (c, r) = nearest_ball(p, cap);
    Ok(ball_ball(p, 0.0, &c, r, || any_perpendicular(&(cap.b - cap.a))))
}

/// Distance from a sphere (A) to a capsule (B), tapered or not. This is the
/// per-tick query between a robot sphere and an operator limb.
pub fn sphere_capsule(s: &Sphere, cap: &Capsule) -> Result<Proximity, GeometryError> {
    sphere_capsule_axis(s, &CapsuleAxis::new(cap))
}

/// [`sphere_capsule`] with the capsule's axis worked out beforehand.
pub fn sphere_capsule_axis(s: &Sphere, cap: &CapsuleAxis) -> Result<Proximity, GeometryError> {
    check_sphere(s)?;
    check_capsule(&cap.capsule)?;
    let (c, r) = cap.nearest_ball(&s.center);
    Ok(ball_ball(&s.center, s.radius, &c, r, || any_perpendicular(&cap.axis)))
}

/// Distance between two capsules. Uniform capsules use the exact
/// segment–segment closest points; when either is tapered the convex
/// one-dimensional problem over A's axis parameter is solved by golden-section
/// search (to about 1e-15 of the axis length), with B's nearest ball in closed
/// form inside.
pub fn capsule_capsule(a: &Capsule, b: &Capsule) -> Result<Proximity, GeometryError> {
    check_capsule(a)?;
    check_capsule(b)?;
    let fallback = || any_perpendicular(&unit_or(a.b - a.a, Vector3::x()));
    if a.is_uniform() && b.is_uniform() {
        let (s, t) = closest_parameters_segment_segment(&a.axis(), &b.axis());
        return Ok(ball_ball(&a.axis().at(s), a.radius_a, &b.axis().at(t), b.radius_a, fallback));
    }
    let ball_a = |s: f64| (a.axis().at(s), a.radius_a + (a.radius_b - a.radius_a) * s);
    let b_axis = CapsuleAxis::new(b);
    let gap = |s: f64| {
        let (ca, ra) = ball_a(s);
        let (cb, rb) = b_axis.nearest_ball(&ca);
        (cb - ca).norm() - ra - rb
    };
    let inv_phi = (5f64.sqrt() - 1.0) / 2.0;
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    let mut x1 = hi - inv_phi * (hi - lo);
    let mut x2 = lo + inv_phi * (hi - lo);
    let (mut f1, mut f2) = (gap(x1), gap(x2));
    for _ in 0..80 {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - inv_phi * (hi - lo);
            f1 = gap(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + inv_phi * (hi - lo);
            f2 = gap(x2);
        }
    }
    // The minimum may sit on an end of the interval.
    let mut best_s = 0.5 * (lo + hi);
    let mut best = gap(best_s);
    for s in [0.0, 1.0] {
        let g = gap(s);
        if g < best {
            best = g;
            best_s = s;
        }
    }
    let (ca, ra) = ball_a(best_s);
    let (cb, rb) = b_axis.nearest_ball(&ca);
    Ok(ball_ball(&ca, ra, &cb, rb, fallback))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn rp(rng: &mut ChaCha8Rng, s: f64) -> Point3<f64> {
        Point3::new(rng.random_range(-s..s), rng.random_range(-s..s), rng.random_range(-s..s))
    }

    /// One prepared axis serves many spheres: each distance matches the
    /// densely sampled surface (uniform, tapered, one-ball and zero-length
    /// capsules), and the witness on the capsule lies on its surface.
    #[test]
    fn one_prepared_axis_serves_many_spheres() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for n in 0..60 {
            let a = rp(&mut rng, 1.0);
            let b = match n % 4 {
                0 => a,
                1 => a + Vector3::new(0.01, 0.0, 0.0),
                _ => rp(&mut rng, 1.0),
            };
            let cap =
                Capsule { radius_b: rng.random_range(0.0..0.2), ..Capsule::new(a, b, rng.random_range(0.0..0.2)) };
            let axis = CapsuleAxis::new(&cap);
            assert_eq!(axis.capsule(), &cap);
            for _ in 0..10 {
                let s = Sphere::new(rp(&mut rng, 1.5), rng.random_range(0.0..0.1));
                let d = sphere_capsule_axis(&s, &axis).unwrap();
                let brute = capsule_distance_brute(&s.center, &cap) - s.radius;
                assert!((d.distance - brute).abs() < 1e-5, "capsule {n}: {} vs {brute}", d.distance);
                if d.distance > 1e-6 {
                    assert!(capsule_distance_brute(&d.point_on_b, &cap).abs() < 1e-5);
                }
            }
        }
        let bad = Capsule::new(Point3::new(f64::NAN, 0.0, 0.0), Point3::origin(), 0.1);
        assert!(sphere_capsule_axis(&Sphere::new(Point3::origin(), 0.1), &CapsuleAxis::new(&bad)).is_err());
    }

    /// Surface points of a capsule sampled densely (for brute-force checks).
    fn capsule_distance_brute(p: &Point3<f64>, cap: &Capsule) -> f64 {
        // Distance to the union of balls along the axis: min over t.
        (0..=4000)
            .map(|i| {
                let t = i as f64 / 4000.0;
                let c = cap.axis().at(t);
                let r = cap.radius_a + (cap.radius_b - cap.radius_a) * t;
                (p - c).norm() - r
            })
            .fold(f64::INFINITY, f64::min)
    }

    fn random_capsule(rng: &mut ChaCha8Rng, tapered: bool) -> Capsule {
        let ra = rng.random_range(0.02..0.2);
        let rb = if tapered { rng.random_range(0.02..0.2) } else { ra };
        Capsule::tapered(rp(rng, 1.0), rp(rng, 1.0), ra, rb)
    }

    #[test]
    fn point_capsule_matches_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for i in 0..500 {
            let cap = random_capsule(&mut rng, i % 2 == 0);
            let p = rp(&mut rng, 2.0);
            let exact = point_capsule(&p, &cap).unwrap();
            let brute = capsule_distance_brute(&p, &cap);
            assert!((exact.distance - brute).abs() < 1e-6, "exact {} brute {}", exact.distance, brute);
            // Witness point on B lies on the surface: its own distance is ~0.
            let on_surface = capsule_distance_brute(&exact.point_on_b, &cap);
            assert!(on_surface.abs() < 1e-6);
            // And it realises the distance.
            assert!(((exact.point_on_b - p).norm() - exact.distance.abs()).abs() < 1e-9 || exact.distance < 0.0);
        }
    }

    #[test]
    fn segment_segment_matches_brute_force_and_is_symmetric() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..300 {
            let p = Segment::new(rp(&mut rng, 1.0), rp(&mut rng, 1.0));
            let q = Segment::new(rp(&mut rng, 1.0), rp(&mut rng, 1.0));
            let d = segment_segment(&p, &q).unwrap();
            let d_rev = segment_segment(&q, &p).unwrap();
            assert!((d.distance - d_rev.distance).abs() < 1e-12);
            assert!(d.distance >= 0.0);
            // Sampling p with N steps misses the optimum by at most |p|/N
            // (the distance is 1-Lipschitz along p).
            let n = 2000;
            let mut brute = f64::INFINITY;
            for i in 0..=n {
                let pt = p.at(i as f64 / n as f64);
                let t = closest_parameter_on_segment(&pt, &q);
                brute = brute.min((pt - q.at(t)).norm());
            }
            let bound = (p.b - p.a).norm() / n as f64 + 1e-12;
            assert!(d.distance <= brute + 1e-12);
            assert!(brute - d.distance <= bound, "exact {} brute {}", d.distance, brute);
            assert!(((d.point_on_b - d.point_on_a).norm() - d.distance).abs() < 1e-12);
        }
    }

    #[test]
    fn capsule_capsule_matches_brute_force_and_is_symmetric() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for i in 0..200 {
            let a = random_capsule(&mut rng, i % 3 == 0);
            let b = random_capsule(&mut rng, i % 2 == 0);
            let d = capsule_capsule(&a, &b).unwrap();
            let d_rev = capsule_capsule(&b, &a).unwrap();
            assert!((d.distance - d_rev.distance).abs() < 1e-9, "{} vs {}", d.distance, d_rev.distance);
            // The gap along A's axis is Lipschitz with constant
            // √(1 + (Δr/L)²)·L per unit parameter: sampling misses by at most that / N.
            let n = 2000;
            let mut brute = f64::INFINITY;
            for k in 0..=n {
                let s = k as f64 / n as f64;
                let c = a.axis().at(s);
                let r = a.radius_a + (a.radius_b - a.radius_a) * s;
                brute = brute.min(point_capsule(&c, &b).unwrap().distance - r);
            }
            let len = (a.b - a.a).norm();
            let bound = (len + (a.radius_b - a.radius_a).abs()) / n as f64 + 1e-9;
            assert!(d.distance <= brute + 1e-9);
            assert!(brute - d.distance <= bound, "exact {} brute {}", d.distance, brute);
        }
    }

    #[test]
    fn sphere_queries_are_symmetric_and_non_negative_outside_contact() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..300 {
            let a = Sphere::new(rp(&mut rng, 1.0), rng.random_range(0.0..0.2));
            let b = Sphere::new(rp(&mut rng, 1.0), rng.random_range(0.0..0.2));
            let ab = sphere_sphere(&a, &b).unwrap();
            let ba = sphere_sphere(&b, &a).unwrap();
            assert!((ab.distance - ba.distance).abs() < 1e-15);
            let centres = (a.center - b.center).norm();
            if centres > a.radius + b.radius {
                assert!(ab.distance >= 0.0);
            }
            let cap = random_capsule(&mut rng, true);
            let sc = sphere_capsule(&a, &cap).unwrap();
            let pc = point_capsule(&a.center, &cap).unwrap();
            assert!((sc.distance - (pc.distance - a.radius)).abs() < 1e-12);
            // Sphere vs capsule equals capsule-capsule with a zero-length capsule.
            let as_cap = Capsule::new(a.center, a.center, a.radius);
            let cc = capsule_capsule(&as_cap, &cap).unwrap();
            assert!((cc.distance - sc.distance).abs() < 1e-9);
        }
    }

    #[test]
    fn point_segment_and_point_sphere_by_hand() {
        let seg = Segment::new(Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0));
        let d = point_segment(&Point3::new(0.5, 2.0, 0.0), &seg).unwrap();
        assert!((d.distance - 2.0).abs() < 1e-15);
        assert!((d.point_on_b - Point3::new(0.5, 0.0, 0.0)).norm() < 1e-15);
        let d = point_segment(&Point3::new(-3.0, 4.0, 0.0), &seg).unwrap();
        assert!((d.distance - 5.0).abs() < 1e-15);
        let s = Sphere::new(Point3::new(0.0, 0.0, 1.0), 0.25);
        let d = point_sphere(&Point3::origin(), &s).unwrap();
        assert!((d.distance - 0.75).abs() < 1e-15);
        assert!((d.point_on_b - Point3::new(0.0, 0.0, 0.75)).norm() < 1e-15);
    }

    #[test]
    fn tapered_capsule_by_hand() {
        // Cone from r=0.2 at origin to r=0.1 at x=1; a point far above the
        // middle sees the slanted side, whose distance the hull gives exactly.
        let cap = Capsule::tapered(Point3::origin(), Point3::new(1.0, 0.0, 0.0), 0.2, 0.1);
        let p = Point3::new(0.5, 1.0, 0.0);
        // Side line between tangent points; slope angle sinβ = Δr/L = 0.1.
        let sin_b: f64 = 0.1;
        let cos_b = (1.0 - sin_b * sin_b).sqrt();
        // Distance from p to the tangent plane of the cone side.
        // The side is the line offset by r(t)/cosβ from the axis at slope −0.1.
        // Implicit: y·cosβ + x·sinβ − 0.2 = 0 (through the tangency of both balls).
        let expected = p.y * cos_b + p.x * sin_b - 0.2;
        let d = point_capsule(&p, &cap).unwrap();
        assert!((d.distance - expected).abs() < 1e-12, "{} vs {}", d.distance, expected);
    }

    #[test]
    fn degenerate_inputs_give_finite_answers_or_errors() {
        let p = Point3::new(0.1, 0.2, 0.3);
        // Zero-length segment and capsule.
        let seg = Segment::new(p, p);
        let d = segment_segment(&seg, &seg).unwrap();
        assert_eq!(d.distance, 0.0);
        assert!(d.normal.iter().all(|v| v.is_finite()));
        let cap = Capsule::new(p, p, 0.1);
        let d = point_capsule(&p, &cap).unwrap();
        assert!((d.distance + 0.1).abs() < 1e-15);
        assert!(d.point_on_b.coords.iter().all(|v| v.is_finite()));
        let d = capsule_capsule(&cap, &cap).unwrap();
        assert!(d.distance.is_finite());
        // Point on the axis of a capsule.
        let cap = Capsule::new(Point3::origin(), Point3::new(1.0, 0.0, 0.0), 0.1);
        let d = point_capsule(&Point3::new(0.5, 0.0, 0.0), &cap).unwrap();
        assert!((d.distance + 0.1).abs() < 1e-15);
        assert!((d.normal.norm() - 1.0).abs() < 1e-12);
        // Parallel segments.
        let a = Segment::new(Point3::origin(), Point3::new(1.0, 0.0, 0.0));
        let b = Segment::new(Point3::new(0.2, 1.0, 0.0), Point3::new(1.5, 1.0, 0.0));
        assert!((segment_segment(&a, &b).unwrap().distance - 1.0).abs() < 1e-12);
        // NaN and negative radius are errors.
        let nan = Point3::new(f64::NAN, 0.0, 0.0);
        assert!(point_sphere(&nan, &Sphere::new(p, 0.1)).is_err());
        assert!(sphere_capsule(&Sphere::new(p, -0.1), &cap).is_err());
        assert!(capsule_capsule(&Capsule::new(nan, p, 0.1), &cap).is_err());
        assert!(segment_segment(&Segment::new(nan, p), &a).is_err());
        assert!(sphere_capsule(&Sphere::new(p, f64::INFINITY), &cap).is_err());
    }
}
