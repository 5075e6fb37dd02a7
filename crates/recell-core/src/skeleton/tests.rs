//! Tests of the operator model across its parts.

use super::*;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// A standing operator in its own frame: z up, facing +x.
fn standing(time_s: f64, camera: u32) -> SkeletonFrame {
    let mut f = SkeletonFrame::empty(time_s, camera);
    let put = |f: &mut SkeletonFrame, j: JointId, x: f64, y: f64, z: f64| {
        f.joints[j.index()] = Point3::new(x, y, z);
        f.states[j.index()] = TrackingState::Tracked;
    };
    use JointId as J;
    put(&mut f, J::SpineBase, 0.0, 0.0, 1.0);
    put(&mut f, J::SpineMid, 0.0, 0.0, 1.25);
    put(&mut f, J::SpineShoulder, 0.0, 0.0, 1.45);
    put(&mut f, J::Neck, 0.0, 0.0, 1.52);
    put(&mut f, J::Head, 0.0, 0.0, 1.68);
    for (side, y) in [(0, 0.19), (1, -0.19)] {
        let (s, e, w, h, t, th) = if side == 0 {
            (J::ShoulderLeft, J::ElbowLeft, J::WristLeft, J::HandLeft, J::HandTipLeft, J::ThumbLeft)
        } else {
            (J::ShoulderRight, J::ElbowRight, J::WristRight, J::HandRight, J::HandTipRight, J::ThumbRight)
        };
        put(&mut f, s, 0.0, y, 1.42);
        put(&mut f, e, 0.0, y, 1.12);
        put(&mut f, w, 0.0, y, 0.86);
        put(&mut f, h, 0.0, y, 0.80);
        put(&mut f, t, 0.0, y, 0.72);
        put(&mut f, th, 0.03, y, 0.80);
        let (hip, knee, ankle, foot) = if side == 0 {
            (J::HipLeft, J::KneeLeft, J::AnkleLeft, J::FootLeft)
        } else {
            (J::HipRight, J::KneeRight, J::AnkleRight, J::FootRight)
        };
        put(&mut f, hip, 0.0, y * 0.5, 0.95);
        put(&mut f, knee, 0.0, y * 0.5, 0.5);
        put(&mut f, ankle, 0.0, y * 0.5, 0.08);
        put(&mut f, foot, 0.1, y * 0.5, 0.02);
    }
    f
}

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(0.0, 0.0, yaw))
}

#[test]
fn joint_order_is_microsofts() {
    assert_eq!(JointId::ALL.len(), 25);
    for (i, j) in JointId::ALL.iter().enumerate() {
        assert_eq!(j.index(), i);
    }
    assert_eq!(JointId::SpineShoulder.index(), 20);
    assert_eq!(JointId::ThumbRight.index(), 24);
    assert_eq!(JointId::HandRight.name(), "HandRight");
}

#[test]
fn two_cameras_agree_in_the_world_frame() {
    let truth = standing(1.0, 0);
    let cams = [pose(2.0, 0.5, 0.0, 2.5), pose(-1.0, 2.0, 0.3, -1.2)];
    // Each camera sees the truth (given in the world) in its own frame.
    let latest: Vec<Option<SkeletonFrame>> = cams
        .iter()
        .enumerate()
        .map(|(c, w_from_c)| {
            let mut f = truth.transformed(&w_from_c.inverse());
            f.camera = c as u32;
            Some(f)
        })
        .collect();
    let fused = fuse(&cams, &latest, 1.02, &FusionParams::default()).unwrap();
    assert_eq!(fused.fresh_cameras, 2);
    for k in 0..JOINT_COUNT {
        assert!((fused.joints[k] - truth.joints[k]).norm() < 1e-12);
        assert_eq!(fused.contributors[k], 2);
    }
}

