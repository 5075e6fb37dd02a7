//! Interoperability with a real DDS implementation: a CycloneDDS participant
//! (the `cyclonedds` Python package) publishes base poses and an oversized
//! joint state with ROS 2's topic and type names, and receives recell's
//! `Twist` and arm commands. The test runs in a network namespace it creates
//! (`unshare -n`), whose only interface is loopback, so no discovery traffic
//! leaves it. It measures input-to-command latency and checks that recell
//! sends zeros once the poses go stale, and on stop.
//!
//! Ignored by default: it needs `cyclonedds` and a network namespace, which
//! `.ci/run` provides before it runs the ignored tests.

use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use recell_ros::msg::{Twist, Vector3};
use recell_ros::{BridgeConfig, Commands, Freshness, RosBridge, run_loop};

const ARM_JOINTS: usize = 7;

#[test]
#[ignore = "needs the Python package cyclonedds and a network namespace; .ci/run runs it (cargo test -- --ignored)"]
fn ros_interop_with_cyclonedds() {
    if recell_testkit::in_loopback_netns("ros_interop_with_cyclonedds", "cyclonedds.domain") {
        run_in_namespace();
    }
}

fn run_in_namespace() {
    let mut bridge = RosBridge::new(BridgeConfig::default()).expect("bridge");
    let stop = Arc::new(AtomicBool::new(false));
    let stop_loop = Arc::clone(&stop);
    let freshness =
        Freshness { max_age: Duration::from_millis(100), base_pose: true, joint_state: false, skeleton: false };
    let looper = std::thread::spawn(move || {
        // The controller echoes the pose's x as the forward speed, so the
        // peer can match commands to poses and time the round trip.
        let stats = run_loop(&mut bridge, 200.0, freshness, ARM_JOINTS, &stop_loop, |inputs, _now| {
            let x = inputs.base_pose.as_ref()?.message.pose.pose.position.x;
            Some(Commands {
                base: Twist { linear: Vector3 { x, y: 0.0, z: 0.0 }, angular: Vector3::default() },
                arm_joint_velocities: vec![0.1; ARM_JOINTS],
                ..Commands::zero(ARM_JOINTS)
            })
        })
        .expect("loop");
        (stats, bridge)
    });
    let peer = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/cyclone_peer.py");
    let cyclone_config = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/></Interfaces></General></Domain></CycloneDDS>";
    let out = Command::new("python3").arg(&peer).arg("200").env("CYCLONEDDS_URI", cyclone_config).output().unwrap();
    stop.store(true, Ordering::Relaxed);
    let (stats, bridge) = looper.join().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "peer failed: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or("{}")).unwrap();
    println!("peer report: {report}");
    println!("bridge stats: {stats:?}");
    let sent = report["sent"].as_u64().unwrap();
    let echoed = report["echoed"].as_u64().unwrap();
    assert!(echoed * 10 >= sent * 9, "only {echoed} of {sent} poses were answered");
    assert!(report["zeros_after_stop"].as_u64().unwrap() > 0, "no zero command after the poses went stale");
    assert_eq!(report["nonzero_after_stop"].as_u64().unwrap(), 0, "moved on stale input");
    assert!(report["arm_commands"].as_u64().unwrap() > 0);
    assert_eq!(report["arm_first"].as_array().unwrap().len(), ARM_JOINTS);
    let (rejected, line) = bridge.rejected();
    assert!(rejected >= 1, "the oversized JointState was not rejected");
    assert!(line.unwrap().contains("/joint_states"));
    assert!(stats.stale_stops > 0);
    println!(
        "latency p50 {:.3} ms, p99 {:.3} ms",
        report["latency_p50_s"].as_f64().unwrap() * 1e3,
        report["latency_p99_s"].as_f64().unwrap() * 1e3
    );
    println!("ros_interop_with_cyclonedds ok");
}
