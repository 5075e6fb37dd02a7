//! Primitive shapes for proximity queries: spheres on the robot, capsules on
//! the operator (section 5.2), and segments.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

/// A ball of `radius` metres about `center`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sphere {
    /// Centre of the ball.
    pub center: Point3<f64>,
    /// Radius in metres (≥ 0).
    pub radius: f64,
}

impl Sphere {
    /// A sphere from its centre and radius.
    pub fn new(center: Point3<f64>, radius: f64) -> Self {
        Self { center, radius }
    }
}

/// The straight segment from `a` to `b`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// First end point.
    pub a: Point3<f64>,
    /// Second end point.
    pub b: Point3<f64>,
}

impl Segment {
    /// A segment between two points (they may coincide).
    pub fn new(a: Point3<f64>, b: Point3<f64>) -> Self {
        Self { a, b }
    }

    /// The point at parameter `t ∈ [0, 1]` along the segment.
    pub fn at(&self, t: f64) -> Point3<f64> {
        self.a + (self.b - self.a) * t
    }
}

/// A capsule: the convex hull of a ball of `radius_a` at `a` and a ball of
/// `radius_b` at `b`. With equal radii it is the usual cylinder with
/// hemispherical caps; with unequal radii it is the cone-capped shape that
/// section 5.2 allows for limbs thicker at one end. Equivalently, it is the
/// union of the balls whose centre and radius vary linearly from one end to
/// the other.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Capsule {
    /// Axis end point with radius `radius_a`.
    pub a: Point3<f64>,
    /// Axis end point with radius `radius_b`.
    pub b: Point3<f64>,
    /// Radius at `a` in metres.
    pub radius_a: f64,
    /// Radius at `b` in metres.
    pub radius_b: f64,
}

impl Capsule {
    /// A capsule of constant radius.
    pub fn new(a: Point3<f64>, b: Point3<f64>, radius: f64) -> Self {
        Self { a, b, radius_a: radius, radius_b: radius }
    }

    /// A capsule whose radius changes linearly from `radius_a` to `radius_b`.
    pub fn tapered(a: Point3<f64>, b: Point3<f64>, radius_a: f64, radius_b: f64) -> Self {
        Self { a, b, radius_a, radius_b }
    }

    /// The capsule's axis.
    pub fn axis(&self) -> Segment {
        Segment::new(self.a, self.b)
    }

    /// Whether both radii are the same (to 1e-12 m).
    pub fn is_uniform(&self) -> bool {
        (self.radius_a - self.radius_b).abs() <= 1e-12
    }
}