#[test]
fn fusion_with_one_camera_occluded_takes_the_other() {
    let truth = standing(0.0, 0);
    let cams = [Isometry3::identity(), pose(0.0, 3.0, 0.0, std::f64::consts::PI)];
    let mut a = truth;
    let mut b = truth.transformed(&cams[1].inverse());
    b.camera = 1;
    // Camera 0 loses the left arm behind the robot: it infers it 0.2 m
    // off and does not see the hand tip at all.
    for j in [JointId::ElbowLeft, JointId::WristLeft, JointId::HandLeft] {
        a.joints[j.index()] += Vector3::new(0.2, 0.0, 0.0);
        a.states[j.index()] = TrackingState::Inferred;
    }
    a.states[JointId::HandTipLeft.index()] = TrackingState::NotTracked;
    a.joints[JointId::HandTipLeft.index()] = Point3::new(f64::NAN, 0.0, 0.0);
    // Camera 1 in turn does not see the right ankle.
    b.states[JointId::AnkleRight.index()] = TrackingState::NotTracked;
    let fused = fuse(&cams, &[Some(a), Some(b)], 0.01, &FusionParams::default()).unwrap();
    for j in [JointId::ElbowLeft, JointId::WristLeft, JointId::HandLeft, JointId::HandTipLeft] {
        assert!((fused.joint(j) - truth.joint(j)).norm() < 1e-12, "{j:?}");
        assert_eq!(fused.states[j.index()], TrackingState::Tracked);
        assert_eq!(fused.contributors[j.index()], 1);
    }
    assert!((fused.joint(JointId::AnkleRight) - truth.joint(JointId::AnkleRight)).norm() < 1e-12);
    assert_eq!(fused.contributors[JointId::Head.index()], 2);
    // When both only infer a joint, the inferred positions are averaged.
    let mut b2 = b;
    b2.states[JointId::ElbowLeft.index()] = TrackingState::Inferred;
    let fused = fuse(&cams, &[Some(a), Some(b2)], 0.01, &FusionParams::default()).unwrap();
    let e = fused.joint(JointId::ElbowLeft) - truth.joint(JointId::ElbowLeft);
    assert!((e - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-12);
    assert_eq!(fused.states[JointId::ElbowLeft.index()], TrackingState::Inferred);
}

#[test]
fn stale_cameras_are_ignored_and_all_stale_is_an_error() {
    let cams = [Isometry3::identity(), Isometry3::identity()];
    let a = standing(1.0, 0);
    let mut b = standing(0.5, 1);
    b.joints[JointId::Head.index()] += Vector3::new(1.0, 0.0, 0.0);
    let fused = fuse(&cams, &[Some(a), Some(b)], 1.05, &FusionParams::default()).unwrap();
    assert_eq!(fused.fresh_cameras, 1);
    assert!((fused.joint(JointId::Head) - a.joint(JointId::Head)).norm() < 1e-12);
    let err = fuse(&cams, &[Some(a), None], 1.2, &FusionParams::default()).unwrap_err();
    assert!(matches!(err, SkeletonError::NoFreshCamera { .. }));
    let err = fuse(&cams[..1], &[Some(b)], 0.5, &FusionParams::default()).unwrap_err();
    assert!(matches!(err, SkeletonError::UnknownCamera { camera: 1, .. }));
}

#[test]
fn azure_bodies_map_onto_kinect_v2() {
    let mut joints = [Point3::origin(); AZURE_JOINT_COUNT];
    for (i, p) in joints.iter_mut().enumerate() {
        *p = Point3::new(i as f64, 0.0, 0.0);
    }
    let mut conf = [3u8; AZURE_JOINT_COUNT];
    conf[crate::skeleton::azure::ids::ELBOW_LEFT] = 1;
    conf[crate::skeleton::azure::ids::CLAVICLE_RIGHT] = 0;
    let f = from_azure_kinect(0.0, 0, &joints, &conf);
    assert_eq!(f.joint(JointId::Head).x, crate::skeleton::azure::ids::HEAD as f64);
    assert_eq!(f.joint(JointId::ThumbRight).x, crate::skeleton::azure::ids::THUMB_RIGHT as f64);
    assert_eq!(f.joint(JointId::SpineShoulder).x, (4.0 + 11.0) / 2.0);
    assert_eq!(f.state(JointId::ElbowLeft), TrackingState::Inferred);
    assert_eq!(f.state(JointId::SpineShoulder), TrackingState::NotTracked);
    assert_eq!(f.state(JointId::Neck), TrackingState::Tracked);
}

#[test]
fn capsules_from_the_body_profile() {
    let cams = [Isometry3::identity()];
    let fused = fuse(&cams, &[Some(standing(0.0, 0))], 0.0, &FusionParams::default()).unwrap();
    let caps = body_capsules(&fused, &BodyProfile::default());
    assert_eq!(caps.valid_count(), LIMB_COUNT);
    let fl = caps.capsules[3];
    assert_eq!(Limb::ALL[3], Limb::ForearmLeft);
    assert_eq!(fl.a, fused.joint(JointId::ElbowLeft));
    assert_eq!(fl.b, fused.joint(JointId::WristLeft));
    assert_eq!(fl.radius_a, 0.05);
    assert!(Limb::ForearmLeft.is_arm() && !Limb::Torso.is_arm());
}

#[test]
fn coincident_joints_give_no_nan() {
    let mut f = standing(0.0, 0);
    // Elbow and wrist at the same point, the whole arm collapsed.
    f.joints[JointId::WristLeft.index()] = f.joints[JointId::ElbowLeft.index()];
    f.joints[JointId::HandTipLeft.index()] = f.joints[JointId::ElbowLeft.index()];
    let fused = fuse(&[Isometry3::identity()], &[Some(f)], 0.0, &FusionParams::default()).unwrap();
    let caps = body_capsules(&fused, &BodyProfile::default());
    let probe = crate::shapes::Sphere::new(Point3::new(0.5, 0.3, 1.1), 0.1);
    for (limb, cap) in caps.iter_valid() {
        let d = crate::distance::sphere_capsule(&probe, cap).unwrap();
        assert!(d.distance.is_finite(), "{limb:?}");
        assert!(d.normal.iter().all(|v| v.is_finite()));
        assert!(d.point_on_b.coords.iter().all(|v| v.is_finite()));
    }
    // A sphere exactly at the collapsed joint: still finite.
    let at = crate::shapes::Sphere::new(fused.joint(JointId::ElbowLeft), 0.1);
    let d = crate::distance::sphere_capsule(&at, &caps.capsules[3]).unwrap();
    assert!(d.distance.is_finite() && d.normal.iter().all(|v| v.is_finite()));
    // An untracked joint invalidates its limbs.
    let mut g = standing(0.0, 0);
    g.states[JointId::ElbowRight.index()] = TrackingState::NotTracked;
    let fused = fuse(&[Isometry3::identity()], &[Some(g)], 0.0, &FusionParams::default()).unwrap();
    let caps = body_capsules(&fused, &BodyProfile::default());
    assert!(!caps.valid[5] && !caps.valid[6] && caps.valid[7]);
}

#[test]
fn csv_round_trip() {
    let frames = vec![standing(0.0, 0), standing(0.0, 1), standing(0.0333, 0)];
    let text = write_csv(&frames);
    let back = read_csv(&text).unwrap();
    assert_eq!(back.len(), 3);
    for (a, b) in frames.iter().zip(&back) {
        assert_eq!(a.camera, b.camera);
        assert_eq!(a.states, b.states);
        for k in 0..JOINT_COUNT {
            assert!((a.joints[k] - b.joints[k]).norm() < 1e-4);
        }
    }
    assert_eq!(csv_header().split(',').count(), 2 + 4 * 25);
}

#[test]
fn csv_errors_name_the_line() {
    let good = write_csv(&[standing(0.0, 0), standing(0.1, 0), standing(0.2, 0)]);
    let lines: Vec<&str> = good.lines().collect();
    let with_line = |n: usize, replacement: String| {
        let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        l[n - 1] = replacement;
        l.join("\n")
    };
    // Missing column on line 3.
    let short = lines[2].rsplit_once(',').unwrap().0.to_string();
    let e = read_csv(&with_line(3, short)).unwrap_err();
    assert!(matches!(&e, SkeletonError::Csv { line: 3, message } if message.contains("101 columns")), "{e}");
    // Non-numeric value on line 2.
    let bad = lines[1].replacen(",0.0000,", ",abc,", 1);
    let e = read_csv(&with_line(2, bad)).unwrap_err();
    assert!(matches!(&e, SkeletonError::Csv { line: 2, message } if message.contains("expected a number")), "{e}");
    // Time going backwards on line 4.
    let back = lines[3].replacen("0.2,", "0.05,", 1);
    let e = read_csv(&with_line(4, back)).unwrap_err();
    assert!(matches!(&e, SkeletonError::Csv { line: 4, message } if message.contains("backwards")), "{e}");
    // Bad state and bad header.
    let st = format!("{}9", lines[1].strip_suffix('2').unwrap());
    let e = read_csv(&with_line(2, st)).unwrap_err();
    assert!(e.to_string().contains("ThumbRight_state"), "{e}");
    let e = read_csv(&with_line(1, lines[0].replace("Head_x", "Head_X"))).unwrap_err();
    assert!(matches!(&e, SkeletonError::Csv { line: 1, message } if message.contains("Head_x")), "{e}");
    assert!(read_csv("").is_err());
}
