//! `recell ros --cell` against a real DDS implementation: a CycloneDDS
//! participant (tests/py/cell_peer.py) plays the robot's drivers and the body
//! tracker with ROS 2 topic and type names. recell's executive drives the
//! (kinematic) base of the peer through /cmd_vel, stops while the skeleton
//! is missing, notices a pose jump, sends zeros when every input goes
//! silent, and records the run to MCAP. A second run with nobody on the
//! graph (nobody reads the commands, no inputs) publishes zeros and ends
//! cleanly on SIGTERM. A third (tests/py/camera_peer.py) stands the base at
//! the robot's first station with a marker camera and the operator's
//! tablet: the arm localises from the images, the operator's tasks are shown
//! and reported done, and then the robot's task starts. Everything runs in
//! a network namespace the test creates (`unshare -n`), whose only
//! interface is loopback.
//!
//! Ignored by default: they need `cyclonedds` and a network namespace, which
//! `.ci/run` provides before it runs the ignored tests.
#![cfg(feature = "ros")]

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const CYCLONE_LO: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/></Interfaces></General></Domain></CycloneDDS>";

fn in_namespace(test: &str) -> bool {
    recell_testkit::in_loopback_netns(test, "cyclonedds.domain")
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("recell-ros-cell-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Stops `recell` (SIGTERM, rather than waiting for --duration) once the
/// peer has finished, checks that both succeeded, and returns the peer's last
/// JSON line, recell's JSON and recell's log.
fn finish(recell: std::process::Child, peer: &std::process::Output) -> (serde_json::Value, serde_json::Value, String) {
    let peer_stdout = String::from_utf8_lossy(&peer.stdout);
    Command::new("kill").args(["-TERM", &recell.id().to_string()]).status().unwrap();
    let done = recell.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&done.stdout);
    let stderr = String::from_utf8_lossy(&done.stderr).into_owned();
    assert!(peer.status.success(), "peer failed: {peer_stdout}\n{}", String::from_utf8_lossy(&peer.stderr));
    assert!(done.status.success(), "recell ros failed:\n{stdout}\n{stderr}");
    let peer_json: serde_json::Value = serde_json::from_str(peer_stdout.lines().last().unwrap_or("{}")).unwrap();
    let stats: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    println!("peer: {peer_json}\nrecell: {stats}");
    (peer_json, stats, stderr)
}

#[test]
#[ignore = "needs the Python package cyclonedds and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn the_cell_runs_over_ros2_with_cyclonedds() {
    if !in_namespace("the_cell_runs_over_ros2_with_cyclonedds") {
        return;
    }
    let dir = temp("peer");
    let recording = dir.join("ros.mcap");
    let recell = Command::new(env!("CARGO_BIN_EXE_recell"))
        .args(["ros", "--tasks", "6", "--duration", "30", "--json", "--record"])
        .arg(&recording)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let peer = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/cell_peer.py");
    let out = Command::new("python3").arg(&peer).env("CYCLONEDDS_URI", CYCLONE_LO).output().unwrap();
    let (peer, stats, _) = finish(recell, &out);
    // The executive drove the peer's base towards the first robot task's station.
    assert!(peer["normal_moving"].as_u64().unwrap() > 10, "{peer}");
    assert!(peer["travelled_m"].as_f64().unwrap() > 0.05, "{peer}");
    // No motion while the skeleton was missing, nor once every input stopped.
    assert!(peer["dropout"].as_u64().unwrap() > 0 && peer["dropout_moving"].as_u64().unwrap() == 0, "{peer}");
    assert!(peer["silent"].as_u64().unwrap() > 0 && peer["silent_moving"].as_u64().unwrap() == 0, "{peer}");
    assert_eq!(peer["jump_moving"].as_u64().unwrap(), 0, "{peer}");
    assert!(stats["stale_stops"].as_u64().unwrap() > 0, "{stats}");
    // The loop timed its ticks, recording included (on its own thread).
    let (mean, longest) = (stats["tick_mean_s"].as_f64().unwrap(), stats["tick_max_s"].as_f64().unwrap());
    assert!(mean > 0.0 && mean <= longest && longest < 30.0, "{stats}");
    assert!(stats["overruns"].as_u64().unwrap() <= stats["published"].as_u64().unwrap(), "{stats}");
    // What ROS tools see: the robot's frames, the fixed frames (transient
    // local), the markers, and the stop with its reason in /diagnostics.
    let has = |key: &str, item: &str| peer[key].as_array().unwrap().iter().any(|f| f == item);
    for f in ["world>base_link", "arm_link0>arm_link1", "arm_link7>tcp", "world>operator_torso"] {
        assert!(has("frames", f), "{f} not on /tf: {peer}");
    }
    for f in ["base_link>arm_link0", "base_link>marker_camera", "world>pack"] {
        assert!(has("static_frames", f), "{f} not on /tf_static: {peer}");
    }
    for n in ["robot_spheres", "operator_capsules", "ssm_verdict"] {
        assert!(has("namespaces", n), "{n} not among the markers: {peer}");
    }
    assert_eq!(peer["levels"]["recell: input watchdog"], 2, "the dropout and the silence are stale inputs: {peer}");
    assert_eq!(peer["levels"]["recell: SSM supervisor"], 2, "{peer}");
    let stop = peer["stop_messages"][0].as_str().unwrap_or_default();
    assert!(stop.contains("protective stop") && stop.contains("StaleOperator"), "{stop}");
    // The recording replays and shows why the robot stopped.
    let log = recell_cell::log::CellLog::from_recording(&recording).unwrap();
    assert!(!log.samples.is_empty());
    assert!(log.events.iter().any(|e| e.name() == "pose_jump"), "{:?}", log.events);
    assert!(log.events.iter().any(|e| e.name() == "drive_start"));
    assert!(log.metrics.is_some());
    std::fs::remove_dir_all(&dir).ok();
    println!("the_cell_runs_over_ros2_with_cyclonedds ok");
}

