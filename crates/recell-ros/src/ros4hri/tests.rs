//! The ROS4HRI reader against transforms built as `hri_fullbody` and a
//! `robot_state_publisher` on human_description's URDF publish them.

use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use recell_core::skeleton::{FusionParams, JointId, TrackingState, fuse};

use super::*;
use crate::msg::{Header, Quaternion, Transform, TransformStamped, Vector3 as MsgVector3};

/// Body height of the URDF instances, m (the xacro's default).
const HEIGHT_M: f64 = 1.65;
/// The camera frame the tracker publishes `body_<id>` in.
const CAMERA: &str = "camera_color_optical_frame";

/// The proportions of human_description's `human-tpl.xacro` for `HEIGHT_M`.
struct Urdf {
    head_radius: f64,
    neck: f64,
    neck_shoulder: f64,
    upper_arm: f64,
    forearm: f64,
    torso: f64,
    waist: f64,
    thigh: f64,
    tibia: f64,
}

fn urdf() -> Urdf {
    let u = HEIGHT_M / 7.5;
    Urdf {
        head_radius: u / 2.0,
        neck: u * 0.25,
        neck_shoulder: u * 0.8,
        upper_arm: u * 1.6,
        forearm: u,
        torso: u * 2.75,
        waist: u * 1.2,
        thigh: u * 1.5,
        tibia: u * 2.0,
    }
}

fn tf(parent: &str, child: &str, iso: Isometry3<f64>, stamp_s: f64) -> TransformStamped {
    let (v, q) = (iso.translation.vector, iso.rotation);
    TransformStamped {
        header: Header { stamp: Time::from_secs(stamp_s), frame_id: parent.into() },
        child_frame_id: child.into(),
        transform: Transform {
            translation: MsgVector3 { x: v.x, y: v.y, z: v.z },
            rotation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w },
        },
    }
}

fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::translation(x, y, z)
}

/// What a robot_state_publisher on the URDF of body `id` publishes, all
/// joints at zero but the left elbow at `elbow_rad`: (`/tf`, `/tf_static`).
fn urdf_links(id: &str, elbow_rad: f64, stamp_s: f64) -> (TFMessage, TFMessage) {
    let d = urdf();
    let n = |link: &str| format!("{link}_{id}");
    let mut moving = Vec::new();
    let mut fixed = Vec::new();
    let mut joint = |parent: &str, child: &str, iso: Isometry3<f64>, is_fixed: bool| {
        let t = tf(&n(parent), &n(child), iso, stamp_s);
        if is_fixed { fixed.push(t) } else { moving.push(t) }
    };
    joint("body", "waist", Isometry3::identity(), false);
    joint("waist", "torso", at(0.0, 0.0, d.torso), true);
    joint("torso", "r_head", at(0.0, 0.0, d.neck), false);
    joint("r_head", "y_head", Isometry3::identity(), false);
    joint("y_head", "p_head", Isometry3::identity(), false);
    joint("p_head", "head", at(d.head_radius / 2.0, 0.0, d.head_radius), true);
    for (s, reflect) in [("l", 1.0), ("r", -1.0)] {
        joint("torso", &format!("{s}_y_shoulder"), at(0.0, reflect * d.neck_shoulder, 0.0), false);
        joint(&format!("{s}_y_shoulder"), &format!("{s}_p_shoulder"), Isometry3::identity(), false);
        joint(&format!("{s}_p_shoulder"), &format!("{s}_shoulder"), Isometry3::identity(), false);
        // The elbow turns about -y (the xacro's axis "0 -1 0").
        let q = if s == "l" { elbow_rad } else { 0.0 };
        let elbow = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, -d.upper_arm),
            UnitQuaternion::from_axis_angle(&-Vector3::y_axis(), q),
        );
        joint(&format!("{s}_shoulder"), &format!("{s}_elbow"), elbow, false);
        joint(&format!("{s}_elbow"), &format!("{s}_wrist"), at(0.0, 0.0, -d.forearm), true);
        joint("body", &format!("{s}_y_hip"), at(0.0, reflect * d.waist / 2.0, 0.0), false);
        joint(&format!("{s}_y_hip"), &format!("{s}_p_hip"), Isometry3::identity(), false);
        joint(&format!("{s}_p_hip"), &format!("{s}_hip"), Isometry3::identity(), false);
        joint(&format!("{s}_hip"), &format!("{s}_knee"), at(0.0, 0.0, -d.thigh), false);
        joint(&format!("{s}_knee"), &format!("{s}_ankle"), at(0.0, 0.0, -d.tibia), true);
    }
    (TFMessage { transforms: moving }, TFMessage { transforms: fixed })
}

