//! The operator from the Azure Kinect ROS driver's body tracking
//! (`[ros] skeleton = "azure-kinect"`).
//!
//! The driver (microsoft/Azure_Kinect_ROS_Driver, `src/k4a_ros_device.cpp`:
//! `bodyPublisherThread`, `getBodyMarker`) publishes one
//! `visualization_msgs/MarkerArray` on `body_tracking_data` per body frame
//! of the Body Tracking SDK: for every tracked body, one `SPHERE` marker
//! per joint of the SDK's 32 (`k4abt_joint_id_t` order), `id = body id ×
//! 100 + joint index`, the position in metres (the SDK's millimetres / 1000)
//! in `depth_camera_link` (with the driver's `tf_prefix`), stamped with the
//! capture time, lifetime 0.25 s; with nobody in view, an empty array. The
//! markers carry no confidence level: every joint counts as tracked.
//!
//! The 32 joints become recell's 25 with
//! [`recell_core::skeleton::from_azure_kinect`]. Bodies are kept apart by
//! their id, as the file readers do (`recell_body`'s `TrackedBody`): the
//! runtime follows one operator per camera, the body it first chose, for
//! as long as that id is tracked; when it is not (or at the start), the
//! body whose pelvis is nearest the workstation (the workbench's centre,
//! where the operator works) becomes the operator. Other bodies are not handed to the
//! runtime, which models one operator.

use nalgebra::{Isometry3, Point3};
use recell_core::skeleton::{AZURE_JOINT_COUNT, SkeletonFrame, from_azure_kinect};

use crate::msg::{Marker, MarkerArray, Time};

/// Marker ids are `body id × ID_STRIDE + joint index`.
pub const ID_STRIDE: i32 = 100;

/// Most bodies accepted in one message (the SDK tracks a handful).
pub const MAX_BODIES: usize = 16;

/// The `PELVIS` joint of the Body Tracking SDK.
const PELVIS: usize = 0;

/// The confidence the markers do not carry: `K4ABT_JOINT_CONFIDENCE_MEDIUM`.
const MEDIUM: u8 = 2;

/// One body of a message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// The tracker's body id.
    pub id: u32,
    /// The camera (index of `body_frames`, and of the cell's Kinects).
    pub camera: usize,
    /// The 32 joints in the camera's frame, m.
    pub joints_m: [Point3<f64>; AZURE_JOINT_COUNT],
}

/// The bodies of one `/body_tracking_data` message.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrackedBodies {
    /// The capture time (the markers' stamp; zero for an empty message).
    pub stamp: Time,
    /// The bodies, in the order of their first marker.
    pub bodies: Vec<Body>,
}

/// A frame name as tf2 compares them: without a leading slash.
fn frame(name: &str) -> &str {
    name.strip_prefix('/').unwrap_or(name)
}

/// Reads a message: markers that add (others are skipped) in one of
/// `frames`, with an id ≥ 0 whose joint index is below 32, each joint of
/// each body once, every body with all 32 joints, finite positions, at most
/// [`MAX_BODIES`] bodies. Says which marker is wrong otherwise.
pub fn read(message: &MarkerArray, frames: &[String]) -> Result<TrackedBodies, String> {
    let mut out = TrackedBodies::default();
    let mut seen: Vec<[bool; AZURE_JOINT_COUNT]> = Vec::new();
    for (k, m) in message.markers.iter().enumerate() {
        if m.action != Marker::ADD {
            continue;
        }
        let at = |why: String| format!("marker {k} (id {}): {why}", m.id);
        if m.id < 0 {
            return Err(at("a negative id".into()));
        }
        let (id, joint) = ((m.id / ID_STRIDE) as u32, (m.id % ID_STRIDE) as usize);
        if joint >= AZURE_JOINT_COUNT {
            return Err(at(format!("joint index {joint}, the Body Tracking SDK has {AZURE_JOINT_COUNT}")));
        }
        let Some(camera) = frames.iter().position(|f| frame(f) == frame(&m.header.frame_id)) else {
            return Err(at(format!("frame '{}' is none of body_frames {frames:?}", m.header.frame_id)));
        };
        if !m.pose.is_finite() {
            return Err(at("a position that is not finite".into()));
        }
        let b = match out.bodies.iter().position(|b| b.id == id && b.camera == camera) {
            Some(b) => b,
            None => {
                if out.bodies.len() == MAX_BODIES {
                    return Err(at(format!("more than {MAX_BODIES} bodies")));
                }
                if out.bodies.is_empty() {
                    out.stamp = m.header.stamp;
                }
                out.bodies.push(Body { id, camera, joints_m: [Point3::origin(); AZURE_JOINT_COUNT] });
                seen.push([false; AZURE_JOINT_COUNT]);
                out.bodies.len() - 1
            }
        };
        if std::mem::replace(&mut seen[b][joint], true) {
            return Err(at(format!("joint {joint} of body {id} twice")));
        }
        let p = &m.pose.position;
        out.bodies[b].joints_m[joint] = Point3::new(p.x, p.y, p.z);
    }
    for (body, joints) in out.bodies.iter().zip(&seen) {
        let missing = joints.iter().filter(|s| !**s).count();
        if missing > 0 {
            return Err(format!("body {} has {missing} of its {AZURE_JOINT_COUNT} joints missing", body.id));
        }
    }
    Ok(out)
}

