//! The drivers' interface profiles against a CycloneDDS peer that speaks
//! as the real drivers do (tests/py/driver_peer.py: their type names, topic
//! names and QoS): `ur_robot_driver` with Nav2 on Jazzy's stamped base
//! commands, and `franka_ros2` with a named velocity controller. Joint
//! states come with the joints in a shuffled order (and a gripper joint
//! besides); the bridge takes them by name, and the commands go out in the
//! controller's joint order with the arm's joint count. For the UR, the arm
//! gets zeros until the driver's robot and safety modes say running and
//! normal, and again after a protective stop, with the reason.
//!
//! Each runs in a network namespace it creates (loopback only). Ignored by
//! default: they need `cyclonedds` and a namespace, which `.ci/run` provides
//! before it runs the ignored tests.

use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use recell_cell::cell::{ArmDriver, BaseDriver, RosSection};
use recell_ros::msg::{Twist, Vector3};
use recell_ros::{BridgeConfig, Commands, Freshness, RosBridge, run_loop};

const CYCLONE_LO: &str = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/></Interfaces></General></Domain></CycloneDDS>";

/// Runs the bridge of `ros` (for an arm of `arm_model` with `joints`
/// joints) against the peer in `profile`; the controller echoes the arm's
/// joint positions, in chain order, as its joint velocities. Returns the
/// peer's report, the loop's stats, the bridge and the driver stops the
/// controller was shown (`inputs.driver_stop`, each change once).
fn run(
    ros: &RosSection,
    arm_model: &str,
    joints: usize,
    profile: &[(&str, &str)],
) -> (serde_json::Value, recell_ros::LoopStats, RosBridge, Vec<Option<String>>) {
    let mut config = BridgeConfig::default();
    recell_ros::profile::apply(&mut config, ros, arm_model).expect("profile");
    let mut bridge = RosBridge::new(config).expect("bridge");
    let stop = Arc::new(AtomicBool::new(false));
    let stop_loop = Arc::clone(&stop);
    let freshness =
        Freshness { max_age: Duration::from_millis(200), base_pose: false, joint_state: true, skeleton: false };
    let looper = std::thread::spawn(move || {
        let mut shown: Vec<Option<String>> = Vec::new();
        let stats = run_loop(&mut bridge, 100.0, freshness, joints, &stop_loop, |inputs, _| {
            if shown.last() != Some(&inputs.driver_stop) {
                shown.push(inputs.driver_stop.clone());
            }
            let q = &inputs.joint_state.as_ref()?.message.position;
            Some(Commands {
                base: Twist { linear: Vector3 { x: 0.1, y: 0.0, z: 0.0 }, angular: Vector3::default() },
                arm_joint_velocities: q.clone(),
                ..Commands::zero(joints)
            })
        })
        .expect("loop");
        (stats, bridge, shown)
    });
    let peer = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/driver_peer.py");
    let out = Command::new("python3")
        .arg(&peer)
        .envs(profile.iter().copied())
        .env("CYCLONEDDS_URI", CYCLONE_LO)
        .output()
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    let (stats, bridge, shown) = looper.join().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "peer failed: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or("{}")).unwrap();
    println!("peer: {report}\nbridge: {stats:?}, rejected {:?}", bridge.rejected());
    (report, stats, bridge, shown)
}

fn count(report: &serde_json::Value, phase: &str, what: &str) -> u64 {
    report[phase][what].as_u64().unwrap_or_else(|| panic!("{phase}.{what} in {report}"))
}

#[test]
#[ignore = "needs the Python package cyclonedds and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn ur_driver_profile_with_cyclonedds() {
    if !recell_testkit::in_loopback_netns("ur_driver_profile_with_cyclonedds", "cyclonedds.domain") {
        return;
    }
    let ros = RosSection { arm: ArmDriver::Ur, base: BaseDriver::Nav2Jazzy, ..RosSection::default() };
    let (report, stats, bridge, shown) = run(&ros, "ur5e", 6, &[("PROFILE", "ur")]);
    // No robot or safety mode yet: only zeros, six of them.
    assert!(count(&report, "no_mode", "total") > 10, "{report}");
    assert_eq!(count(&report, "no_mode", "zero"), count(&report, "no_mode", "total"), "{report}");
    assert_eq!(report["no_mode"]["lengths"], serde_json::json!([6]), "{report}");
    // Running and normal: the shuffled joint states were taken by name, and
    // the commands are in the controller's joint order (1..6).
    assert!(count(&report, "normal", "total") > 10, "{report}");
    assert_eq!(count(&report, "normal", "expected"), count(&report, "normal", "total"), "{report}");
    // A protective stop: zeros again, and the reason.
    assert!(count(&report, "protective_stop", "total") > 10, "{report}");
    assert_eq!(count(&report, "protective_stop", "zero"), count(&report, "protective_stop", "total"), "{report}");
    assert!(stats.driver_stops > 0);
    let why = bridge.driver_stop().expect("a stop reason");
    assert!(why.contains("PROTECTIVE_STOP") && why.contains("/io_and_status_controller/safety_mode"), "{why}");
    // The controller (the cell's runtime, which logs it as a driver_stop
    // event) is shown each stop and its end: no mode yet, running, then the
    // protective stop.
    let shown: Vec<&str> = shown.iter().map(|s| s.as_deref().unwrap_or("running")).collect();
    assert!(shown[0].starts_with("no robot mode yet"), "{shown:?}");
    assert_eq!(shown[shown.len() - 2], "running", "{shown:?}");
    assert!(shown[shown.len() - 1].contains("PROTECTIVE_STOP"), "{shown:?}");
    // Nav2 on Jazzy: stamped twists in the base's frame.
    assert!(report["twists"].as_u64().unwrap() > 10, "{report}");
    assert_eq!(report["frame_ids"], serde_json::json!(["base_link"]), "{report}");
    assert_eq!(bridge.rejected().0, 0, "{:?}", bridge.rejected());
    println!("ur_driver_profile_with_cyclonedds ok");
}

#[test]
#[ignore = "needs the Python package cyclonedds and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn franka_driver_profile_with_cyclonedds() {
    if !recell_testkit::in_loopback_netns("franka_driver_profile_with_cyclonedds", "cyclonedds.domain") {
        return;
    }
    let ros = RosSection {
        arm: ArmDriver::Franka,
        arm_controller: "fr3_velocity_controller".into(),
        ..RosSection::default()
    };
    let (report, stats, bridge, shown) =
        run(&ros, "fr3", 7, &[("PROFILE", "franka"), ("CONTROLLER", "fr3_velocity_controller")]);
    assert_eq!(shown, [None], "the franka profile has no driver modes");
    assert!(count(&report, "normal", "total") > 10, "{report}");
    assert_eq!(report["normal"]["lengths"], serde_json::json!([7]), "{report}");
    assert_eq!(count(&report, "normal", "expected"), count(&report, "normal", "total"), "{report}");
    assert!(report["twists"].as_u64().unwrap() > 10, "{report}");
    assert_eq!((stats.driver_stops, bridge.driver_stop()), (0, None));
    assert_eq!(bridge.rejected().0, 0, "{:?}", bridge.rejected());
    println!("franka_driver_profile_with_cyclonedds ok");
}