/// The base pose estimate is this far off the truth along world x, m.
const POSE_BIAS_M: f64 = 0.04;

#[test]
#[ignore = "needs the Python package cyclonedds and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn the_camera_localises_and_the_operator_reports_over_ros2() {
    use recell_cell::{Cell, Dispatcher, plan};
    if !in_namespace("the_camera_localises_and_the_operator_reports_over_ros2") {
        return;
    }
    // The robot's first task and its station: the peer's base stands there
    // (so it does not drive), and its camera sees the pack from a pose
    // POSE_BIAS_M beside the one it publishes (a biased SLAM estimate).
    let tasks = 6;
    let cell = Cell::bundled().unwrap().with_first_tasks(tasks).unwrap();
    let schedule = plan(&cell);
    let task = Dispatcher::new(&cell.instance, &schedule).remaining(recell_plan::AgentKind::Robot)[0];
    let station = cell.zones[cell.instance.tasks[task].zone].robot_station.unwrap();
    let mut truth = station;
    truth.position.x += POSE_BIAS_M;
    let camera = recell_sim::camera::SyntheticCamera {
        model: cell.camera,
        base_from_camera: cell.base_from_camera(),
        map: cell.markers.clone(),
        world_from_pack: cell.world_from_pack(),
        options: recell_vision::render::RenderOptions::default(),
        margin_cells: 1.5,
    };
    let image = camera.capture(&recell_cell::cell::world_from_base(&truth), 1).unwrap();
    let dir = temp("camera");
    let image_path = dir.join("markers.gray");
    std::fs::write(&image_path, &image.data).unwrap();
    let recording = dir.join("ros.mcap");
    let recell = Command::new(env!("CARGO_BIN_EXE_recell"))
        .args(["ros", "--tasks", &tasks.to_string(), "--duration", "40", "--json", "--record"])
        .arg(&recording)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The camera starts after the tool change (15 s): until then the arm
    // must hold.
    let peer = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/camera_peer.py");
    let start = format!("{},{},{}", station.position.x, station.position.y, station.heading_rad);
    let out = Command::new("python3")
        .arg(&peer)
        .env("CYCLONEDDS_URI", CYCLONE_LO)
        .env("START", start)
        .env("WIDTH", image.width.to_string())
        .env("HEIGHT", image.height.to_string())
        .env("IMAGE", &image_path)
        .env("CAMERA_FROM", "17")
        .env("REPORT_FROM", "17")
        .env("REPORT_AFTER", "0.5")
        .env("DURATION", "24")
        .output()
        .unwrap();
    let (peer, stats, stderr) = finish(recell, &out);
    assert!(peer["images"].as_u64().unwrap() > 5, "{peer}");
    // No image, no localisation and no arm motion; with the images the
    // robot localised and went on to its next phase (waiting for the zone,
    // where the operator works, or working).
    assert_eq!(peer["arm_moving_before_camera"].as_u64().unwrap(), 0, "{peer}\n{stderr}");
    assert!(stats["localisation_failures"].as_u64().unwrap() >= 1, "{stats}");
    assert!(stats["localisations"].as_u64().unwrap() >= 1, "{stats}");
    let phase = stats["phase"]["phase"].as_str().unwrap();
    assert!(["wait_zone", "arm"].contains(&phase), "{stats}");
    // The operator's tablet was shown the operator's tasks in planned order,
    // each done when reported; the bogus report was refused.
    let human =
        schedule.agents.iter().zip(&cell.instance.agents).find(|(_, a)| a.kind == recell_plan::AgentKind::Human);
    let planned: Vec<&str> = human.unwrap().0.tasks.iter().map(|t| cell.instance.tasks[t.task].id.as_str()).collect();
    let shown: Vec<&str> = peer["shown"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(!shown.is_empty() && shown[0].starts_with(&format!("{}: ", planned[0])), "{peer}");
    let reported: Vec<&str> = peer["reported"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(!reported.is_empty() && reported[..] == planned[..reported.len()], "{peer}");
    assert_eq!(stats["operator_reports_refused"].as_u64().unwrap(), 1, "{stats}");
    // With its predecessors reported done and the zone free, the robot's
    // task started: the arm moved, after the camera had localised it.
    assert_eq!(stats["tasks_done"].as_u64().unwrap() as usize, reported.len(), "{stats}");
    assert_eq!(phase, "arm", "{stats}");
    assert!(peer["arm_moving_after_camera"].as_u64().unwrap() > 0, "{peer}");
    // The recording holds the detection: the markers seen, a tight fit, and
    // the pose estimate's bias as the disagreement between the base pose and
    // the markers at the arm's target.
    let log = recell_cell::log::CellLog::from_recording(&recording).unwrap();
    let found: Vec<_> = log.detections.iter().filter(|d| d.rms_px.is_some()).collect();
    assert!(!found.is_empty(), "{:?}", log.detections);
    for d in &found {
        assert!(d.inliers >= 4 && d.rms_px.unwrap() < 1.0, "{d:?}");
        assert!((d.odometry_error_mm - POSE_BIAS_M * 1e3).abs() < 5.0, "{d:?}");
    }
    assert!(log.detections.iter().any(|d| d.rms_px.is_none()), "the attempt before the camera started failed");
    std::fs::remove_dir_all(&dir).ok();
    println!("the_camera_localises_and_the_operator_reports_over_ros2 ok");
}

#[test]
#[ignore = "needs the Python package cyclonedds and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn with_nobody_on_the_graph_it_publishes_zeros_and_stops_on_sigterm() {
    if !in_namespace("with_nobody_on_the_graph_it_publishes_zeros_and_stops_on_sigterm") {
        return;
    }
    let start = Instant::now();
    let recell = Command::new(env!("CARGO_BIN_EXE_recell"))
        .args(["ros", "--tasks", "3", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    Command::new("kill").args(["-TERM", &recell.id().to_string()]).status().unwrap();
    let done = recell.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&done.stdout);
    assert!(done.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&done.stderr));
    assert!(start.elapsed() < Duration::from_secs(20), "did not stop on SIGTERM");
    let stats: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    // Every command was a zero for missing input; nothing was read, nothing crashed.
    let published = stats["published"].as_u64().unwrap();
    assert!(published > 10, "{stats}");
    assert_eq!(stats["stale_stops"].as_u64().unwrap() + 1, published, "{stats}");
    assert_eq!(stats["tasks_done"].as_u64().unwrap(), 0);
    println!("with_nobody_on_the_graph_it_publishes_zeros_and_stops_on_sigterm ok");
}
