//! ROS in the loop: the simulator's world publishes its sensors over DDS
//! and applies the commands it receives (`recell ros-world`), while `recell
//! ros --use-sim-time` controls it, following the world's `/clock` in
//! lockstep. The run must be the in-process run of the same cell and seed:
//! the same tasks in the same order, the same events (kinds and order), the
//! same localisations and contacts, and the same times. Both run on
//! loopback in a network namespace the test creates.
//!
//! The tolerance on times is one control tick (10 ms). In lockstep the
//! runtime sees every input of a tick before it ticks, so DDS latency adds
//! no delay; what remains is the wire format: times travel as whole
//! nanoseconds (`builtin_interfaces/Time`) and headings as quaternions, so
//! the runtime's inputs differ from the in-process ones by about 1e-9 s and
//! 1e-16 rad, which moves a threshold crossing by at most one tick.
#![cfg(feature = "ros")]

use std::path::PathBuf;
use std::process::{Command, Stdio};

use recell_cell::cell::{BUNDLED_CELL, Cell};
use recell_cell::log::CellLog;
use recell_cell::{SimOptions, plan, simulate};

const TASKS: usize = 8;
/// Simulated time of the DDS run, s.
const UNTIL_S: f64 = 700.0;
/// Events and tasks up to this time are compared (the in-process run goes on), s.
const COMPARED_S: f64 = UNTIL_S - 5.0;
/// One control tick, s.
const TOLERANCE_S: f64 = 0.0101;

