//! `recell demo --live` against an independent client: Python's
//! `websockets` speaks the Foxglove WebSocket protocol to the live view
//! (tests/py/live_client.py), which decodes the ROS messages with
//! mcap-ros2-support's CDR decoder from the advertised `ros2msg` schemas,
//! `foxglove.Log` with a protobuf reader driven by the advertised
//! descriptor set, and the plot values as JSON. The test checks the
//! advertised channels, and that what was served is what the run recorded:
//! every event in order, the plot values of the recorded samples, and the
//! scene byte for byte where the recording has one at the same instant.
//!
//! In a network namespace the test creates (loopback only); ignored by
//! default (it needs `websockets` and `mcap-ros2-support`, which `.ci/run`
//! installs), and built only with the `live` feature.
#![cfg(feature = "live")]

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use recell_cell::CellLog;
use recell_cell::log::topics;
use serde_json::Value;

fn nanos(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

#[test]
#[ignore = "needs the Python package websockets (and mcap-ros2-support) and a network namespace; .ci/run runs it"]
fn the_live_view_serves_what_the_run_records() {
    if !recell_testkit::in_loopback_netns("the_live_view_serves_what_the_run_records", "websockets") {
        return;
    }
    recell_testkit::require_python_module("mcap_ros2");
    let dir = std::env::temp_dir().join(format!("recell-live-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // The bundled cell's first six tasks (the robot drives, localises and
    // works D6 from 490 s), with a skeleton dropout during the robot's
    // task so that the events include a protective stop.
    let case = dir.join("case.json");
    let options = r#"{"tasks": 6, "options": {"faults": {"skeleton_dropouts": [[500.0, 506.0]]}}}"#;
    std::fs::write(&case, options).unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let address = format!("127.0.0.1:{port}");
    let out_dir = dir.join("out");
    let recell = Command::new(env!("CARGO_BIN_EXE_recell"))
        .args(["demo", "--cell-only", "--json", "--live-wait", "--live-rate", "20", "--case"])
        .arg(&case)
        .arg("--out")
        .arg(&out_dir)
        .args(["--live", &address])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let client = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/live_client.py");
    let client = Command::new("python3").arg(client).arg(format!("ws://{address}")).arg("400").output().unwrap();
    let done = recell.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(done.status.success(), "recell demo --live failed:\n{stderr}");
    assert!(client.status.success(), "client failed:\n{}", String::from_utf8_lossy(&client.stderr));
    let run: Value = serde_json::from_slice(&done.stdout).unwrap();
    let seen: Value = serde_json::from_slice(&client.stdout).unwrap();

    // The JSON names the address served, and nothing was lost on the way.
    let live = &run["live"];
    assert_eq!(live["address"], address.as_str(), "{live}");
    assert_eq!(live["url"], format!("ws://{address}"), "{live}");
    assert_eq!(live["events_dropped"], 0, "{live}");
    assert_eq!(live["events_sent"], live["events_published"], "{live}");
    assert_eq!(live["scenes_sent"], live["scenes_published"], "{live}");

    // A viewer can only watch: the server offers no capability (no client
    // publishing, parameters or services).
    assert_eq!(seen["capabilities"], serde_json::json!([]), "{}", seen["capabilities"]);

    // The channels, as advertised.
    let channels: BTreeSet<(String, String, String, String)> = seen["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let s = |k: &str| c[k].as_str().unwrap().to_string();
            (s("topic"), s("encoding"), s("schemaName"), s("schemaEncoding"))
        })
        .collect();
    let expected: BTreeSet<(String, String, String, String)> = [
        ("/tf", "cdr", "tf2_msgs/msg/TFMessage", "ros2msg"),
        ("/tf_static", "cdr", "tf2_msgs/msg/TFMessage", "ros2msg"),
        ("/diagnostics", "cdr", "diagnostic_msgs/msg/DiagnosticArray", "ros2msg"),
        ("/recell/safety_markers", "cdr", "visualization_msgs/msg/MarkerArray", "ros2msg"),
        ("/recell/live", "json", "recell.LiveValues", "jsonschema"),
        ("/recell/events", "protobuf", "foxglove.Log", "protobuf"),
    ]
    .iter()
    .map(|(a, b, c, d)| (a.to_string(), b.to_string(), c.to_string(), d.to_string()))
    .collect();
    assert_eq!(channels, expected);

    let bag = out_dir.join("run");
    let log = CellLog::from_recording(&bag).unwrap();
    let topic = |name: &str| &seen["topics"][name];

    // Events: every one the run recorded, in order, at its time.
    let events = topic("/recell/events")["messages"].as_array().unwrap();
    assert_eq!(events.len(), log.events.len(), "live {} vs recorded {}", events.len(), log.events.len());
    assert!(log.events.iter().any(|e| e.name() == "protective_stop"), "the dropout stops the robot");
    for (live, recorded) in events.iter().zip(&log.events) {
        let ns = live["sec"].as_u64().unwrap() * 1_000_000_000 + live["nsec"].as_u64().unwrap();
        assert_eq!(ns, nanos(recorded.t_s), "{live} vs {recorded:?}");
        let message = live["message"].as_str().unwrap();
        assert!(message.starts_with(recorded.name()), "{message} vs {recorded:?}");
        if let Some(task) = &recorded.task {
            assert!(message.contains(task.as_str()), "{message} vs {recorded:?}");
        }
        assert_eq!(live["name"], "recell");
        // foxglove.Log levels: 2 info, 3 warning, 4 error.
        let level = match recorded.name() {
            "contact" | "task_error" | "arm_error" => 4,
            "protective_stop"
            | "inputs_stale"
            | "pose_jump"
            | "base_unresponsive"
            | "localisation_failed"
            | "operator_report_refused" => 3,
            _ => 2,
        };
        assert_eq!(live["level"], level, "{live}");
    }

    // Plot values: those at a recorded sample's instant equal the sample.
    let values = topic("/recell/live")["messages"].as_array().unwrap();
    assert!(values.len() > 10, "{}", values.len());
    let mut matched = 0;
    for v in values {
        let t = v["t_s"].as_f64().unwrap();
        for f in ["base_v_m_s", "base_omega_rad_s", "arm_speed_rad_s", "protective_distance_m"] {
            assert!(v[f].as_f64().is_some_and(f64::is_finite), "{v}");
        }
        if let Some(s) = log.samples.iter().find(|s| s.t_s == t) {
            matched += 1;
            let sep = v["separation_m"].as_f64().unwrap_or(f64::INFINITY);
            assert_eq!(sep, s.separation_m, "{v}");
            assert_eq!(v["protective_distance_m"].as_f64().unwrap(), s.protective_m, "{v}");
            assert_eq!(v["verdict"], s.verdict.as_str(), "{v}");
            assert_eq!(v["repulsion_ratio"].as_f64().unwrap(), s.repulsion_ratio, "{v}");
        }
    }
    assert!(matched > 0, "no plot value at a recorded sample's instant");
    assert!(values.iter().any(|v| v["base_v_m_s"].as_f64().unwrap().abs() > 0.01), "the base drove");
    let min_live = values.iter().filter_map(|v| v["separation_m"].as_f64()).fold(f64::INFINITY, f64::min);
    assert!(min_live >= run["min_separation_m"].as_f64().unwrap() - 1e-12);

    // The scene: the markers, as the recording holds them at the same instant.
    let recorded = recell_io::recording::read_recording(&bag.join("run_0.mcap")).unwrap();
    let recorded_markers: Vec<_> = recorded.iter().filter(|m| m.topic == topics::SAFETY_MARKERS).collect();
    let markers = topic("/recell/safety_markers")["messages"].as_array().unwrap();
    let mut same = 0;
    for m in markers {
        let kinds = m["markers"].as_array().unwrap();
        assert_eq!(kinds[0][3], 3, "DELETEALL first: {m}");
        let Some(raw) = m["raw"].as_str() else { continue };
        let stamp = m["stamp_ns"].as_u64().unwrap();
        let at_same_time = recorded_markers.iter().find(|r| {
            r.decode::<recell_msgs::MarkerArray>()
                .and_then(|a| a.markers.first().map(|k| k.header.stamp.as_secs()))
                .is_some_and(|t| nanos(t) == stamp)
        });
        if let Some(r) = at_same_time {
            same += 1;
            let hex: String = r.data.iter().map(|b| format!("{b:02x}")).collect();
            assert_eq!(raw, hex, "markers at {stamp} ns differ from the recording");
        }
    }
    assert!(same > 0, "no live scene at a recorded instant");
    let namespaces: BTreeSet<&str> =
        markers.iter().flat_map(|m| m["markers"].as_array().unwrap()).filter_map(|k| k[0].as_str()).collect();
    for ns in ["robot_spheres", "operator_capsules", "ssm_protective_distance", "ssm_verdict"] {
        assert!(namespaces.contains(ns), "{ns} missing: {namespaces:?}");
    }

    // The frames: the robot's, the operator's and the fixed ones.
    let frames = |name: &str| -> BTreeSet<String> {
        topic(name)["messages"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|m| m["frames"].as_array().unwrap())
            .map(|f| format!("{} -> {}", f[0].as_str().unwrap(), f[1].as_str().unwrap()))
            .collect()
    };
    let tf = frames("/tf");
    for f in ["world -> base_link", "arm_link0 -> arm_link1", "world -> operator_torso"] {
        assert!(tf.contains(f), "{f} missing: {tf:?}");
    }
    assert!(tf.iter().any(|f| f.ends_with("-> tcp")), "{tf:?}");
    let fixed = frames("/tf_static");
    for f in ["world -> pack", "world -> kinect_0", "base_link -> arm_link0", "base_link -> marker_camera"] {
        assert!(fixed.contains(f), "{f} missing: {fixed:?}");
    }
    let diagnostics = topic("/diagnostics")["messages"].as_array().unwrap();
    assert!(
        diagnostics.iter().any(|d| d["status"]
            .as_array()
            .unwrap()
            .iter()
            .any(|s| s[0] == "recell: SSM supervisor" && s[2].as_str().unwrap().starts_with("protective stop"))),
        "the stop and its reason in /diagnostics"
    );
    println!("the_live_view_serves_what_the_run_records ok");
}
