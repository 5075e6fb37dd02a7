//! `recell sim franka-… --operator-recording FILE`: a generated Azure
//! Kinect JSON (two people, in the camera frame) replayed as the people of
//! `franka-exp-1`, its contacts classified in the JSON; bad input refused
//! with exit 2.

use std::path::PathBuf;
use std::process::{Command, Output};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use recell_core::skeleton::{AZURE_JOINT_COUNT, AZURE_TO_KINECT_V2, AzureSource, JointId};
use recell_sim::arm::operator::{ReachMotion, Side, WalkMotion};

fn recell(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recell")).args(args).output().expect("run recell")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("recell-sim-recording-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// `--world-from-camera` of the recording, and the same as a transform.
const CAMERA: &str = "2.6,0.4,1.5,-100,3,-83";
fn world_from_camera() -> Isometry3<f64> {
    let r = [-100.0f64, 3.0, -83.0].map(f64::to_radians);
    Isometry3::from_parts(Translation3::new(2.6, 0.4, 1.5), UnitQuaternion::from_euler_angles(r[0], r[1], r[2]))
}

/// An offline-processor JSON: the operator reaching towards the robot, a
/// colleague walking past, 30 Hz with every fifth frame dropped, in mm.
fn azure_json(duration_s: f64) -> String {
    let reach = ReachMotion {
        spine_base_m: [1.2, -0.05, 1.0],
        facing_deg: 180.0,
        arm: Side::Left,
        target_m: [0.66, -0.12, 1.22],
        start_s: 2.0,
        extend_s: 1.2,
        hold_s: 2.0,
        retract_s: 1.2,
    };
    let walk = WalkMotion { from_m: [2.2, -2.0, 1.0], to_m: [2.2, 2.0, 1.0], start_s: 0.5, speed_m_s: 1.0 };
    let camera_from_world = world_from_camera().inverse();
    let mut frames = Vec::new();
    let mut id = 0;
    while id as f64 / 30.0 <= duration_s {
        let t = id as f64 / 30.0;
        if id % 5 != 4 {
            let bodies: Vec<String> = [(1, reach.skeleton_at(t)), (2, walk.skeleton_at(t))]
                .iter()
                .map(|(body, f)| {
                    // Every Azure joint from its Kinect V2 joint; the rest from the nearest one.
                    let mut joints = [f.joint(JointId::SpineMid); AZURE_JOINT_COUNT];
                    for (k, src) in AZURE_TO_KINECT_V2.iter().enumerate() {
                        match *src {
                            AzureSource::Joint(i) => joints[i] = f.joints[k],
                            AzureSource::Midpoint(i, j) => {
                                joints[i] = f.joints[k] + nalgebra::Vector3::new(0.0, 0.08, 0.0);
                                joints[j] = f.joints[k] - nalgebra::Vector3::new(0.0, 0.08, 0.0);
                            }
                        }
                    }
                    let text: Vec<String> = joints
                        .iter()
                        .map(|p| {
                            let c: Point3<f64> = camera_from_world * p * 1000.0;
                            format!("[{:.3},{:.3},{:.3}]", c.x, c.y, c.z)
                        })
                        .collect();
                    format!("{{\"body_id\":{body},\"joint_positions\":[{}]}}", text.join(","))
                })
                .collect();
            frames.push(format!(
                "{{\"frame_id\":{id},\"timestamp_usec\":{},\"num_bodies\":2,\"bodies\":[{}]}}",
                (t * 1e6).round() as u64 + 1000,
                bodies.join(",")
            ));
        }
        id += 1;
    }
    format!("{{\"k4abt_sdk_version\":\"1.1.2\",\"frames\":[\n{}\n]}}\n", frames.join(",\n"))
}

#[test]
fn a_recorded_session_replays_as_the_operator_with_contacts_classified() {
    let path = scratch("session.json");
    std::fs::write(&path, azure_json(8.0)).unwrap();
    let p = path.to_str().unwrap();
    let args = [
        "sim",
        "franka-exp-1",
        "--operator-recording",
        p,
        "--world-from-camera",
        CAMERA,
        "--set",
        "max_time_s=8",
        "--json",
    ];
    let out = recell(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["recording"]["other_people"], 1);
    assert_eq!(doc["recording"]["fit"], "trim");
    assert_eq!(doc["recording"]["view"], "cameras", "the scenario's cameras see the recording by default");
    assert_eq!(doc["person_min_distance_m"].as_array().unwrap().len(), 2);
    assert!(doc["contacts"].is_array());
    assert_eq!(doc["contacts_robot_approaching"], 0, "{}", doc["contacts"]);
    // The reach comes towards the arm: it repels.
    assert!(doc["max_repulsion_m_s"].as_f64().unwrap() > 0.05, "{}", doc["max_repulsion_m_s"]);
    // 8 s of recording in an 8 s run, trimmed: the data goes stale only at the end, if at all.
    let looped = recell(&[&args[..], &["--loop", "--jump-rule", "stop"]].concat());
    assert!(looped.status.success(), "{}", String::from_utf8_lossy(&looped.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&looped.stdout).unwrap();
    assert_eq!(doc["recording"]["fit"], "loop");
    // The human summary names the contacts.
    let text = recell(&args[..args.len() - 1]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("contacts:"));
}

#[test]
fn bad_recordings_and_options_exit_2_with_the_place_named() {
    let path = scratch("cut.json");
    let text = azure_json(1.0);
    std::fs::write(&path, &text[..text.len() / 2]).unwrap();
    let p = path.to_str().unwrap();
    let out = recell(&["sim", "franka-exp-1", "--operator-recording", p]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cut.json") && err.contains("line"), "{err}");
    let good = scratch("good.json");
    std::fs::write(&good, azure_json(1.0)).unwrap();
    let g = good.to_str().unwrap();
    let out = recell(&["sim", "franka-exp-1", "--operator-recording", g, "--world-from-camera", "1,2,3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--world-from-camera"));
    let csv = scratch("kinect.csv");
    std::fs::write(&csv, "Time,SpineBase_X\n0,1\n").unwrap();
    let out = recell(&["sim", "franka-exp-1", "--operator-recording", csv.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--mapping"));
    let out = recell(&["sim", "turtlebot-sim-1", "--operator-recording", g]);
    assert_eq!(out.status.code(), Some(2));
}