/// `body_<id>` as hri_fullbody sends it: in the optical frame (x right, y
/// down, z forward), the body's z up and facing the camera.
fn camera_from_body(x: f64, z: f64) -> Isometry3<f64> {
    // Body x (forward) towards the camera (-z optical), body z up (-y optical).
    let r = nalgebra::Rotation3::from_basis_unchecked(&[-Vector3::z(), Vector3::x(), -Vector3::y()]);
    Isometry3::from_parts(Translation3::new(x, 0.2, z), UnitQuaternion::from_rotation_matrix(&r))
}

fn body_tf(id: &str, camera_from_body: Isometry3<f64>, stamp_s: f64) -> TFMessage {
    TFMessage { transforms: vec![tf(CAMERA, &format!("body_{id}"), camera_from_body, stamp_s)] }
}

fn list(ids: &[&str]) -> IdsList {
    IdsList { header: Header::default(), ids: ids.iter().map(|s| s.to_string()).collect() }
}

/// A store with body `id` complete: its links, then `body_<id>`.
fn with_body(store: &mut HriBodies, id: &str, at: Isometry3<f64>, elbow_rad: f64, received: Instant) {
    let (moving, fixed) = urdf_links(id, elbow_rad, 1.0);
    assert_eq!(store.take_transforms(&fixed, true, received), Ok(fixed.transforms.len()));
    assert_eq!(store.take_transforms(&moving, false, received), Ok(moving.transforms.len()));
    assert_eq!(store.take_transforms(&body_tf(id, at, 1.0), false, received), Ok(1));
}

fn store() -> HriBodies {
    HriBodies::new(&[CAMERA.to_string()])
}

/// The operator's frames, timed by arrival after `t0`.
fn frames(op: &mut HriOperator, store: &HriBodies, t0: Instant) -> Vec<SkeletonFrame> {
    let mut out = Vec::new();
    op.frames(store, |_, received| received.saturating_duration_since(t0).as_secs_f64(), &mut out);
    out
}

fn close(a: Point3<f64>, b: Point3<f64>) -> bool {
    (a - b).norm() < 1e-9
}

#[test]
fn frame_names_become_links_and_ids() {
    assert_eq!(parse_frame("l_wrist_ab3d5"), Some((Link::LWrist, "ab3d5")));
    assert_eq!(parse_frame("/body_x"), Some((Link::Body, "x")));
    assert_eq!(parse_frame("r_y_shoulder_q_1"), Some((Link::RYShoulder, "q_1")));
    assert_eq!(parse_frame("head_ff"), Some((Link::Head, "ff")));
    assert_eq!(parse_frame("p_head_ff"), Some((Link::PHead, "ff")));
    for other in ["base_link", "body_", "torso", "face_ab3d5", "l_hand_x"] {
        assert_eq!(parse_frame(other), None, "{other}");
    }
    assert_eq!(Link::ALL.len(), LINK_COUNT);
    assert!(Link::ALL.iter().enumerate().all(|(k, l)| l.index() == k));
}

