//! The base-pose and body-tracking profiles, end to end: the cell's
//! runtime ([`recell_ros::cell_driver::run_cell`] on the bundled cell)
//! against a CycloneDDS peer (tests/py/profile_peer.py) that speaks as
//! Nav2's AMCL, tf2 and the Azure Kinect ROS driver do: their type names,
//! topic names and QoS. The peer tracks two bodies; the operator (nearest
//! the workbench) must become the runtime's capsules, which recell
//! publishes on `/tf` as `world → operator_<limb>`, and the other body
//! must be kept apart. The base pose recell publishes (`world →
//! base_link`) must be the one the peer's localisation gives.
//!
//! Each runs in a network namespace it creates (loopback only). Ignored by
//! default: they need `cyclonedds` and a namespace, which `.ci/run` provides
//! before it runs the ignored tests.

use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::Point3;
use recell_cell::cell::{CameraTransport, PoseDriver, SkeletonDriver};
use recell_cell::{Cell, Event};
use recell_nav::Pose2;
use recell_ros::cell_driver::{RosRunReport, run_cell};
use recell_vision::CameraModel;

const CYCLONE_LO: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/></Interfaces></General></Domain></CycloneDDS>";

/// The 32 joints of a standing person (the Body Tracking SDK's order),
/// from the pelvis, m: x forward, y left, z up.
const STANDING: [[f64; 3]; 32] = [
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.2],
    [0.0, 0.0, 0.35],
    [0.0, 0.0, 0.55],
    [0.0, 0.05, 0.5],
    [0.0, 0.18, 0.5],
    [0.05, 0.22, 0.22],
    [0.25, 0.22, 0.15],
    [0.3, 0.22, 0.15],
    [0.37, 0.22, 0.15],
    [0.32, 0.18, 0.15],
    [0.0, -0.05, 0.5],
    [0.0, -0.18, 0.5],
    [0.05, -0.22, 0.22],
    [0.25, -0.22, 0.15],
    [0.3, -0.22, 0.15],
    [0.37, -0.22, 0.15],
    [0.32, -0.18, 0.15],
    [0.0, 0.1, -0.02],
    [0.0, 0.1, -0.45],
    [0.0, 0.1, -0.85],
    [0.12, 0.1, -0.9],
    [0.0, -0.1, -0.02],
    [0.0, -0.1, -0.45],
    [0.0, -0.1, -0.85],
    [0.12, -0.1, -0.9],
    [0.0, 0.0, 0.7],
    [0.1, 0.0, 0.7],
    [0.08, 0.03, 0.73],
    [0.0, 0.07, 0.7],
    [0.08, -0.03, 0.73],
    [0.0, -0.07, 0.7],
];

/// The operator's pelvis (beside the workbench) and the other person's
/// (well away from it), world frame.
const OPERATOR: [f64; 3] = [0.0, -0.9, 0.95];
const OTHER: [f64; 3] = [3.0, -3.0, 0.95];

/// The bundled cell with the profiles under test, no camera on the wire
/// (the arm localises from the base pose) and the operator's tasks done by
/// the plan.
fn cell(pose: PoseDriver) -> Cell {
    let mut cell = Cell::bundled().unwrap().with_first_tasks(6).unwrap();
    let r = &mut cell.file.ros;
    r.pose = pose;
    r.skeleton = SkeletonDriver::AzureKinect;
    r.camera_topic.clear();
    r.operator_done_topic.clear();
    cell
}