/// The bundled cell with an operator interface that reports starts, a
/// triggered camera and the simulator's clock.
fn lockstep_cell(dir: &std::path::Path) -> PathBuf {
    let head = &BUNDLED_CELL[..BUNDLED_CELL.find("[ros]").expect("the bundled cell has a [ros] section")];
    let text = format!(
        "{head}[ros]\ninterfaces = [\"127.0.0.1\"]\ncamera_topic = \"/camera/color/image_raw\"\n\
         camera_trigger_topic = \"/camera/trigger\"\noperator_task_topic = \"/cell/operator_task\"\n\
         operator_done_topic = \"/cell/operator_done\"\noperator_start_topic = \"/cell/operator_start\"\n\
         operator_next_topic = \"/cell/operator_next\"\nuse_sim_time = true\n"
    );
    let path = dir.join("lockstep_cell.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
#[ignore = "needs a network namespace (root) and the DDS peer; .ci/run runs it (cargo test -- --ignored)"]
fn a_run_over_dds_equals_the_run_in_process() {
    if !recell_testkit::in_loopback_namespace("a_run_over_dds_equals_the_run_in_process") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("recell-ros-loop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cell_path = lockstep_cell(&dir);
    let recording = dir.join("ros.mcap");
    let exe = env!("CARGO_BIN_EXE_recell");
    let tasks = TASKS.to_string();
    let recell = Command::new(exe)
        .args(["ros", "--json", "--tasks", &tasks, "--cell"])
        .arg(&cell_path)
        .arg("--record")
        .arg(&recording)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let world = Command::new(exe)
        .args(["ros-world", "--json", "--tasks", &tasks, "--until", &UNTIL_S.to_string(), "--cell"])
        .arg(&cell_path)
        .output()
        .unwrap();
    Command::new("kill").args(["-TERM", &recell.id().to_string()]).status().unwrap();
    let done = recell.wait_with_output().unwrap();
    let world_out = String::from_utf8_lossy(&world.stdout);
    let ros_err = String::from_utf8_lossy(&done.stderr);
    assert!(world.status.success(), "ros-world failed: {world_out}\n{}", String::from_utf8_lossy(&world.stderr));
    assert!(done.status.success(), "recell ros failed: {ros_err}");
    let world_report: serde_json::Value = serde_json::from_str(&world_out).unwrap();
    println!("world: {world_report}");
    assert!(world_report["images"].as_u64().unwrap() >= 1, "no localisation within the run");
    let over_dds = CellLog::from_recording(&recording).unwrap();

    // The same cell and seed in process.
    let cell = Cell::load(&cell_path).unwrap().with_first_tasks(TASKS).unwrap();
    let schedule = plan(&cell);
    let in_process = simulate(&cell, &schedule, &SimOptions::default(), None).unwrap().log;

    let events = |log: &CellLog| -> Vec<(String, Option<String>, f64)> {
        log.events
            .iter()
            .filter(|e| e.t_s <= COMPARED_S)
            .map(|e| (e.name().to_string(), e.task.clone(), e.t_s))
            .collect()
    };
    let (a, b) = (events(&in_process), events(&over_dds));
    println!("{} events compared, the last at {:.2} s", a.len(), a.last().map_or(0.0, |e| e.2));
    let names = |v: &[(String, Option<String>, f64)]| v.iter().map(|e| (e.0.clone(), e.1.clone())).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b), "the events differ:\nin process {a:?}\nover DDS   {b:?}");
    let kinds: Vec<&str> = a.iter().map(|e| e.0.as_str()).collect();
    for kind in ["drive_start", "drive_end", "tool_change", "localised", "task_start", "task_end"] {
        assert!(kinds.contains(&kind), "no {kind} within the compared time: {kinds:?}");
    }
    let worst = a.iter().zip(&b).map(|(x, y)| (x.2 - y.2).abs()).fold(0.0, f64::max);
    println!("largest event time difference {worst:.2e} s");
    assert!(worst <= TOLERANCE_S, "event times differ by {worst} s");

    // The executed tasks, in order, with their times.
    let tasks = |log: &CellLog| -> Vec<(String, String, f64, f64)> {
        let mut t: Vec<_> = log
            .executed
            .iter()
            .filter(|t| t.end_s <= COMPARED_S)
            .map(|t| (t.task.clone(), t.agent.clone(), t.start_s, t.end_s))
            .collect();
        t.sort_by(|x, y| x.2.total_cmp(&y.2));
        t
    };
    let (ta, tb) = (tasks(&in_process), tasks(&over_dds));
    assert!(!ta.is_empty());
    assert_eq!(
        ta.iter().map(|t| (&t.0, &t.1)).collect::<Vec<_>>(),
        tb.iter().map(|t| (&t.0, &t.1)).collect::<Vec<_>>()
    );
    for (x, y) in ta.iter().zip(&tb) {
        assert!((x.2 - y.2).abs() <= TOLERANCE_S && (x.3 - y.3).abs() <= TOLERANCE_S, "{x:?} vs {y:?}");
    }

    // The localisations: the same markers, the same fit.
    let detections = |log: &CellLog| log.detections.iter().filter(|d| d.t_s <= COMPARED_S).cloned().collect::<Vec<_>>();
    let (da, db) = (detections(&in_process), detections(&over_dds));
    assert!(!da.is_empty());
    assert_eq!(da.len(), db.len());
    for (x, y) in da.iter().zip(&db) {
        assert_eq!((&x.task, &x.ids, x.inliers), (&y.task, &y.ids, y.inliers));
        assert!((x.rms_px.unwrap_or(0.0) - y.rms_px.unwrap_or(0.0)).abs() < 1e-6, "{x:?} vs {y:?}");
        assert!((x.t_s - y.t_s).abs() <= TOLERANCE_S);
    }
    // No contact in either; no input ever went stale over DDS.
    let contacts = |log: &CellLog| log.events.iter().filter(|e| e.name() == "contact" && e.t_s <= COMPARED_S).count();
    assert_eq!(contacts(&in_process), contacts(&over_dds));
    assert!(!over_dds.events.iter().any(|e| e.name() == "inputs_stale"), "{ros_err}");
    std::fs::remove_dir_all(&dir).ok();
    println!("a_run_over_dds_equals_the_run_in_process ok");
}
