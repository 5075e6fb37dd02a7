//! Every subcommand once, on bundled or generated data, through the binary:
//! exit code 0, one JSON document on stdout, and the figures that would be
//! wrong if the command were. The slow whole-cell commands (`demo`, `sweep
//! cell`, `replay`, `ros`, `ros-world`) have their own test files.

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde_json::Value;

fn work_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("recell-smoke-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `recell ARGS --json` in `dir`, asserts exit 0 and returns the JSON.
fn json(dir: &Path, args: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_recell"))
        .args(args)
        .arg("--json")
        .current_dir(dir)
        .output()
        .expect("recell runs");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "recell {args:?} failed ({:?}):\n{stderr}", out.status.code());
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("recell {args:?}: not one JSON document ({e}):\n{stdout}"))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The translation column of a 4×4 row-major pose.
fn translation(pose: &Value) -> [f64; 3] {
    [f(&pose[0][3]), f(&pose[1][3]), f(&pose[2][3])]
}

#[test]
fn kin_fk_jacobian_and_ik_agree() {
    let dir = work_dir("kin");
    // UR5 at zero: the arm lies along -x, its reach a2 + a3 = 0.425 + 0.39225 m.
    let fk = json(&dir, &["kin", "fk", "--robot", "ur5", "--q", "0,0,0,0,0,0"]);
    assert!((translation(&fk["pose"])[0] + 0.81725).abs() < 1e-9, "{}", fk["pose"]);
    let jac = json(&dir, &["kin", "jacobian", "--robot", "fr3", "--lock", "7=0", "--q=-0.1,-0.785,0,-2.356,0,1.57"]);
    let rows = jac["jacobian"].as_array().unwrap();
    assert_eq!((rows.len(), rows[0].as_array().unwrap().len()), (6, 6), "6 × 6 with joint 7 locked");
    let ik = json(&dir, &["kin", "ik", "--robot", "ur5e", "--target", "0.3,0.3,0.4"]);
    assert_eq!(ik["converged"], true);
    let reached = translation(&ik["pose"]);
    for (got, want) in reached.iter().zip([0.3, 0.3, 0.4]) {
        assert!((got - want).abs() < 1e-5, "{reached:?}");
    }
    // The solution's forward kinematics lands on the target too.
    let q: Vec<String> = ik["q"].as_array().unwrap().iter().map(|v| f(v).to_string()).collect();
    let check = json(&dir, &["kin", "fk", "--robot", "ur5e", &format!("--q={}", q.join(","))]);
    assert!(translation(&check["pose"]).iter().zip(reached).all(|(a, b)| (a - b).abs() < 1e-9));
}

#[test]
fn base_scenarios_field_and_sweep() {
    let dir = work_dir("base");
    let list = json(&dir, &["sim", "--list"]);
    let names: Vec<&str> = list.as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
    for want in ["turtlebot-sim-1", "turtlebot-exp-4", "tiago-person-1", "franka-exp-1", "franka-exp-4"] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    let sim = json(&dir, &["sim", "turtlebot-exp-4"]);
    assert_eq!(sim["contact_while_approaching"], false);
    assert!(f(&sim["final_goal_distance_m"]) < 0.2, "{}", sim["final_goal_distance_m"]);
    let field = json(&dir, &["field", "turtlebot-sim-1", "--out", "field"]);
    assert_eq!(field["all_constraints_hold"], true);
    assert!(dir.join("field").read_dir().unwrap().any(|e| e.unwrap().path().extension().is_some_and(|x| x == "svg")));
    let sweep = json(&dir, &["sweep", "tiago-person-1", "--samples", "40", "--seed", "3"]);
    assert_eq!(sweep["samples"], 40);
    assert_eq!(f(&sweep["collision_rate"]), 0.0);
    let again = json(&dir, &["sweep", "tiago-person-1", "--samples", "40", "--seed", "3"]);
    assert_eq!(sweep["clearance_quantiles_m"], again["clearance_quantiles_m"], "same seed, same sweep");
}

#[test]
fn arm_scenario_keeps_the_operator_safe() {
    let dir = work_dir("arm");
    let arm = json(&dir, &["sim", "franka-exp-4"]);
    assert_eq!(arm["contacts_robot_approaching"], 0, "{arm}");
    assert!(arm["avoidance_onset_distance_m"].is_number(), "the arm avoided the operator: {arm}");
}