/// The scene file the peer reads: the arm's joints, the base pose, the
/// two bodies in the first Kinect's frame (`depth_camera_link`), and the
/// camera's intrinsics when given.
fn scene(cell: &Cell, pose: Pose2, camera_info: Option<serde_json::Value>) -> PathBuf {
    let mut q = cell.arm_home().unwrap();
    let robot = &cell.file.robot;
    if robot.lock_joint > 0 {
        q.insert(robot.lock_joint - 1, robot.lock_value_rad);
    }
    let camera_from_world = cell.file.kinects[0].world_from_camera().inverse();
    let body = |id: u32, pelvis: [f64; 3]| {
        let joints: Vec<[f64; 3]> = STANDING
            .iter()
            .map(|o| {
                let p = camera_from_world * Point3::new(pelvis[0] + o[0], pelvis[1] + o[1], pelvis[2] + o[2]);
                [p.x, p.y, p.z]
            })
            .collect();
        serde_json::json!({ "id": id, "joints": joints })
    };
    let scene = serde_json::json!({
        "joints": q,
        "pose": [pose.position.x, pose.position.y, pose.heading_rad],
        "bodies": [body(3, OTHER), body(7, OPERATOR)],
        "camera_info": camera_info,
    });
    let path = std::env::temp_dir().join(format!("recell_profile_scene_{}.json", std::process::id()));
    std::fs::write(&path, scene.to_string()).unwrap();
    path
}

/// Runs the cell against the peer (`env` sets its profile and time line)
/// with the base at `pose`; returns the peer's report and the run's.
fn run(
    cell: Cell,
    pose: Pose2,
    camera_info: Option<serde_json::Value>,
    env: &[(&str, &str)],
) -> (serde_json::Value, RosRunReport) {
    let scene = scene(&cell, pose, camera_info);
    let stop = Arc::new(AtomicBool::new(false));
    let stop_run = Arc::clone(&stop);
    let runner = std::thread::spawn(move || {
        let schedule = recell_cell::plan(&cell);
        let mut events: Vec<Event> = Vec::new();
        let report = run_cell(&cell, &schedule, None, &stop_run, |runtime, _| {
            events.extend_from_slice(runtime.take_new_events())
        })
        .expect("run");
        (report, events)
    });
    let peer = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/profile_peer.py");
    let out = Command::new("python3")
        .arg(&peer)
        .envs(env.iter().copied())
        .env("SCENE", &scene)
        .env("CYCLONEDDS_URI", CYCLONE_LO)
        .output()
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    let (report, events) = runner.join().unwrap();
    let _ = std::fs::remove_file(&scene);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "peer failed: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let peer: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or("{}")).unwrap();
    let names: Vec<String> = events.iter().map(|e| format!("{:.2} {} {}", e.t_s, e.name(), e.kind)).collect();
    println!("peer: {peer}\nstats: {:?}\nevents: {names:#?}", report.stats);
    (peer, report)
}

/// The horizontal distance from `a` to `b`.
fn planar_distance(a: &serde_json::Value, b: [f64; 3]) -> f64 {
    let (x, y) = (a[0].as_f64().unwrap(), a[1].as_f64().unwrap());
    (x - b[0]).hypot(y - b[1])
}

/// The operator's capsules recell published: each near the operator, far
/// from the other person.
fn check_operator(peer: &serde_json::Value) {
    let frames = peer["frames"].as_object().expect("frames");
    let capsules: Vec<(&String, &serde_json::Value)> =
        frames.iter().filter(|(name, _)| name.starts_with("operator_")).collect();
    assert!(capsules.len() >= 5, "the runtime saw no skeleton: {peer}");
    for (name, at) in capsules {
        assert!(planar_distance(at, OPERATOR) < 0.8, "{name} at {at} is not the operator's");
        assert!(planar_distance(at, OTHER) > 3.0, "{name} at {at} is the other person's");
    }
}

/// `world → base_link` as recell published it equals the pose the peer's
/// localisation gave.
fn check_base(peer: &serde_json::Value, start: Pose2) {
    let at = &peer["frames"]["base_link"];
    assert!(
        planar_distance(at, [start.position.x, start.position.y, 0.0]) < 1e-6,
        "world → base_link {at}, the localisation said {start:?}"
    );
}

