//! Core geometry of recell: frames and rigid transforms, point-set
//! registration, and primitive shapes with exact distances.
//!
//! Transforms follow the `a_from_b` convention: `world_from_base` maps a point
//! given in the base frame into the world frame, so that
//! `world_from_base * base_from_tcp == world_from_tcp`. The dissertation's
//! `ᴬA_B` is `a_from_b`. All lengths are metres, all angles radians.
#![warn(missing_docs)]

pub mod bases;
pub mod distance;
pub mod distance_box;
pub mod error;
pub mod frames;
pub mod handeye;
pub mod limits;
pub mod planar;
pub mod registration;
pub mod shapes;
pub mod skeleton;

pub use error::GeometryError;
pub use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
