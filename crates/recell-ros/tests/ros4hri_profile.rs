//! The ROS4HRI (REP 155) body-tracking profile end to end: the cell's
//! runtime ([`recell_ros::cell_driver::run_cell`] on the bundled cell with
//! `skeleton = "ros4hri"`) against a CycloneDDS peer
//! (tests/py/hri_peer.py) that speaks as hri_fullbody and a
//! robot_state_publisher per body on human_description's URDF do:
//! `hri_msgs::msg::dds_::IdsList_` on `/humans/bodies/tracked`,
//! `tf2_msgs::msg::dds_::TFMessage_` on `/tf` and, latched, `/tf_static`.
//!
//! The peer tracks two bodies. The test computes, from the URDF's
//! proportions, where each of the operator's twelve capsules must be, and
//! checks the `world → operator_<limb>` frames recell publishes (at each
//! capsule's midpoint) against them: first the body nearest the
//! workbench; once its id leaves the tracked list (its frames still
//! coming), the other body; once nobody is tracked, the robot holds.
//!
//! Runs in a network namespace it creates (loopback only). Ignored by
//! default: it needs `cyclonedds` and a namespace, which `.ci/run` provides
//! before it runs the ignored tests.

use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use recell_cell::Cell;
use recell_cell::cell::SkeletonDriver;
use recell_core::skeleton::Limb;
use recell_ros::cell_driver::run_cell;
use recell_ros::ros4hri::HAND_PER_FOREARM;

const CYCLONE_LO: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/></Interfaces></General></Domain></CycloneDDS>";

/// The frame of the tracker's images, `body_<id>`'s parent.
const CAMERA: &str = "camera_color_optical_frame";
/// The bodies' height (human_description's default), m.
const HEIGHT_M: f64 = 1.65;
/// The operator's hips (beside the workbench) and the other person's, world
/// frame, and where each faces (yaw, rad).
const OPERATOR: ([f64; 3], f64) = ([0.0, -0.9, 0.95], 1.2);
const OTHER: ([f64; 3], f64) = ([3.0, -3.0, 0.95], -2.0);
/// The operator's left elbow, bent to reach forward; the other's straight.
const OPERATOR_ELBOW_RAD: f64 = 1.3;
/// When the operator's id leaves the tracked list, and when the list empties, s.
const DROP_AT_S: f64 = 4.0;
const EMPTY_AT_S: f64 = 7.0;
const DURATION_S: f64 = 9.0;

fn world_from_body((pelvis, yaw): ([f64; 3], f64)) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(pelvis[0], pelvis[1], pelvis[2]),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    )
}

/// Each capsule's midpoint (world frame) for a body at `world_from_body`
/// with its left elbow at `elbow_rad`, from human-tpl.xacro's proportions:
/// the joints the URDF's links stand for, the hand tip on along the forearm.
fn capsule_midpoints(world_from_body: Isometry3<f64>, elbow_rad: f64) -> Vec<(String, Point3<f64>)> {
    let u = HEIGHT_M / 7.5;
    let (head_r, neck, neck_shoulder, upper_arm, forearm) = (u / 2.0, u * 0.25, u * 0.8, u * 1.6, u);
    let (torso, waist, thigh, tibia) = (u * 2.75, u * 1.2, u * 1.5, u * 2.0);
    let p = |x: f64, y: f64, z: f64| world_from_body * Point3::new(x, y, z);
    let mid = |a: Point3<f64>, b: Point3<f64>| nalgebra::center(&a, &b);
    let arm = |side: f64, q: f64| {
        let shoulder = p(0.0, side * neck_shoulder, torso);
        let elbow = p(0.0, side * neck_shoulder, torso - upper_arm);
        let wrist = p(forearm * q.sin(), side * neck_shoulder, torso - upper_arm - forearm * q.cos());
        let tip = wrist + (wrist - elbow) * HAND_PER_FOREARM;
        [mid(shoulder, elbow), mid(elbow, wrist), mid(wrist, tip)]
    };
    let leg = |side: f64| {
        let (hip, knee) = (p(0.0, side * waist / 2.0, 0.0), p(0.0, side * waist / 2.0, -thigh));
        [mid(hip, knee), mid(knee, p(0.0, side * waist / 2.0, -thigh - tibia))]
    };
    let [ual, fal, hl] = arm(1.0, elbow_rad);
    let [uar, far, hr] = arm(-1.0, 0.0);
    let [tl, sl] = leg(1.0);
    let [tr, sr] = leg(-1.0);
    let head = mid(p(0.0, 0.0, torso + neck), p(0.0, 0.0, torso + neck + head_r));
    let mids = [head, mid(p(0.0, 0.0, 0.0), p(0.0, 0.0, torso)), ual, fal, hl, uar, far, hr, tl, sl, tr, sr];
    Limb::ALL.iter().zip(mids).map(|(l, m)| (format!("operator_{}", l.name()), m)).collect()
}

/// How far the farthest capsule of `slot` is from where it must be (and
/// how many capsules there were).
fn misfit(slot: &serde_json::Value, expected: &[(String, Point3<f64>)]) -> (f64, usize) {
    let frames = slot["operator"].as_object().expect("operator");
    let mut worst: f64 = 0.0;
    for (name, at) in expected {
        let Some(v) = frames.get(name) else { return (f64::INFINITY, frames.len()) };
        let got = Point3::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap(), v[2].as_f64().unwrap());
        worst = worst.max((got - at).norm());
    }
    (worst, frames.len())
}