/// Base commands that moved, in the half-second slots of the peer's time
/// line from `from_s` to `to_s`.
fn base_moving(peer: &serde_json::Value, from_s: f64, to_s: f64) -> u64 {
    let slots = peer["slots"].as_object().expect("slots");
    let within = slots.iter().filter(|(t, _)| (from_s..to_s).contains(&t.parse::<f64>().unwrap()));
    within.map(|(_, slot)| slot["base_moving"].as_u64().unwrap()).sum()
}

#[test]
#[ignore = "needs the Python package cyclonedds and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn amcl_pose_and_azure_bodies_with_cyclonedds() {
    if !recell_testkit::in_loopback_netns("amcl_pose_and_azure_bodies_with_cyclonedds", "cyclonedds.domain") {
        return;
    }
    let cell = cell(PoseDriver::Amcl);
    let c = cell.clone();
    // One AMCL pose at the start and one at 4 s; the bodies from 1 s on
    // (until then the supervisor stops the robot: no operator in view).
    let env = [("PROFILE", "amcl"), ("DURATION", "7"), ("BODIES_AT", "1"), ("AMCL_AGAIN", "4")];
    let (peer, report) = run(c, cell.robot_start(), None, &env);
    check_base(&peer, cell.robot_start());
    check_operator(&peer);
    // The base stood on AMCL's pose for a second before the operator came
    // into view; the pose was not stale, and the base drove off on it...
    assert!(base_moving(&peer, 1.0, 2.5) > 0, "the standing base was stopped on its old pose: {peer}");
    // ...for the age limit, then held: it had moved since the pose.
    assert_eq!(base_moving(&peer, 2.5, 4.0), 0, "the base kept moving on an old pose: {peer}");
    // AMCL's next pose lets it move again, as briefly.
    assert!(base_moving(&peer, 4.0, 5.5) > 0, "a new pose did not free the base: {peer}");
    assert_eq!(base_moving(&peer, 6.0, 7.0), 0, "the base kept moving on an old pose: {peer}");
    let fresh_at = report.log.events.iter().find(|e| e.name() == "inputs_fresh").map(|e| e.t_s);
    let pose_stale =
        report.log.events.iter().filter(|e| {
            e.name() == "inputs_stale" && Some(e.t_s) > fresh_at && e.kind.to_string().contains("base pose")
        });
    assert!(pose_stale.count() >= 2, "{:?}", report.log.events);
    assert_eq!(report.stats.rejected, 0, "{:?}", report.stats);
    // Nothing of the run's samples stays in memory (a shift lasts hours).
    assert!(report.log.samples.is_empty(), "{} samples kept", report.log.samples.len());
    println!("amcl_pose_and_azure_bodies_with_cyclonedds ok");
}

#[test]
#[ignore = "needs the Python package cyclonedds and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn tf_pose_with_cyclonedds() {
    if !recell_testkit::in_loopback_netns("tf_pose_with_cyclonedds", "cyclonedds.domain") {
        return;
    }
    let cell = cell(PoseDriver::Tf);
    let c = cell.clone();
    // map → odom and odom → base_link, then the odometry stops at 3 s.
    let (peer, report) = run(c, cell.robot_start(), None, &[("PROFILE", "tf"), ("DURATION", "5"), ("ODOM_STOP", "3")]);
    check_base(&peer, cell.robot_start());
    check_operator(&peer);
    // Without odometry the pose is stale, though map → odom goes on: the robot holds.
    let last = report.log.events.iter().rev().find(|e| matches!(e.name(), "inputs_stale" | "inputs_fresh"));
    let last = last.expect("no staleness events");
    assert_eq!(last.name(), "inputs_stale", "{last:?}");
    assert!(last.kind.to_string().contains("base pose"), "{last:?}");
    assert!(base_moving(&peer, 0.5, 3.0) > 0, "the base never moved with odometry: {peer}");
    let slots = peer["slots"].as_object().unwrap();
    let mut checked = 0;
    for (t, slot) in slots {
        if t.parse::<f64>().unwrap() >= 3.5 {
            assert_eq!(slot["arm_moving"], 0, "arm moved at {t} s without odometry: {slot}");
            assert_eq!(slot["base_moving"], 0, "base moved at {t} s without odometry: {slot}");
            assert!(slot["arm"].as_u64().unwrap() > 0, "no commands at {t} s: {slot}");
            checked += 1;
        }
    }
    assert!(checked >= 2, "{peer}");
    assert_eq!(report.stats.rejected, 0, "{:?}", report.stats);
    println!("tf_pose_with_cyclonedds ok");
}