/// Follows the operator among the tracked bodies, one per camera, by id.
#[derive(Debug, Clone)]
pub struct OperatorTracker {
    world_from_cameras: Vec<Isometry3<f64>>,
    workstation: Point3<f64>,
    followed: Vec<Option<u32>>,
}

impl OperatorTracker {
    /// A tracker for cameras at `world_from_cameras`, choosing new operators
    /// nearest `workstation` (world frame).
    pub fn new(world_from_cameras: Vec<Isometry3<f64>>, workstation: Point3<f64>) -> Self {
        let followed = vec![None; world_from_cameras.len()];
        Self { world_from_cameras, workstation, followed }
    }

    /// The body followed as the operator on `camera`.
    pub fn followed(&self, camera: usize) -> Option<u32> {
        self.followed.get(camera).copied().flatten()
    }

    /// The operator's skeleton frame (time `time_s`) for each camera that
    /// sees bodies in `tracked`.
    pub fn frames(&mut self, tracked: &TrackedBodies, time_s: f64) -> Vec<SkeletonFrame> {
        let mut out = Vec::new();
        for camera in 0..self.world_from_cameras.len() {
            let mut on_camera = tracked.bodies.iter().filter(|b| b.camera == camera).peekable();
            if on_camera.peek().is_none() {
                continue;
            }
            let kept =
                self.followed[camera].and_then(|id| tracked.bodies.iter().find(|b| b.camera == camera && b.id == id));
            let operator = match kept {
                Some(b) => b,
                None => {
                    let world_from_camera = self.world_from_cameras[camera];
                    let distance = |b: &Body| {
                        let p = world_from_camera * b.joints_m[PELVIS];
                        (p.x - self.workstation.x).hypot(p.y - self.workstation.y)
                    };
                    let nearest = on_camera.min_by(|a, b| distance(a).total_cmp(&distance(b)));
                    let Some(b) = nearest else { continue };
                    self.followed[camera] = Some(b.id);
                    b
                }
            };
            out.push(from_azure_kinect(time_s, camera as u32, &operator.joints_m, &[MEDIUM; AZURE_JOINT_COUNT]));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Header, Point, Pose};
    use recell_core::skeleton::{JointId, TrackingState};

    /// The driver's markers for `bodies` (id, pelvis x in the camera frame).
    fn message(bodies: &[(u32, f64)], frame_id: &str) -> MarkerArray {
        let mut markers = Vec::new();
        for &(id, x) in bodies {
            for j in 0..AZURE_JOINT_COUNT {
                markers.push(Marker {
                    header: Header { stamp: Time { sec: 7, nanosec: 0 }, frame_id: frame_id.into() },
                    id: id as i32 * ID_STRIDE + j as i32,
                    kind: Marker::SPHERE,
                    pose: Pose {
                        position: Point { x: x + 0.01 * j as f64, y: -0.02 * j as f64, z: 2.0 },
                        ..Pose::default()
                    },
                    ..Marker::default()
                });
            }
        }
        MarkerArray { markers }
    }

    fn frames() -> Vec<String> {
        vec!["depth_camera_link".into()]
    }

    #[test]
    fn markers_become_bodies_by_id() {
        let tracked = read(&message(&[(1, 0.0), (3, 1.0)], "depth_camera_link"), &frames()).unwrap();
        assert_eq!(tracked.bodies.len(), 2);
        assert_eq!((tracked.bodies[0].id, tracked.bodies[1].id), (1, 3));
        assert_eq!(tracked.stamp.sec, 7);
        let hand_tip = &tracked.bodies[1].joints_m[16];
        assert!((hand_tip.x - 1.16).abs() < 1e-12 && (hand_tip.y + 0.32).abs() < 1e-12);
        // With the driver's tf_prefix named in body_frames.
        let prefixed = vec!["k4a/depth_camera_link".to_string()];
        assert!(read(&message(&[(1, 0.0)], "/k4a/depth_camera_link"), &prefixed).is_ok());
        // Nobody in view: an empty message, no bodies.
        assert!(read(&MarkerArray::default(), &frames()).unwrap().bodies.is_empty());
    }

    #[test]
    fn malformed_markers_are_refused_with_the_marker_named() {
        let mut m = message(&[(1, 0.0)], "depth_camera_link");
        m.markers.pop();
        let e = read(&m, &frames()).unwrap_err();
        assert!(e.contains("body 1") && e.contains("1 of its 32"), "{e}");
        let mut m = message(&[(1, 0.0)], "depth_camera_link");
        m.markers[5].id = ID_STRIDE + 40;
        assert!(read(&m, &frames()).unwrap_err().contains("joint index 40"));
        let mut m = message(&[(1, 0.0)], "depth_camera_link");
        m.markers[5].id = ID_STRIDE + 4;
        assert!(read(&m, &frames()).unwrap_err().contains("twice"));
        let mut m = message(&[(1, 0.0)], "depth_camera_link");
        m.markers[3].pose.position.z = f64::INFINITY;
        assert!(read(&m, &frames()).unwrap_err().contains("marker 3"));
        let e = read(&message(&[(1, 0.0)], "rgb_camera_link"), &frames()).unwrap_err();
        assert!(e.contains("rgb_camera_link"), "{e}");
        let many: Vec<(u32, f64)> = (0..17).map(|i| (i, 0.0)).collect();
        assert!(read(&message(&many, "depth_camera_link"), &frames()).unwrap_err().contains("more than 16"));
        // Deletions are no bodies.
        let mut m = message(&[(1, 0.0)], "depth_camera_link");
        m.markers.iter_mut().for_each(|k| k.action = Marker::DELETEALL);
        assert!(read(&m, &frames()).unwrap().bodies.is_empty());
    }

    #[test]
    fn the_operator_is_followed_by_id() {
        // The camera 3 m from the workstation, looking at it along x.
        let world_from_camera = Isometry3::translation(-3.0, 0.0, 1.0);
        let mut tracker = OperatorTracker::new(vec![world_from_camera], Point3::new(0.0, 0.0, 0.0));
        // Body 4 stands 0.5 m from the workstation, body 2 farther away: 4 is the operator.
        let both = read(&message(&[(2, 1.0), (4, 2.5)], "depth_camera_link"), &frames()).unwrap();
        let f = tracker.frames(&both, 1.0);
        assert_eq!(f.len(), 1);
        assert_eq!(tracker.followed(0), Some(4));
        assert!((f[0].joint(JointId::SpineBase).x - 2.5).abs() < 1e-12);
        assert_eq!(f[0].states[JointId::Head as usize], TrackingState::Tracked);
        // Body 2 walks up to the workstation: the operator is still body 4.
        let swapped = read(&message(&[(2, 3.0), (4, 2.0)], "depth_camera_link"), &frames()).unwrap();
        let f = tracker.frames(&swapped, 1.1);
        assert_eq!(tracker.followed(0), Some(4));
        assert!((f[0].joint(JointId::SpineBase).x - 2.0).abs() < 1e-12);
        // Body 4 leaves: the one left becomes the operator.
        let alone = read(&message(&[(2, 3.0)], "depth_camera_link"), &frames()).unwrap();
        let f = tracker.frames(&alone, 1.2);
        assert_eq!((tracker.followed(0), f[0].time_s), (Some(2), 1.2));
        // Nobody in view: no frame (the supervisor's age limit stops the robot).
        assert!(tracker.frames(&TrackedBodies::default(), 1.3).is_empty());
    }
}