#[test]
#[ignore = "needs the Python package cyclonedds and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn ros4hri_bodies_with_cyclonedds() {
    if !recell_testkit::in_loopback_netns("ros4hri_bodies_with_cyclonedds", "cyclonedds.domain") {
        return;
    }
    let mut cell = Cell::bundled().unwrap().with_first_tasks(6).unwrap();
    let r = &mut cell.file.ros;
    r.skeleton = SkeletonDriver::Ros4hri;
    r.body_frames = vec![CAMERA.into()];
    r.camera_topic.clear();
    r.operator_done_topic.clear();
    // The scene: the arm at home, the base at its start, the two bodies in
    // the first Kinect's frame.
    let mut q = cell.arm_home().unwrap();
    let robot = &cell.file.robot;
    if robot.lock_joint > 0 {
        q.insert(robot.lock_joint - 1, robot.lock_value_rad);
    }
    let camera_from_world = cell.file.kinects[0].world_from_camera().inverse();
    let body = |id: &str, at: ([f64; 3], f64), elbow_rad: f64| {
        let c = camera_from_world * world_from_body(at);
        let (v, r) = (c.translation.vector, c.rotation);
        serde_json::json!({ "id": id, "camera_from_body": [v.x, v.y, v.z, r.i, r.j, r.k, r.w], "elbow_rad": elbow_rad })
    };
    let start = cell.robot_start();
    let scene = serde_json::json!({
        "joints": q,
        "pose": [start.position.x, start.position.y, start.heading_rad],
        "camera_frame": CAMERA,
        "height_m": HEIGHT_M,
        "bodies": [body("opxyz", OPERATOR, OPERATOR_ELBOW_RAD), body("k3f9q", OTHER, 0.0)],
    });
    let scene_path = std::env::temp_dir().join(format!("recell_hri_scene_{}.json", std::process::id()));
    std::fs::write(&scene_path, scene.to_string()).unwrap();

    let stop = Arc::new(AtomicBool::new(false));
    let stop_run = Arc::clone(&stop);
    let run_cell_ = cell.clone();
    let runner = std::thread::spawn(move || {
        let schedule = recell_cell::plan(&run_cell_);
        run_cell(&run_cell_, &schedule, None, &stop_run, |_, _| {}).expect("run")
    });
    let peer = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/hri_peer.py");
    let out = Command::new("python3")
        .arg(&peer)
        .env("SCENE", &scene_path)
        .env("DURATION", DURATION_S.to_string())
        .env("DROP_AT", DROP_AT_S.to_string())
        .env("EMPTY_AT", EMPTY_AT_S.to_string())
        .env("CYCLONEDDS_URI", CYCLONE_LO)
        .output()
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    let report = runner.join().unwrap();
    let _ = std::fs::remove_file(&scene_path);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "peer failed: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let peer: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or("{}")).unwrap();
    println!("stats: {:?}", report.stats);

    let operator = capsule_midpoints(world_from_body(OPERATOR), OPERATOR_ELBOW_RAD);
    let other = capsule_midpoints(world_from_body(OTHER), 0.0);
    let slots = peer["slots"].as_object().expect("slots");
    let (mut as_operator, mut as_other, mut held) = (0, 0, 0);
    let mut base_moved = 0;
    for (t, slot) in slots {
        let t: f64 = t.parse().unwrap();
        let (near_operator, n) = misfit(slot, &operator);
        let (near_other, _) = misfit(slot, &other);
        if (1.5..DROP_AT_S).contains(&t) {
            // Every capsule where the operator's body puts it (the
            // transforms travel as doubles: 1 mm is rounding to spare).
            assert!(near_operator < 1e-3, "at {t} s the capsules are {near_operator} m off the operator's: {slot}");
            assert_eq!(n, 12, "at {t} s: {slot}");
            as_operator += 1;
        }
        if (DROP_AT_S + 0.5..EMPTY_AT_S).contains(&t) {
            // The operator's id left the list: the other body is the operator.
            assert!(near_other < 1e-3, "at {t} s the capsules are {near_other} m off the other body's: {slot}");
            as_other += 1;
        }
        if t < EMPTY_AT_S {
            base_moved += slot["base_moving"].as_u64().unwrap();
        }
        if (EMPTY_AT_S + 1.0..DURATION_S - 0.5).contains(&t) {
            // Nobody tracked: the skeleton ages out and the robot holds.
            assert_eq!(slot["base_moving"], 0, "the base moved at {t} s with nobody tracked: {slot}");
            assert_eq!(slot["arm_moving"], 0, "the arm moved at {t} s with nobody tracked: {slot}");
            assert!(slot["base"].as_u64().unwrap() > 0, "no commands at {t} s: {slot}");
            held += 1;
        }
    }
    assert!(as_operator >= 4 && as_other >= 4 && held >= 1, "{as_operator} {as_other} {held}: {peer}");
    assert!(base_moved > 0, "the robot never moved with the operator in view: {peer}");
    assert_eq!(report.stats.rejected, 0, "{:?}", report.stats);
    println!("ros4hri_bodies_with_cyclonedds ok");
}