#[test]
fn the_urdf_links_become_the_skeleton() {
    use JointId as J;
    let t0 = Instant::now();
    let mut s = store();
    s.take_tracked(&list(&["abcde"])).unwrap();
    let camera_from_body = camera_from_body(0.3, 2.0);
    let elbow = 1.2;
    with_body(&mut s, "abcde", camera_from_body, elbow, t0);
    let mut op = HriOperator::new(vec![Isometry3::identity()], Point3::origin());
    let f = frames(&mut op, &s, t0);
    assert_eq!((f.len(), op.followed(0)), (1, Some("abcde")));
    let f = &f[0];
    // The joints, from the URDF's proportions, in the body's frame.
    let d = urdf();
    let body = |x: f64, y: f64, z: f64| camera_from_body * Point3::new(x, y, z);
    let elbow_at = body(0.0, d.neck_shoulder, d.torso - d.upper_arm);
    let wrist_at = body(d.forearm * elbow.sin(), d.neck_shoulder, d.torso - d.upper_arm - d.forearm * elbow.cos());
    let expected = [
        (J::SpineBase, body(0.0, 0.0, 0.0)),
        (J::SpineShoulder, body(0.0, 0.0, d.torso)),
        (J::Neck, body(0.0, 0.0, d.torso + d.neck)),
        (J::Head, body(0.0, 0.0, d.torso + d.neck + d.head_radius)),
        (J::ShoulderLeft, body(0.0, d.neck_shoulder, d.torso)),
        (J::ElbowLeft, elbow_at),
        (J::WristLeft, wrist_at),
        (J::ShoulderRight, body(0.0, -d.neck_shoulder, d.torso)),
        (J::WristRight, body(0.0, -d.neck_shoulder, d.torso - d.upper_arm - d.forearm)),
        (J::HipLeft, body(0.0, d.waist / 2.0, 0.0)),
        (J::KneeLeft, body(0.0, d.waist / 2.0, -d.thigh)),
        (J::AnkleRight, body(0.0, -d.waist / 2.0, -d.thigh - d.tibia)),
    ];
    for (joint, p) in expected {
        assert!(close(f.joint(joint), p), "{joint:?} at {}, expected {p}", f.joint(joint));
        assert_eq!(f.state(joint), TrackingState::Tracked, "{joint:?}");
    }
    // The hand goes on along the forearm.
    let tip = wrist_at + (wrist_at - elbow_at) * HAND_PER_FOREARM;
    assert!(close(f.joint(J::HandTipLeft), tip), "{}", f.joint(J::HandTipLeft));
    assert!((HAND_PER_FOREARM * d.forearm - 0.163).abs() < 1e-3);
    let spine_mid = nalgebra::center(&body(0.0, 0.0, 0.0), &body(0.0, 0.0, d.torso));
    assert!(close(f.joint(J::SpineMid), spine_mid));
    for j in [J::SpineMid, J::HandLeft, J::HandTipLeft, J::HandRight, J::HandTipRight] {
        assert_eq!(f.state(j), TrackingState::Inferred, "{j:?}");
    }
    for j in [J::ThumbLeft, J::ThumbRight, J::FootLeft, J::FootRight] {
        assert_eq!(f.state(j), TrackingState::NotTracked, "{j:?}");
    }
    // Nothing new: no frame again.
    assert!(frames(&mut op, &s, t0).is_empty());
}

#[test]
fn every_link_straight_under_the_body_frame_also_reads() {
    // A tracker that publishes each link from body_<id> directly (REP 155:
    // "parented to the root body_<bodyID> frame").
    let t0 = Instant::now();
    let mut s = store();
    s.take_tracked(&list(&["b"])).unwrap();
    let flat: Vec<TransformStamped> = Link::ALL[1..]
        .iter()
        .enumerate()
        .map(|(k, l)| tf("body_b", &format!("{}_b", l.name()), at(0.01 * k as f64, 0.0, 0.5), 1.0))
        .collect();
    assert_eq!(s.take_transforms(&TFMessage { transforms: flat }, false, t0), Ok(LINK_COUNT - 1));
    s.take_transforms(&body_tf("b", at(0.0, 0.0, 3.0), 1.0), false, t0).unwrap();
    let mut op = HriOperator::new(vec![Isometry3::identity()], Point3::origin());
    let f = frames(&mut op, &s, t0);
    assert_eq!(f.len(), 1);
    // head_b is the 6th link after body: x = 0.05, z = 3.5 (its own origin).
    assert!(close(f[0].joint(JointId::Head), Point3::new(0.05, 0.0, 3.5)), "{}", f[0].joint(JointId::Head));
}

#[test]
fn a_missing_link_drops_the_frame_and_names_it() {
    let t0 = Instant::now();
    let mut s = store();
    s.take_tracked(&list(&["abcde"])).unwrap();
    let (moving, fixed) = urdf_links("abcde", 0.0, 1.0);
    s.take_transforms(&moving, false, t0).unwrap();
    s.take_transforms(&body_tf("abcde", camera_from_body(0.0, 2.0), 1.0), false, t0).unwrap();
    let mut op = HriOperator::new(vec![Isometry3::identity()], Point3::origin());
    // No /tf_static yet: the torso (a fixed joint) is missing.
    assert!(frames(&mut op, &s, t0).is_empty());
    assert_eq!(op.problem(0), Some("no transform of 'torso_abcde'"));
    s.take_transforms(&fixed, true, t0).unwrap();
    assert_eq!(frames(&mut op, &s, t0).len(), 1);
    assert_eq!(op.problem(0), None);
}

