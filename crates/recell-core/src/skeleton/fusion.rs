//! Fusion of several cameras' frames into one skeleton in the world frame.

use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

use super::{JOINT_COUNT, JointId, SkeletonError, SkeletonFrame, TrackingState};

/// Parameters of the multi-camera fusion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FusionParams {
    /// Frames older than this are ignored, s.
    pub max_age_s: f64,
    /// Weight of a tracked observation in the average.
    pub tracked_weight: f64,
    /// Weight of an inferred observation (used only when no fresh camera
    /// tracks the joint).
    pub inferred_weight: f64,
}

impl Default for FusionParams {
    /// 100 ms age limit (three Kinect frames at 30 Hz), weights 1 and 0.3.
    fn default() -> Self {
        Self { max_age_s: 0.1, tracked_weight: 1.0, inferred_weight: 0.3 }
    }
}

/// The operator's skeleton in the world frame after fusion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusedSkeleton {
    /// Time of the newest frame used, s.
    pub time_s: f64,
    /// Joint positions in the world frame (origin when not tracked).
    pub joints: [Point3<f64>; JOINT_COUNT],
    /// Best state among the fresh cameras, per joint.
    pub states: [TrackingState; JOINT_COUNT],
    /// How many cameras contributed to each joint.
    pub contributors: [u8; JOINT_COUNT],
    /// Number of fresh cameras.
    pub fresh_cameras: usize,
}

impl FusedSkeleton {
    /// One camera's frame (already in the world frame) taken as the fused
    /// skeleton: for ground truth in simulation and single-source inputs.
    pub fn from_single(frame: &SkeletonFrame) -> Self {
        Self {
            time_s: frame.time_s,
            joints: frame.joints,
            states: frame.states,
            contributors: [1; JOINT_COUNT],
            fresh_cameras: 1,
        }
    }

    /// The position of one joint.
    pub fn joint(&self, id: JointId) -> Point3<f64> {
        self.joints[id.index()]
    }

    /// Whether a joint has a usable position (tracked or inferred).
    pub fn is_known(&self, id: JointId) -> bool {
        self.states[id.index()] != TrackingState::NotTracked
    }
}

/// Fuses the latest frame of each camera into the world frame.
/// `world_from_camera[c]` is camera c's pose; `latest[c]` its newest frame
/// (or `None`). Frames with `now_s − time_s > max_age_s`, frames from the
/// future, and non-finite joint positions are ignored. Per joint only the
/// observations with the best state present take part, averaged with their
/// state's weight. Errors when no camera is fresh. Allocation-free.
pub fn fuse(
    world_from_camera: &[Isometry3<f64>],
    latest: &[Option<SkeletonFrame>],
    now_s: f64,
    params: &FusionParams,
) -> Result<FusedSkeleton, SkeletonError> {
    let mut fused = FusedSkeleton {
        time_s: f64::NEG_INFINITY,
        joints: [Point3::origin(); JOINT_COUNT],
        states: [TrackingState::NotTracked; JOINT_COUNT],
        contributors: [0; JOINT_COUNT],
        fresh_cameras: 0,
    };
    let is_fresh = |f: &SkeletonFrame| {
        let age = now_s - f.time_s;
        age.is_finite() && age >= -1e-9 && age <= params.max_age_s
    };
    // Best state per joint over the fresh cameras.
    for frame in latest.iter().flatten() {
        if (frame.camera as usize) >= world_from_camera.len() {
            return Err(SkeletonError::UnknownCamera { camera: frame.camera, cameras: world_from_camera.len() });
        }
        if !is_fresh(frame) {
            continue;
        }
        fused.fresh_cameras += 1;
        fused.time_s = fused.time_s.max(frame.time_s);
        for k in 0..JOINT_COUNT {
            if frame.joints[k].coords.iter().all(|v| v.is_finite()) {
                fused.states[k] = fused.states[k].max(frame.states[k]);
            }
        }
    }
    if fused.fresh_cameras == 0 {
        return Err(SkeletonError::NoFreshCamera { now_s, max_age_s: params.max_age_s });
    }
    let mut sums = [nalgebra::Vector3::zeros(); JOINT_COUNT];
    let mut weights = [0.0; JOINT_COUNT];
    for frame in latest.iter().flatten().filter(|f| is_fresh(f)) {
        let world_from_this = &world_from_camera[frame.camera as usize];
        for k in 0..JOINT_COUNT {
            let state = frame.states[k];
            if state == TrackingState::NotTracked
                || state != fused.states[k]
                || !frame.joints[k].coords.iter().all(|v| v.is_finite())
            {
                continue;
            }
            let w = match state {
                TrackingState::Tracked => params.tracked_weight,
                _ => params.inferred_weight,
            };
            sums[k] += (world_from_this * frame.joints[k]).coords * w;
            weights[k] += w;
            fused.contributors[k] += 1;
        }
    }
    for k in 0..JOINT_COUNT {
        if weights[k] > 0.0 {
            fused.joints[k] = Point3::from(sums[k] / weights[k]);
        } else {
            fused.states[k] = TrackingState::NotTracked;
        }
    }
    Ok(fused)
}
