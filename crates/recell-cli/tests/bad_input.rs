//! Bad input gives exit code 2 and a message naming the file, the line or
//! row and the field, never a panic, a hang or a wrong answer with exit 0.
//! One test per class the outside fuzzer found; the inputs are the recorded
//! cases of the fuzz harness (`crates/recell-fuzz/tests/data/crashes`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../recell-fuzz/tests/data/crashes").join(name)
}

fn recell(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recell")).args(args).output().expect("recell runs")
}

/// Runs `args`, expects exit 2 and every `needles` in the message.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let out = recell(args);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: '{n}' missing from: {err}");
    }
    err
}

fn temp(name: &str, bytes: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("recell-bad-input-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn scenario_sensor_rate_of_i64_max_is_refused_not_a_capacity_overflow() {
    let p = case("scenario-toml-issue20-rate-hz-i64-max.toml");
    refused(&["sim", s(&p)], &["scenario-toml-issue20-rate-hz-i64-max.toml", "sensors.people", "rate_hz", "Hz"]);
}

#[test]
fn scenario_start_at_minus_1e308_is_refused_before_any_plot() {
    let p = case("scenario-toml-issue20-start-minus-1e308.toml");
    let out = std::env::temp_dir().join(format!("recell-bad-plot-{}", std::process::id()));
    refused(&["sim", s(&p), "--out", s(&out)], &["robot.start[0]", "-1e308", "[-10000, 10000] m"]);
    refused(&["field", s(&p), "--out", s(&out)], &["robot.start[0]"]);
}

#[test]
fn obstacle_at_minus_1e308_is_refused_by_sim_and_field_without_hanging() {
    let p = case("scenario-toml-issue20-obstacle-minus-1e308.toml");
    let out = std::env::temp_dir().join(format!("recell-bad-obstacle-{}", std::process::id()));
    refused(&["sim", s(&p), "--out", s(&out)], &["obstacles[0].center[1]"]);
    refused(&["field", s(&p), "--out", s(&out)], &["obstacles[0].center[1]"]);
    refused(&["sim", "cell-a-base", "--set", "robot.start=[-1e308, 0.0]"], &["robot.start[0]"]);
}

#[test]
fn scenario_step_count_is_bounded_and_the_option_sets_the_bound() {
    refused(&["sim", "tiago-person-1", "--set", "duration_s=1e6"], &["control steps", "[1, 10000000]", "--max-steps"]);
    refused(&["sim", "tiago-person-1", "--max-steps", "10"], &["control steps", "[1, 10]"]);
}

#[test]
fn planner_zone_at_1e308_is_refused_naming_file_line_and_field() {
    let p = case("plan-cell-toml-issue20-zone-x-1e308.toml");
    refused(
        &["plan", "--cell", s(&p), "--runs", "10"],
        &["plan-cell-toml-issue20-zone-x-1e308.toml", "row", "x_m", "1e308"],
    );
}

#[test]
fn nan_and_infinite_task_numbers_are_refused_with_file_and_row() {
    let p = case("task-csv-issue20-na-nan-taa-inf.csv");
    refused(
        &["plan", "--tasks", s(&p), "--runs", "10"],
        &["task-csv-issue20-na-nan-taa-inf.csv", "row 2", "na", "NaN"],
    );
    let p = case("task-csv-issue20-duration-1e308.csv");
    refused(&["plan", "--tasks", s(&p), "--runs", "10"], &["row 2", "human_s", "1e308"]);
}

#[test]
fn planner_meaning_errors_name_file_and_row() {
    let text = recell_plan::bundled::BOLT_TASKS_CSV;
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[5] = lines[5].replacen(",D4,", ",D999,", 1);
    let p = temp("unknown-pred.csv", (lines.join("\n") + "\n").as_bytes());
    let e =
        refused(&["plan", "--tasks", s(&p), "--runs", "10"], &["unknown-pred.csv", "row 6", "predecessors", "D999"]);
    assert!(e.contains("unknown predecessor"), "{e}");
    let dup = text.replacen("D2,P1", "D1,P1", 1);
    let p = temp("dup.csv", dup.as_bytes());
    refused(&["plan", "--tasks", s(&p), "--runs", "10"], &["dup.csv", "row 3", "duplicate task id"]);
}

#[test]
fn urdf_with_infinite_origin_or_deep_nesting_is_refused() {
    let p = case("urdf-issue20-origin-inf.urdf");
    refused(&["kin", "fk", "--urdf", s(&p)], &["urdf-issue20-origin-inf.urdf", "origin xyz[1]", "inf", "line"]);
    let p = case("urdf-issue20-nested-5000.urdf");
    refused(&["kin", "fk", "--urdf", s(&p)], &["urdf-issue20-nested-5000.urdf", "nest more than 64"]);
}

#[test]
fn camera_with_fx_1e308_is_refused() {
    let cam = case("camera-toml-issue20-fx-1e308.toml");
    let img = temp("blank.png", &blank_png());
    refused(&["markers", "detect", "--camera", s(&cam), "--marker-size", "0.05", s(&img)], &["fx", "1e308", "px"]);
}

#[test]
fn calibration_with_1e308_coordinates_is_refused_naming_line_and_column() {
    let p = case("calibration-csv-issue20-1e308.csv");
    refused(&["calibrate", "rigid", s(&p)], &["calibration-csv-issue20-1e308.csv", "line 2", "target_x"]);
    let cones = temp("cones.csv", b"kinect_x,kinect_y,kinect_z\n0,0,1e308\n1,0,0\n0,1,0\n");
    refused(&["calibrate", "cones", s(&cones)], &["line 2", "kinect_z"]);
}

#[test]
fn calibration_row_counts_are_bounded_and_the_option_raises_them() {
    let p = case("calibration-csv-issue20-2100-presentations.csv");
    refused(&["calibrate", "hand-eye", s(&p)], &["line 2002", "--max-rows"]);
    let out = recell(&["calibrate", "hand-eye", s(&p), "--max-rows", "3000", "--json"]);
    assert_ne!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    let mut rigid = String::from("source_x,source_y,source_z,target_x,target_y,target_z\n");
    for k in 0..80_000 {
        let (x, y, z) = ((k % 97) as f64 * 0.01, (k % 89) as f64 * 0.01, (k % 83) as f64 * 0.01);
        rigid += &format!("{x},{y},{z},{},{},{}\n", x + 1.0, y, z);
    }
    let p = temp("rigid-80000.csv", rigid.as_bytes());
    refused(&["calibrate", "rigid", s(&p)], &["more than 10000 rows", "--max-rows"]);
}

#[test]
fn hand_eye_file_with_rpy_1e308_is_refused() {
    let he = case("hand-eye-toml-issue20-rpy-1e308.toml");
    let map = temp("map.toml", recell_cell::cell::BUNDLED_MARKERS.as_bytes());
    let cam = temp("cam.toml", recell_vision::bundled::REALSENSE_D435_1280X720_TOML.as_bytes());
    let img = temp("blank2.png", &blank_png());
    refused(
        &["locate", "--map", s(&map), "--camera", s(&cam), "--hand-eye", s(&he), s(&img)],
        &["hand-eye-toml-issue20-rpy-1e308.toml", "rpy_deg[0]"],
    );
}

#[test]
fn files_that_are_not_utf8_are_bad_input_everywhere() {
    let bad = b"name = \"x\"\nrate_hz = 3\xff0\n";
    let p = temp("latin1.toml", bad);
    refused(&["sim", s(&p)], &["latin1.toml", "UTF-8", "line 2"]);
    let p = temp("latin1.csv", b"id,zone,predecessors,human_s,human_tool,robot_s,robot_tool\nD1,c\xe9,,1,h,,\n");
    refused(&["plan", "--tasks", s(&p), "--runs", "10"], &["latin1.csv", "UTF-8", "row 2"]);
    let p = temp("latin1-cell.toml", b"[[zone]]\nid = \"\xe9\"\n");
    refused(&["plan", "--cell", s(&p), "--runs", "10"], &["latin1-cell.toml", "UTF-8"]);
    let p = temp("latin1.urdf", b"<robot name=\"r\xe9\"></robot>");
    refused(&["kin", "fk", "--urdf", s(&p)], &["latin1.urdf", "UTF-8"]);
    let p = temp("latin1-points.csv", b"source_x,source_y,source_z,target_x,target_y,target_z\n0,0,\xb00,0,0,0\n");
    refused(&["calibrate", "rigid", s(&p)], &["latin1-points.csv", "UTF-8"]);
}

/// A 64 × 64 white PNG.
fn blank_png() -> Vec<u8> {
    let mut out = Vec::new();
    image::GrayImage::from_pixel(64, 64, image::Luma([255u8]))
        .write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

#[test]
fn xlsx_zip_bomb_is_refused_naming_the_file_and_the_bound() {
    // 16 MiB of zeros deflated to 16 KB; the entry declares 1000 bytes.
    let p = case("task-xlsx-zip-bomb-16MiB-declares-1000-bytes.xlsx");
    refused(
        &["plan", "--tasks", s(&p), "--runs", "10"],
        &["task-xlsx-zip-bomb-16MiB-declares-1000-bytes.xlsx", "inflates to more than the 1000 bytes it declares"],
    );
}

#[test]
fn marker_map_with_a_bad_quaternion_is_refused_naming_file_line_and_field() {
    let map = temp(
        "bad_map.toml",
        b"dictionary = \"6x6_100\"\nmarker_size = 0.067\n\n[[markers]]\nid = 0\nxyz = [0, 0, 0]\nquat_xyzw = [0.5, 0, 0, 0.5]\n",
    );
    let cam = Path::new(env!("CARGO_MANIFEST_DIR")).join("../recell-vision/data/realsense_d435_1280x720.toml");
    let he = temp("he.toml", b"[base_from_camera]\nxyz = [0.4, -0.1, 0.6]\nrpy_deg = [-120, 0, -90]\n");
    let img = temp("blank.png", &blank_png());
    refused(
        &["locate", "--map", s(&map), "--camera", s(&cam), "--hand-eye", s(&he), s(&img)],
        &["bad_map.toml", "markers[0].quat_xyzw (line 7)", "norm is 0.7071", "within 0.001"],
    );
}

#[test]
fn a_live_view_off_loopback_or_with_a_bad_address_or_rate_is_refused() {
    // Refused before anything runs, with or without the `live` feature.
    refused(&["demo", "--cell-only", "--live", "0.0.0.0:8765"], &["not a loopback address", "--live-allow-remote"]);
    refused(&["ros", "--live", "192.168.10.5:8765"], &["not a loopback address"]);
    refused(&["demo", "--cell-only", "--live", "host:80"], &["--live host:80: expected IP:PORT"]);
    refused(&["demo", "--cell-only", "--live", "--live-rate", "0"], &["--live-rate 0"]);
}