#[test]
fn markers_generate_detect_and_bench() {
    let dir = work_dir("markers");
    let board = "type = \"grid\"\ncolumns = 3\nrows = 2\nmarker_length = 0.04\nmarker_separation = 0.01\n\
                 dictionary = \"6x6_100\"\nfirst_id = 10\n";
    std::fs::write(dir.join("board.toml"), board).unwrap();
    std::fs::create_dir_all(dir.join("images")).unwrap();
    json(
        &dir,
        &["markers", "generate", "--board", "board.toml", "--pixels", "900", "--margin", "60", "images/board.png"],
    );
    let detect = json(&dir, &["markers", "detect", "images/board.png"]);
    let mut ids: Vec<i64> =
        detect["images"][0]["markers"].as_array().unwrap().iter().map(|m| m["id"].as_i64().unwrap()).collect();
    ids.sort_unstable();
    assert_eq!(ids, (10..16).collect::<Vec<_>>(), "{detect}");
    let bench = json(&dir, &["markers", "bench", "images", "--repeat", "2"]);
    assert_eq!(bench["images"], 1);
    assert!(f(&bench["per_image_ms_median"]) > 0.0);
}

#[test]
fn planner_beats_random_and_respects_its_bound() {
    let dir = work_dir("plan");
    let best = json(&dir, &["plan"]);
    let makespan = f(&best["makespan_s"]);
    assert!(makespan >= f(&best["lower_bound_s"]) - 1e-9, "{best}");
    let random = json(&dir, &["plan", "--method", "random", "--runs", "5"]);
    assert!(makespan <= f(&random["makespan_s"]) + 1e-9, "optimiser {makespan} vs random {}", random["makespan_s"]);
}

#[test]
fn gaze_simulate_follow_and_calibrate() {
    let dir = work_dir("gaze");
    let sim = json(&dir, &["gaze", "simulate", "--out", "gaze.csv", "--seed", "1", "--scenario", "dissertation"]);
    let fixations = sim["fixations"].as_u64().unwrap();
    assert!(fixations >= 5, "{sim}");
    let follow = json(&dir, &["gaze", "follow", "--openface", "gaze.csv", "--filter", "mean:5"]);
    assert_eq!(follow["fixations"].as_u64(), Some(fixations));
    assert!(follow["fixations_reached"].as_u64().unwrap() + 1 >= fixations, "{follow}");
    let cal =
        json(&dir, &["gaze", "calibrate", "--openface", "gaze.csv", "--points", "gaze.truth.csv", "--out", "me.toml"]);
    assert!(f(&cal["angle_rms_deg"]) < 2.0, "{cal}");
    assert!(dir.join("me.toml").exists());
}

#[test]
fn dynamics_generate_simulate_monitor_and_rnea() {
    let dir = work_dir("dyn");
    json(&dir, &["dyn", "generate", "--out", "runs", "--seed", "2"]);
    json(
        &dir,
        &["dyn", "generate", "--out", "faulty", "--seed", "2", "--fault-caster", "1", "--fault-window", "2.5,4.0"],
    );
    // The monitor on the true model flags the dragging caster's window only.
    let healthy = json(&dir, &["dyn", "monitor", "--robot", "runs/truth.toml", "--run", "runs/validation/IY1.csv"]);
    assert_eq!(healthy["flagged"].as_array().unwrap().len(), 0, "{healthy}");
    let faulty = json(&dir, &["dyn", "monitor", "--robot", "faulty/truth.toml", "--run", "faulty/validation/IY1.csv"]);
    let flagged: Vec<f64> = faulty["flagged"].as_array().unwrap().iter().map(|w| f(&w["start_s"])).collect();
    assert!(!flagged.is_empty() && flagged.iter().all(|&s| (1.5..4.5).contains(&s)), "{flagged:?}");
    std::fs::write(dir.join("vel.csv"), "t,v_set,omega_set\n0,0,0\n1,0.5,0\n3,0.5,0.3\n5,0,0\n").unwrap();
    let sim = json(&dir, &["dyn", "simulate", "--input", "vel.csv"]);
    assert_eq!(f(&sim["duration_s"]), 5.0);
    assert!(f(&sim["final_pose"]["x_m"]) > 1.0, "{}", sim["final_pose"]);
    assert!(f(&sim["step_check"]["max_position_m"]) < 1e-6, "halving the step changes the path");
    let rnea = json(&dir, &["dyn", "rnea", "--q", "0,-1.57,0,-1.57,0,0"]);
    // At rest the arm presses down on its mount with its weight.
    assert!(f(&rnea["base_wrench"]["force"][2]) < -100.0, "{rnea}");
}

/// Rotation vector (axis × angle) of a rotation.
fn rvec(r: &UnitQuaternion<f64>) -> Vector3<f64> {
    r.scaled_axis()
}