#[test]
#[ignore = "needs the Python package cyclonedds and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn a_compressed_image_and_camera_info_localise_the_arm_with_cyclonedds() {
    use recell_cell::Dispatcher;
    if !recell_testkit::in_loopback_netns(
        "a_compressed_image_and_camera_info_localise_the_arm_with_cyclonedds",
        "cyclonedds.domain",
    ) {
        return;
    }
    let mut cell = cell(PoseDriver::Tf);
    let r = &mut cell.file.ros;
    r.camera_topic = "/camera/color/image_raw".into();
    r.camera_transport = CameraTransport::Compressed;
    r.camera_info_topic = "/camera/color/camera_info".into();
    // The robot stands at its first task's station.
    let schedule = recell_cell::plan(&cell);
    let task = Dispatcher::new(&cell.instance, &schedule).remaining(recell_plan::AgentKind::Robot)[0];
    let station = cell.zones[cell.instance.tasks[task].zone].robot_station.unwrap();
    // A camera that is not the cell's bundled one (960 × 540, the same
    // field of view): only its camera_info can tell recell its intrinsics.
    let b = cell.camera;
    let s = 0.75;
    let model = CameraModel {
        width: 960,
        height: 540,
        fx: b.fx * s,
        fy: b.fy * s,
        cx: (b.cx + 0.5) * s - 0.5,
        cy: (b.cy + 0.5) * s - 0.5,
        distortion: b.distortion,
    };
    let camera = recell_sim::camera::SyntheticCamera {
        model,
        base_from_camera: cell.base_from_camera(),
        map: cell.markers.clone(),
        world_from_pack: cell.world_from_pack(),
        options: recell_vision::render::RenderOptions::default(),
        margin_cells: 1.5,
    };
    let image = camera.capture(&recell_cell::cell::world_from_base(&station), 1).unwrap();
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 92)
        .encode(&image.data, image.width as u32, image.height as u32, image::ExtendedColorType::L8)
        .unwrap();
    let jpeg_path = std::env::temp_dir().join(format!("recell_profile_camera_{}.jpg", std::process::id()));
    std::fs::write(&jpeg_path, &jpeg).unwrap();
    let d = &model.distortion;
    let info = serde_json::json!({
        "width": model.width, "height": model.height,
        "k": [model.fx, 0.0, model.cx, 0.0, model.fy, model.cy, 0.0, 0.0, 1.0],
        "d": [d.k1, d.k2, d.p1, d.p2, d.k3],
    });
    // The tool change takes 15 s; then the robot asks for an image.
    let camera_env = jpeg_path.to_str().unwrap();
    let (peer, report) =
        run(cell, station, Some(info), &[("PROFILE", "tf"), ("DURATION", "30"), ("CAMERA", camera_env)]);
    let _ = std::fs::remove_file(&jpeg_path);
    check_base(&peer, station);
    let detections = &report.log.detections;
    let found = detections.iter().find(|d| d.inliers >= 4).unwrap_or_else(|| panic!("no localisation: {detections:?}"));
    assert!(found.rms_px.is_some_and(|r| r < 1.5), "{found:?}");
    assert!(report.log.events.iter().any(|e| e.name() == "localised"), "{:?}", report.log.events);
    println!("a_compressed_image_and_camera_info_localise_the_arm_with_cyclonedds ok: {found:?}");
}