#[test]
fn bad_transforms_are_refused_with_the_frame_named() {
    let t0 = Instant::now();
    let mut s = store();
    s.take_tracked(&list(&["abcde"])).unwrap();
    let one = |t: TransformStamped| TFMessage { transforms: vec![t] };
    let mut nan = tf("l_elbow_abcde", "l_wrist_abcde", at(0.0, 0.0, -0.2), 1.0);
    nan.transform.translation.z = f64::NAN;
    let e = s.take_transforms(&one(nan), false, t0).unwrap_err();
    assert!(e.contains("'l_elbow_abcde' → 'l_wrist_abcde'") && e.contains("not finite"), "{e}");
    let mut skew = tf("l_elbow_abcde", "l_wrist_abcde", at(0.0, 0.0, -0.2), 1.0);
    skew.transform.rotation.w = 2.0;
    assert!(s.take_transforms(&one(skew), false, t0).unwrap_err().contains("not a rotation"));
    // hri_fullbody's body without a position estimate: at the camera.
    let e = s.take_transforms(&body_tf("abcde", Isometry3::identity(), 1.0), false, t0).unwrap_err();
    assert!(e.contains("'body_abcde'") && e.contains("0.000 m"), "{e}");
    let far = s.take_transforms(&body_tf("abcde", at(0.0, 0.0, 25.0), 1.0), false, t0).unwrap_err();
    assert!(far.contains("25.000 m"), "{far}");
    let long = tf("l_elbow_abcde", "l_wrist_abcde", at(0.0, 0.0, -2.0), 1.0);
    assert!(s.take_transforms(&one(long), false, t0).unwrap_err().contains("2.000 m long"));
    let e = s.take_transforms(&body_tf("abcde", at(0.0, 0.0, 2.0), 1.0), true, t0).unwrap_err();
    assert!(e.contains("may not be static"), "{e}");
    let e = s.take_transforms(&one(tf("base_link", "body_abcde", at(0.0, 0.0, 2.0), 1.0)), false, t0).unwrap_err();
    assert!(e.contains("none of body_frames"), "{e}");
    let e = s.take_transforms(&one(tf("l_elbow_xyz", "l_wrist_abcde", at(0.0, 0.0, -0.2), 1.0)), false, t0);
    assert!(e.unwrap_err().contains("not a link of body 'abcde'"));
    // Nothing was kept, and nothing became a frame.
    let mut op = HriOperator::new(vec![Isometry3::identity()], Point3::origin());
    assert!(frames(&mut op, &s, t0).is_empty() && op.followed(0).is_none());
    // A robot's own frames that only look like a body's are no error.
    let robot = TFMessage {
        transforms: vec![
            tf("torso_fixed_link", "torso_lift_link", at(0.0, 0.0, 0.3), 1.0),
            tf("torso_lift_link", "head_1_link", at(0.0, 0.0, 0.2), 1.0),
            tf("map", "odom", at(1.0, 0.0, 0.0), 1.0),
        ],
    };
    assert_eq!(s.take_transforms(&robot, false, t0), Ok(0));
}

#[test]
fn a_link_that_stops_ages_the_frame_and_static_ones_do_not() {
    let t0 = Instant::now();
    let mut s = store();
    s.take_tracked(&list(&["abcde"])).unwrap();
    let (moving, fixed) = urdf_links("abcde", 0.0, 1.0);
    // The fixed links long ago, the joints at t0, the body's position 1 s later.
    s.take_transforms(&fixed, true, t0).unwrap();
    let t1 = t0 + Duration::from_secs(100);
    s.take_transforms(&moving, false, t1).unwrap();
    let t2 = t1 + Duration::from_secs(1);
    s.take_transforms(&body_tf("abcde", camera_from_body(0.0, 2.0), 2.0), false, t2).unwrap();
    let mut op = HriOperator::new(vec![Isometry3::identity()], Point3::origin());
    let f = frames(&mut op, &s, t0);
    // As old as the joints (100 s), not the fixed links (0 s) nor the body (101 s).
    assert_eq!(f[0].time_s, 100.0);
    let sk = skeleton(&s, "abcde").unwrap();
    assert_eq!((sk.oldest_stamp.sec, sk.oldest_received), (1, t1));
    // So at 101 s the runtime's fusion finds no fresh camera: the robot stops.
    let params = FusionParams { max_age_s: 0.2, ..FusionParams::default() };
    assert!(fuse(&[Isometry3::identity()], &[Some(f[0])], 101.0, &params).is_err());
    assert!(fuse(&[Isometry3::identity()], &[Some(f[0])], 100.1, &params).is_ok());
    // The joints again: the frame is fresh.
    s.take_transforms(&moving, false, t2).unwrap();
    assert_eq!(frames(&mut op, &s, t0)[0].time_s, 101.0);
}