#[test]
fn calibrations_recover_known_transforms() {
    let dir = work_dir("calibrate");
    let target_from_source =
        Isometry3::from_parts(Translation3::new(0.4, -1.2, 0.05), UnitQuaternion::from_euler_angles(0.02, -0.01, 0.7));
    let mut csv = String::from("source_x,source_y,source_z,target_x,target_y,target_z\n");
    for p in [[0.0, 0.0, 0.0], [2.0, 0.1, 0.0], [0.3, 1.5, 0.1], [1.1, 0.9, 0.4], [1.7, 1.8, 0.2]] {
        let s = nalgebra::Point3::from(p);
        let t = target_from_source * s;
        csv.push_str(&format!("{},{},{},{},{},{}\n", s.x, s.y, s.z, t.x, t.y, t.z));
    }
    std::fs::write(dir.join("points.csv"), csv).unwrap();
    for method in ["rigid", "three-point"] {
        let fit = json(&dir, &["calibrate", method, "points.csv"]);
        let xyz: Vec<f64> = fit["target_from_source"]["xyz"].as_array().unwrap().iter().map(f).collect();
        assert!((xyz[0] - 0.4).abs() < 1e-9 && (xyz[1] + 1.2).abs() < 1e-9, "{method}: {xyz:?}");
        assert!(f(&fit["rms_m"]) < 1e-9);
    }
    // Cones: three tops in the Kinect frame; the frame's origin is cone 1.
    std::fs::write(dir.join("cones.csv"), "kinect_x,kinect_y,kinect_z\n0.5,0.2,2.0\n1.5,0.2,2.1\n0.6,1.1,2.0\n")
        .unwrap();
    let cones = json(&dir, &["calibrate", "cones", "cones.csv"]);
    assert!(
        cones["kinect_from_cones"]["xyz"]
            .as_array()
            .unwrap()
            .iter()
            .map(f)
            .zip([0.5, 0.2, 2.0])
            .all(|(a, b)| (a - b).abs() < 1e-9)
    );
    // Hand-eye: presentations made with a known base_from_camera and
    // tcp_from_marker are solved back to them.
    let base_from_camera = Isometry3::from_parts(
        Translation3::new(0.9, 0.1, 0.6),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(3.0, 0.1, -1.4)),
    );
    let tcp_from_marker = Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.05), UnitQuaternion::identity());
    let mut csv = String::from("tcp_x,tcp_y,tcp_z,tcp_rx,tcp_ry,tcp_rz,cam_x,cam_y,cam_z,cam_rx,cam_ry,cam_rz\n");
    for k in 0..8 {
        let a = k as f64;
        let base_from_tcp = Isometry3::from_parts(
            Translation3::new(0.4 + 0.05 * a.sin(), -0.2 + 0.04 * a, 0.3 + 0.03 * (2.0 * a).cos()),
            UnitQuaternion::from_euler_angles(3.1 - 0.15 * a.cos(), 0.2 * a.sin(), 0.3 * a - 1.0),
        );
        let camera_from_marker = base_from_camera.inverse() * base_from_tcp * tcp_from_marker;
        let (t, r) = (base_from_tcp.translation.vector, rvec(&base_from_tcp.rotation));
        let (c, cr) = (camera_from_marker.translation.vector, rvec(&camera_from_marker.rotation));
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}\n",
            t.x, t.y, t.z, r.x, r.y, r.z, c.x, c.y, c.z, cr.x, cr.y, cr.z
        ));
    }
    std::fs::write(dir.join("presentations.csv"), csv).unwrap();
    let he = json(&dir, &["calibrate", "hand-eye", "presentations.csv", "--write", "he.toml"]);
    let xyz: Vec<f64> = he["least_squares"]["base_from_camera"]["xyz"].as_array().unwrap().iter().map(f).collect();
    for (got, want) in xyz.iter().zip([0.9, 0.1, 0.6]) {
        assert!((got - want).abs() < 1e-6, "{xyz:?}");
    }
    assert!(std::fs::read_to_string(dir.join("he.toml")).unwrap().contains("[base_from_camera]"));
}

#[test]
fn demo_cell_and_its_replay_tell_the_same_run() {
    let dir = work_dir("demo");
    let demo = json(&dir, &["demo", "--cell-only", "--out", "demo"]);
    assert_eq!(demo["completed"], true);
    assert_eq!(demo["tasks_done"], demo["tasks_total"]);
    assert_eq!(demo["contacts"], 0);
    assert!(f(&demo["executed_makespan_s"]) >= f(&demo["planned_makespan_s"]) * 0.9, "{demo}");
    for file in ["report.html", "run/metadata.yaml", "run/run_0.mcap", "cell_gantt.svg", "cell_separation.svg"] {
        assert!(dir.join("demo").join(file).exists(), "{file} not written");
    }
    let replay = json(&dir, &["replay", "demo/run", "--out", "replay"]);
    assert_eq!(replay["complete"], true);
    assert_eq!(replay["tasks"], demo["tasks_total"]);
    assert_eq!(replay["metrics"]["executed_makespan_s"], demo["metrics"]["executed_makespan_s"]);
    assert_eq!(replay["metrics"]["min_separation_m"], demo["metrics"]["min_separation_m"]);
    assert!(dir.join("replay/report.html").exists());
}