#[test]
fn a_body_that_leaves_the_tracked_list_is_dropped() {
    let t0 = Instant::now();
    let mut s = store();
    // The camera 3 m from the workstation, along its optical axis.
    let world_from_camera = Isometry3::translation(0.0, 0.0, -3.0);
    let mut op = HriOperator::new(vec![world_from_camera], Point3::origin());
    s.take_tracked(&list(&["near", "far"])).unwrap();
    // The bystander's frames first: its frame goes to the runtime, but it
    // is not followed while a listed body has not been placed.
    with_body(&mut s, "far", camera_from_body(2.0, 3.0), 0.0, t0);
    let f = frames(&mut op, &s, t0);
    assert_eq!((f.len(), op.followed(0)), (1, None));
    assert!((f[0].joint(JointId::SpineBase).x - 2.0).abs() < 1e-9);
    with_body(&mut s, "near", camera_from_body(0.3, 3.0), 0.0, t0);
    let f = frames(&mut op, &s, t0);
    assert_eq!((f.len(), op.followed(0)), (1, Some("near")));
    assert!((f[0].joint(JointId::SpineBase).x - 0.3).abs() < 1e-9);
    // "near" leaves the list (its tracker may still send its frames): "far" is the operator.
    s.take_tracked(&list(&["far"])).unwrap();
    s.take_transforms(&body_tf("near", camera_from_body(0.3, 3.0), 2.0), false, t0).unwrap();
    let f = frames(&mut op, &s, t0);
    assert_eq!((f.len(), op.followed(0)), (1, Some("far")));
    assert!((f[0].joint(JointId::SpineBase).x - 2.0).abs() < 1e-9);
    // "near" back in view, nearer: "far" stays the operator while tracked.
    s.take_tracked(&list(&["far", "near"])).unwrap();
    let (moving, _) = urdf_links("near", 0.0, 3.0);
    s.take_transforms(&moving, false, t0).unwrap();
    s.take_transforms(&body_tf("near", camera_from_body(0.3, 3.0), 3.0), false, t0).unwrap();
    frames(&mut op, &s, t0);
    assert_eq!(op.followed(0), Some("far"));
    // "far" leaves: "near" is complete again without a new /tf_static
    // (hri_fullbody's single-body mode keeps the id and its robot_state_publisher).
    s.take_tracked(&list(&["near"])).unwrap();
    let f = frames(&mut op, &s, t0);
    assert_eq!((f.len(), op.followed(0)), (1, Some("near")));
    // Nobody tracked: no frame (the supervisor's age limit stops the robot).
    s.take_tracked(&list(&[])).unwrap();
    assert!(frames(&mut op, &s, t0).is_empty());
    assert_eq!(s.tracked().count(), 0);
}

#[test]
fn tracked_lists_and_bodies_are_bounded() {
    let t0 = Instant::now();
    let mut s = store();
    let many: Vec<String> = (0..17).map(|k| format!("b{k}")).collect();
    let refs: Vec<&str> = many.iter().map(String::as_str).collect();
    assert!(s.take_tracked(&list(&refs)).unwrap_err().contains("more than 16"));
    assert!(s.take_tracked(&list(&["a", "a"])).unwrap_err().contains("twice"));
    assert!(s.take_tracked(&list(&[""])).unwrap_err().contains("0 bytes"));
    assert!(s.take_tracked(&list(&["a/b"])).unwrap_err().contains("slash"));
    assert!(s.take_tracked(&list(&[&"x".repeat(65)])).unwrap_err().contains("65 bytes"));
    // 16 tracked bodies: a 17th body's frames find no room...
    s.take_tracked(&list(&refs[..16])).unwrap();
    let e = s.take_transforms(&body_tf("b16", at(0.0, 0.0, 2.0), 1.0), false, t0).unwrap_err();
    assert!(e.contains("more than 16"), "{e}");
    // ...until one leaves the list; a listed id always gets a slot.
    s.take_tracked(&list(&refs[1..17])).unwrap();
    assert_eq!(s.take_transforms(&body_tf("b16", at(0.0, 0.0, 2.0), 1.0), false, t0), Ok(1));
    assert_eq!(s.tracked().count(), 16);
    assert_eq!(s.bodies.len(), MAX_BODIES);
}
