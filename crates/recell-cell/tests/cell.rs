//! The whole cell in simulation: the Bolt plan executed end to end, planned
//! vs executed times, the recording and the report round trip, every fault
//! injected with its outcome, the gaze cue, and bad cell files.

use std::collections::HashMap;

use recell_cell::cell::{BUNDLED_CELL, Cell, CellError};
use recell_cell::log::{CellLog, RecordingForm, TaskRecord};
use recell_cell::run::{Faults, PoseJump, SimOptions, plan, simulate};
use recell_cell::{CellRun, Event, EventKind};
use recell_plan::{AgentKind, Schedule};

fn short_cell(n: usize) -> (Cell, Schedule) {
    let cell = Cell::bundled().unwrap().with_first_tasks(n).unwrap();
    let schedule = plan(&cell);
    (cell, schedule)
}

fn events<'a>(log: &'a CellLog, kind: &str) -> Vec<&'a Event> {
    log.events.iter().filter(|e| e.name() == kind).collect()
}

/// Whether `e` is a protective stop for operator data that is too old.
fn stale_stop(e: &Event) -> bool {
    matches!(&e.kind, EventKind::ProtectiveStop { reason, .. } if reason.contains("StaleOperator"))
}

/// The executed work windows of the robot's tasks.
fn robot_tasks(log: &CellLog) -> Vec<&TaskRecord> {
    log.executed.iter().filter(|t| t.agent == "robot").collect()
}

#[test]
fn the_bolt_plan_is_executed_end_to_end_without_contact_and_as_planned() {
    let cell = Cell::bundled().unwrap();
    let schedule = plan(&cell);
    let run = simulate(&cell, &schedule, &SimOptions::default(), None).unwrap();
    let m = &run.metrics;
    assert!(m.completed, "{m:?}");
    assert_eq!(m.tasks_done, 46);
    assert_eq!(m.contacts, 0);
    assert!(m.min_separation_m > 0.0);
    assert!(m.min_table_clearance_m > 0.0, "the base touched the table: {}", m.min_table_clearance_m);
    // The stops it reports are the stops in its log.
    assert_eq!(m.protective_stops, events(&run.log, "protective_stop").len());
    // Planned vs executed: the executed cycle is the planned one plus the
    // real walking and driving, never shorter than the plan by more than
    // the rounding of the tick.
    assert!(m.executed_makespan_s >= m.planned_makespan_s - 1.0, "{m:?}");
    assert!(m.executed_makespan_s <= m.planned_makespan_s * 1.15, "{m:?}");

    let inst = &cell.instance;
    let by_id: HashMap<&str, &TaskRecord> = run.log.executed.iter().map(|t| (t.task.as_str(), t)).collect();
    assert_eq!(by_id.len(), 46);
    for (i, task) in inst.tasks.iter().enumerate() {
        let done = by_id[task.id.as_str()];
        // Precedence holds in execution.
        for p in &task.predecessors {
            let pred = by_id[inst.tasks[*p].id.as_str()];
            assert!(done.start_s >= pred.end_s - 1e-9, "{} started before {} ended", task.id, inst.tasks[*p].id);
        }
        // Every task ran for at least its planned duration (the operator
        // exactly; the robot longer when repelled or stopped).
        let (a, placed) = schedule
            .agents
            .iter()
            .enumerate()
            .find_map(|(a, s)| s.tasks.iter().find(|t| t.task == i).map(|t| (a, t)))
            .unwrap();
        let planned = placed.end_s - placed.start_s;
        let executed = done.end_s - done.start_s;
        assert_eq!(done.agent, inst.agents[a].kind.name(), "{} ran on the planned agent", task.id);
        if done.agent == "human" {
            assert!((executed - planned).abs() < 0.02, "{}: {executed} vs {planned}", task.id);
        } else {
            assert!(executed >= planned - 0.02 && executed < planned + 60.0, "{}: {executed} vs {planned}", task.id);
        }
    }
    // Zone exclusion: no human and robot task overlap in the same zone.
    for r in robot_tasks(&run.log) {
        for h in run.log.executed.iter().filter(|t| t.agent == "human" && t.zone == r.zone) {
            assert!(
                h.end_s <= r.start_s + 1e-9 || r.end_s <= h.start_s + 1e-9,
                "{} and {} overlap in {}",
                r.task,
                h.task,
                r.zone
            );
        }
    }
    // Each agent did its tasks in the planned order (no gaze cue).
    for (a, agent) in inst.agents.iter().enumerate() {
        let planned: Vec<&str> = schedule.agents[a].tasks.iter().map(|t| inst.tasks[t.task].id.as_str()).collect();
        let mut executed: Vec<&TaskRecord> = run.log.executed.iter().filter(|t| t.agent == agent.kind.name()).collect();
        executed.sort_by(|x, y| x.start_s.total_cmp(&y.start_s));
        let executed: Vec<&str> = executed.iter().map(|t| t.task.as_str()).collect();
        assert_eq!(planned, executed, "{}", agent.id);
    }
    // Localisation from the markers beats the base's own pose estimate.
    assert_eq!(m.localisations, robot_tasks(&run.log).len());
    assert!(m.max_target_error_mm < 5.0, "{m:?}");
    assert!(m.max_odometry_error_mm > 3.0 * m.max_target_error_mm, "{m:?}");
}

#[test]
fn the_recording_rebuilds_the_same_log_and_report() {
    let (cell, schedule) = short_cell(6);
    let dir = std::env::temp_dir().join(format!("recell-cell-roundtrip-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    // A ROS 2 bag directory, and the Foxglove JSON form of the same run.
    let bag = dir.join("bag");
    let run = simulate(&cell, &schedule, &SimOptions::default(), Some((&bag, RecordingForm::Ros2))).unwrap();
    assert!(bag.join("metadata.yaml").is_file() && bag.join("bag_0.mcap").is_file());
    let back = CellLog::from_recording(&bag).unwrap();
    assert_eq!(back, run.log);
    assert_eq!(back.report(), run.log.report());
    let path = dir.join("run.mcap");
    let json = simulate(&cell, &schedule, &SimOptions::default(), Some((&path, RecordingForm::FoxgloveJson))).unwrap();
    assert_eq!(json.log, run.log);
    let back = CellLog::from_recording(&path).unwrap();
    assert_eq!(back, run.log);
    assert_eq!(back.report(), run.log.report());
    assert!(!back.samples.is_empty() && !back.executed.is_empty() && back.metrics.is_some());
    // The HTML report carries the same content.
    let html = recell_io::report::render_html(&run.log.report()).unwrap();
    assert_eq!(recell_io::report::read_html(&html).unwrap(), back.report());
    // A file that is not a cell recording is named in the error.
    let other = dir.join("other.mcap");
    let mut r = recell_io::recording::Recorder::create(&other).unwrap();
    r.json("/x", 0.0, &serde_json::json!({"a": 1})).unwrap();
    r.finish().unwrap();
    let e = CellLog::from_recording(&other).unwrap_err().to_string();
    assert!(e.contains("other.mcap") && e.contains("not a recell cell recording"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A baseline run of the first tasks, to place faults in its time line.
fn baseline(n: usize) -> (Cell, Schedule, CellLog) {
    let (cell, schedule) = short_cell(n);
    let run = simulate(&cell, &schedule, &SimOptions::default(), None).unwrap();
    assert!(run.metrics.completed);
    (cell, schedule, run.log)
}

#[test]
fn a_skeleton_dropout_stops_the_arm_within_the_age_limit_and_the_run_goes_on() {
    let (cell, schedule, log) = baseline(6);
    let task = robot_tasks(&log)[0];
    let from = task.start_s + 5.0;
    let options = SimOptions {
        faults: Faults { skeleton_dropouts: vec![[from, from + 3.0]], ..Faults::default() },
        ..SimOptions::default()
    };
    let run = simulate(&cell, &schedule, &options, None).unwrap();
    let stops = events(&run.log, "protective_stop");
    let stale = stops.iter().find(|e| stale_stop(e) && e.t_s >= from).expect("a stale stop");
    let age = cell.file.safety.supervisor.max_operator_age_s;
    assert!(stale.t_s <= from + age + 0.02, "stopped at {} for a dropout from {from}", stale.t_s);
    // Stopped for (about) the whole dropout, then resumed.
    assert!(run.metrics.stop_time_s >= 3.0 - age - 0.05, "{:?}", run.metrics);
    assert!(run.metrics.completed && run.metrics.contacts == 0);
    // The recording shows why: the samples during the dropout are stops.
    assert!(
        run.log
            .samples
            .iter()
            .filter(|s| s.t_s > from + 0.3 && s.t_s < from + 2.9)
            .all(|s| s.verdict == "protective_stop")
    );
    // The task took longer by about the stop.
    let late = run.log.executed.iter().find(|t| t.task == task.task).unwrap();
    assert!(late.end_s - late.start_s > task.end_s - task.start_s + 2.0);
}

#[test]
fn skeleton_latency_beyond_the_age_limit_keeps_the_robot_stopped() {
    let (mut cell, schedule, _) = baseline(6);
    cell.file.sim.max_time_s = 200.0;
    let options =
        SimOptions { faults: Faults { skeleton_extra_latency_s: 0.2, ..Faults::default() }, ..SimOptions::default() };
    let run = simulate(&cell, &schedule, &options, None).unwrap();
    // Every operator frame arrives older than the limit: the base never drives, the arm never moves.
    assert!(!run.metrics.completed);
    let start = &run.log.samples[0];
    assert!(run.log.samples.iter().all(|s| (s.base[0] - start.base[0]).hypot(s.base[1] - start.base[1]) < 0.01));
    assert!(
        run.log
            .samples
            .iter()
            .filter(|s| s.status.contains("driving") && s.t_s > 0.2)
            .all(|s| s.verdict == "protective_stop")
    );
    assert!(events(&run.log, "protective_stop").iter().any(|e| stale_stop(e)));
    assert!(robot_tasks(&run.log).is_empty());
    assert_eq!(run.metrics.contacts, 0);
}

#[test]
fn lost_markers_hold_the_arm_until_they_are_seen_again() {
    let (cell, schedule, log) = baseline(6);
    let first = log.detections[0].t_s;
    let options = SimOptions {
        faults: Faults { marker_loss: vec![[first - 1.0, first + 8.0]], ..Faults::default() },
        ..SimOptions::default()
    };
    let run = simulate(&cell, &schedule, &options, None).unwrap();
    assert!(run.metrics.localisation_failures >= 8, "{:?}", run.metrics);
    assert!(!events(&run.log, "localisation_failed").is_empty());
    let ok = run.log.detections.iter().find(|d| d.rms_px.is_some()).unwrap();
    assert!(ok.t_s >= first + 8.0 - 1e-9, "localised at {} inside the loss window", ok.t_s);
    assert!(run.log.detections.iter().filter(|d| d.t_s < first + 8.0).all(|d| d.rms_px.is_none()));
    assert!(run.metrics.completed && run.metrics.contacts == 0);
    // No arm task started before the markers were seen.
    assert!(robot_tasks(&run.log)[0].start_s >= ok.t_s);
}

#[test]
fn markers_lost_for_good_stop_the_robot_and_keep_the_partial_results() {
    let (mut cell, schedule, _) = baseline(6);
    cell.file.sim.max_time_s = 400.0;
    cell.file.replan.enabled = false;
    let options =
        SimOptions { faults: Faults { marker_loss: vec![[0.0, 1e9]], ..Faults::default() }, ..SimOptions::default() };
    let run = simulate(&cell, &schedule, &options, None).unwrap();
    assert!(!run.metrics.completed);
    assert!(robot_tasks(&run.log).is_empty(), "the arm worked without localisation");
    // The operator's tasks that did not need the robot are done and kept.
    assert!(run.log.executed.iter().any(|t| t.agent == "human"));
    assert_eq!(run.metrics.localisations, 0);
    assert!(run.metrics.localisation_failures > 100);
}

#[test]
fn a_pose_jump_holds_the_base_and_it_still_reaches_its_station() {
    let (cell, schedule, log) = baseline(6);
    let drive = events(&log, "drive_start")[0].t_s;
    let jump = PoseJump { t_s: drive + 1.5, dx_m: 0.4, dy_m: 0.0, duration_s: 4.0 };
    let options =
        SimOptions { faults: Faults { pose_jumps: vec![jump], ..Faults::default() }, ..SimOptions::default() };
    let run = simulate(&cell, &schedule, &options, None).unwrap();
    let jumps = events(&run.log, "pose_jump");
    assert!(!jumps.is_empty() && jumps[0].t_s >= jump.t_s && jumps[0].t_s < jump.t_s + 0.2, "{jumps:?}");
    assert_eq!(run.metrics.pose_jumps, jumps.len());
    // The base holds right after the jump.
    let hold = cell.file.robot.nav.pose_jump_hold_s;
    let during: Vec<_> =
        run.log.samples.iter().filter(|s| s.t_s > jumps[0].t_s + 0.3 && s.t_s < jumps[0].t_s + hold - 0.1).collect();
    assert!(!during.is_empty());
    for w in during.windows(2) {
        let d = (w[1].base[0] - w[0].base[0]).hypot(w[1].base[1] - w[0].base[1]);
        assert!(d < 0.01, "the base moved {d} m while holding");
    }
    assert!(run.metrics.completed && run.metrics.contacts == 0);
    assert!(run.metrics.min_table_clearance_m > 0.0);
}

#[test]
fn unread_base_commands_are_noticed_and_the_run_resumes() {
    let (cell, schedule, log) = baseline(6);
    let drive = events(&log, "drive_start")[0].t_s;
    let options = SimOptions {
        faults: Faults { base_commands_unread: vec![[drive, drive + 6.0]], ..Faults::default() },
        ..SimOptions::default()
    };
    let run = simulate(&cell, &schedule, &options, None).unwrap();
    let e = events(&run.log, "base_unresponsive");
    assert_eq!(e.len(), 1, "{:?}", run.log.events);
    assert!(e[0].t_s > drive + 1.5 && e[0].t_s < drive + 3.5);
    assert!(!events(&run.log, "base_responding").is_empty());
    assert!(run.metrics.completed && run.metrics.contacts == 0);
}

const TWO_ROBOT_TASKS: &str = r#"
[[task]]
id = "R1"
zone = "front_box"
robot = { duration_s = 40.0, tool = "gripper" }

[[task]]
id = "R2"
zone = "section5"
robot = { duration_s = 40.0, tool = "gripper" }

[[task]]
id = "H1"
zone = "centre"
human = { duration_s = 60.0, tool = "hand" }
"#;

#[test]
fn the_gaze_cue_takes_the_robot_task_away_from_the_zone_the_operator_looks_at() {
    let dir = std::env::temp_dir().join(format!("recell-cell-gaze-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let tasks = dir.join("tasks.toml");
    std::fs::write(&tasks, TWO_ROBOT_TASKS).unwrap();
    let text = BUNDLED_CELL.replacen("tasks = \"bundled\"", &format!("tasks = \"{}\"", tasks.display()), 1);
    let cell = Cell::from_toml_str(&text, "gaze.toml", None).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let schedule = plan(&cell);
    let inst = &cell.instance;
    let robot_kind = recell_plan::AgentKind::Robot;
    let arm: recell_kin::Robot = "fr3".parse().unwrap();
    let mut q = arm.home();
    q.remove(cell.file.robot.lock_joint - 1);
    let operator = recell_core::skeleton::OperatorCapsules::none(0.0);
    let first_task = |gaze: Option<recell_cell::cell::GazeSection>, gazed: Option<usize>| {
        let mut agent = recell_cell::RobotAgent::with_gaze(&cell, &q, gaze).unwrap();
        let mut dispatch = recell_cell::Dispatcher::new(inst, &schedule);
        let planned_first = dispatch.remaining(robot_kind)[0];
        let p = recell_cell::Perception {
            now_s: 0.0,
            base_pose: Some(cell.robot_start()),
            q: Some(&q),
            operator: &operator,
            gazed_zone: gazed,
        };
        agent.step(&p, &mut dispatch, 0.01);
        (planned_first, agent.current_task().unwrap(), agent.take_events())
    };
    let gaze = recell_cell::cell::GazeSection {
        enabled: true,
        lead_s: 10.0,
        accuracy: 1.0,
        lookahead: 2,
        avoid_radius_m: 0.5,
    };
    let (planned, _, _) = first_task(None, None);
    let planned_zone = inst.tasks[planned].zone;
    // The operator looks at the zone of the robot's planned next task: the other one goes first.
    let (_, chosen, events) = first_task(Some(gaze), Some(planned_zone));
    assert_ne!(chosen, planned);
    assert!(events.iter().any(|e| e.name() == "gaze_reorder"), "{events:?}");
    // Looking elsewhere, or no cue: the plan's order.
    let far_zone = inst.tasks[chosen].zone;
    assert_eq!(first_task(Some(gaze), Some(far_zone)).1, planned);
    assert_eq!(first_task(None, Some(planned_zone)).1, planned);
    // Within the avoid radius of both: the plan's order (no better choice).
    let wide = recell_cell::cell::GazeSection { avoid_radius_m: 5.0, ..gaze };
    assert_eq!(first_task(Some(wide), Some(planned_zone)).1, planned);
}

#[test]
fn with_the_gaze_cue_the_bolt_plan_still_completes_without_contact() {
    let cell = Cell::bundled().unwrap().with_first_tasks(20).unwrap();
    let schedule = plan(&cell);
    let gaze = recell_cell::cell::GazeSection {
        enabled: true,
        lead_s: 30.0,
        accuracy: 0.8,
        lookahead: 4,
        avoid_radius_m: 0.5,
    };
    let run = simulate(&cell, &schedule, &SimOptions { gaze: Some(gaze), ..SimOptions::default() }, None).unwrap();
    assert!(run.metrics.completed && run.metrics.contacts == 0);
    assert_eq!(run.metrics.gaze_reorders, events(&run.log, "gaze_reorder").len());
}

#[test]
fn bad_cell_files_are_rejected_with_the_field_named() {
    let bad = |from: &str, to: &str| {
        let text = BUNDLED_CELL.replacen(from, to, 1);
        assert_ne!(text, BUNDLED_CELL, "{from}");
        Cell::from_toml_str(&text, "test.toml", None).unwrap_err()
    };
    let e = bad("[robot.nav]\n", "[robot.nav]\nspeed_limit = 3.0\n").to_string();
    assert!(e.contains("test.toml") && e.contains("speed_limit"), "{e}");
    let e = bad("walk_speed_m_s = 1.0\n", "").to_string();
    assert!(e.contains("walk_speed_m_s"), "{e}");
    let e = bad("walk_speed_m_s = 1.0", "walk_speed_m_s = -1.0").to_string();
    assert!(e.contains("operator.walk_speed_m_s") && e.contains("(0, 20] m/s"), "{e}");
    let e = bad("robot_station = [0.0, 1.25, -90.0]", "robot_station = [0.0, 0.1, -90.0]").to_string();
    assert!(e.contains("zone[0].robot_station") && e.contains("on the table"), "{e}");
    let e = bad("id = \"cover\"", "id = \"lid\"").to_string();
    assert!(e.contains("zone[0].id") && e.contains("lid"), "{e}");
    let e = bad("arm = \"fr3\"", "arm = \"kr6\"").to_string();
    assert!(e.contains("robot.arm"), "{e}");
    let e = bad("interfaces = [\"127.0.0.1\"]", "interfaces = [\"localhost:7400\"]").to_string();
    assert!(e.contains("ros.interfaces[0]"), "{e}");
    let e = bad("camera_topic = \"/camera/color/image_raw\"", "camera_topic = \"camera image\"").to_string();
    assert!(e.contains("ros.camera_topic") && e.contains("camera image"), "{e}");
    let e = bad("max_image_age_s = 0.5", "max_image_age_s = 0.0").to_string();
    assert!(e.contains("ros.max_image_age_s"), "{e}");
    let e = bad("operator_done_topic = \"/cell/operator_done\"", "operator_done_topic = \"done\"").to_string();
    assert!(e.contains("ros.operator_done_topic"), "{e}");
    // No camera on the wire is a valid choice.
    let text = BUNDLED_CELL.replacen("camera_topic = \"/camera/color/image_raw\"", "camera_topic = \"\"", 1);
    assert!(Cell::from_toml_str(&text, "test.toml", None).is_ok());
    assert!(matches!(Cell::load(std::path::Path::new("/nonexistent/cell.toml")), Err(CellError::Io { .. })));
}

#[test]
#[ignore = "needs Chromium; .ci/run runs it (cargo test -- --ignored)"]
fn the_cell_report_renders_in_chromium_and_its_slider_moves_the_base() {
    let browser = recell_testkit::require_chromium();
    let (cell, schedule) = short_cell(6);
    let run = simulate(&cell, &schedule, &SimOptions::default(), None).unwrap();
    let dir = std::env::temp_dir().join(format!("recell-cell-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("report.html");
    let report = run.log.report();
    recell_io::report::write_html(&path, &report).unwrap();
    let dom = recell_testkit::dump_dom(browser, &format!("file://{}#selftest", path.display()), &dir.join("profile"));
    std::fs::remove_dir_all(&dir).ok();
    let dom = dom.expect("chromium failed");
    assert_eq!(recell_testkit::script_errors(&dom), "", "script errors in the page");
    assert!(dom.contains("data-selftest=\"pass\""), "the slider did not move the base");
    // The top view draws the operator's capsules (12 limbs), not dots.
    let drawn = dom.split("data-operator-capsules=\"").nth(1).and_then(|r| r.split('"').next()?.parse::<usize>().ok());
    assert_eq!(drawn, Some(12), "operator capsules drawn in the top view");
    assert!(dom.contains(&format!("data-frames=\"{}\"", run.log.samples.len())));
    // Gantt bars for the planned and executed tasks, the summary, the markers table.
    assert!(dom.matches("<rect").count() >= run.log.planned.len() + run.log.executed.len());
    assert!(dom.contains("executed cycle time") && dom.contains("protective stops"));
    assert!(dom.contains("target_error_mm"));
    // The table field's isolines are drawn in the top view.
    assert!(report.scene.iter().any(|p| p.label.starts_with("table field")));
}

/// Foxglove's Python `mcap` reader opens the Foxglove JSON form of the
/// cell's recording: schemas and message counts per topic.
const MCAP_CHECK: &str = r#"
import json, sys
from collections import Counter
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    counts, schemas = Counter(), {}
    for schema, channel, message in reader.iter_messages():
        counts[channel.topic] += 1
        schemas[channel.topic] = schema.name if schema else ""
        json.loads(message.data)
print(json.dumps({"counts": counts, "schemas": schemas}))
"#;

#[test]
#[ignore = "needs the Python package mcap; .ci/run runs it (cargo test -- --ignored)"]
fn an_independent_mcap_reader_opens_the_cell_recording() {
    recell_testkit::require_python_module("mcap.reader");
    let (cell, schedule) = short_cell(4);
    let path = std::env::temp_dir().join(format!("recell-cell-py-{}.mcap", std::process::id()));
    let run = simulate(&cell, &schedule, &SimOptions::default(), Some((&path, RecordingForm::FoxgloveJson))).unwrap();
    let out = std::process::Command::new("python3").arg("-c").arg(MCAP_CHECK).arg(&path).output().unwrap();
    std::fs::remove_file(&path).ok();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["schemas"]["/cell/scene"], "foxglove.SceneUpdate");
    assert_eq!(v["schemas"]["/tf"], "foxglove.FrameTransforms");
    assert_eq!(v["schemas"]["/robot/pose"], "foxglove.PoseInFrame");
    assert_eq!(v["counts"]["/cell/sample"].as_u64().unwrap() as usize, run.log.samples.len());
    assert_eq!(v["counts"]["/cell/event"].as_u64().unwrap() as usize, run.log.events.len());
    assert_eq!(v["counts"]["/cell/metrics"], 1);
    assert!(v["counts"]["/cell/scene"].as_u64().unwrap() > 0);
}

/// The ROS 2 form read by two independent readers: `mcap-ros2-support`
/// decodes every message from its `ros2msg` schema (CDR), and `rosbags`
/// opens the bag directory from its `metadata.yaml` and reads every message.
const ROS2_CHECK: &str = r#"
import json, sys
from collections import Counter
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
bag, file = sys.argv[1], sys.argv[2]
out = {"counts": Counter(), "types": {}, "frames": set(), "statuses": {}, "namespaces": set()}
with open(file, "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    assert reader.get_header().profile == "ros2", reader.get_header().profile
    for schema, channel, message, msg in reader.iter_decoded_messages():
        assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
        assert "offered_qos_profiles" in channel.metadata, channel.metadata
        out["counts"][channel.topic] += 1
        out["types"][channel.topic] = schema.name
        if channel.topic in ("/tf", "/tf_static"):
            for t in msg.transforms:
                out["frames"].add(t.header.frame_id + ">" + t.child_frame_id)
        elif channel.topic == "/diagnostics":
            for s in msg.status:
                out["statuses"][s.name] = max(out["statuses"].get(s.name, 0), s.level)
                if s.level == 2 and s.name == "recell: SSM supervisor":
                    out["stop_message"] = s.message
        elif channel.topic == "/recell/safety_markers":
            for m in msg.markers:
                out["namespaces"].add(m.ns)
        elif schema.name == "std_msgs/msg/String":
            json.loads(msg.data)
with Reader(bag) as r:
    out["rosbags_metadata_count"] = r.message_count
    out["rosbags_read"] = sum(1 for _ in r.messages())
    out["rosbags_topics"] = {c.topic: c.msgtype for c in r.connections}
out["frames"] = sorted(out["frames"])
out["namespaces"] = sorted(out["namespaces"])
print(json.dumps(out))
"#;

#[test]
#[ignore = "needs the Python packages mcap-ros2-support and rosbags; .ci/run runs it (cargo test -- --ignored)"]
fn ros2_readers_decode_every_message_of_the_cell_bag() {
    recell_testkit::require_python_module("mcap_ros2.decoder");
    recell_testkit::require_python_module("rosbags.rosbag2");
    let (cell, schedule, log) = baseline(6);
    let dir = std::env::temp_dir().join(format!("recell-cell-bag-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let bag = dir.join("cell");
    // A skeleton dropout during the robot's first task stops it: the reason goes to /diagnostics.
    let from = robot_tasks(&log)[0].start_s + 5.0;
    let options = SimOptions {
        faults: Faults { skeleton_dropouts: vec![[from, from + 3.0]], ..Faults::default() },
        ..SimOptions::default()
    };
    let run = simulate(&cell, &schedule, &options, Some((&bag, RecordingForm::Ros2))).unwrap();
    let file = bag.join("cell_0.mcap");
    let out = std::process::Command::new("python3").arg("-c").arg(ROS2_CHECK).arg(&bag).arg(&file).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let counts = v["counts"].as_object().unwrap();
    let total: u64 = counts.values().map(|c| c.as_u64().unwrap()).sum();
    // Everything the recorder wrote, decoded by one reader and read by the other.
    let ours = recell_io::recording::read_recording(&bag).unwrap();
    assert_eq!(total as usize, ours.len());
    assert_eq!(v["rosbags_read"].as_u64(), Some(total));
    assert_eq!(v["rosbags_metadata_count"].as_u64(), Some(total));
    assert_eq!(v["types"]["/tf"], "tf2_msgs/msg/TFMessage");
    assert_eq!(v["rosbags_topics"]["/diagnostics"], "diagnostic_msgs/msg/DiagnosticArray");
    assert_eq!(v["types"]["/recell/safety_markers"], "visualization_msgs/msg/MarkerArray");
    assert_eq!(counts["/cell/sample"].as_u64().unwrap() as usize, run.log.samples.len());
    assert_eq!(counts["/cell/event"].as_u64().unwrap() as usize, run.log.events.len());
    assert_eq!(counts["/tf_static"], 1);
    // The frames: the robot's chain, the fixed frames and the operator's capsules.
    let frames: Vec<&str> = v["frames"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
    for f in [
        "world>base_link",
        "base_link>arm_link0",
        "arm_link0>arm_link1",
        "arm_link6>arm_link7",
        "arm_link7>tcp",
        "base_link>marker_camera",
        "world>pack",
        "world>kinect_0",
        "world>operator_torso",
        "world>operator_forearm_left",
    ] {
        assert!(frames.contains(&f), "{f} not in {frames:?}");
    }
    let ns: Vec<&str> = v["namespaces"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
    for n in ["robot_spheres", "operator_capsules", "ssm_protective_distance", "ssm_verdict"] {
        assert!(ns.contains(&n), "{n} not in {ns:?}");
    }
    // The stop and its reason.
    let stop = run.log.events.iter().find(|e| e.name() == "protective_stop").expect("the dropout stops the robot");
    assert_eq!(v["statuses"]["recell: SSM supervisor"], 2, "{}", v["statuses"]);
    let message = v["stop_message"].as_str().unwrap_or_default();
    let reason = match &stop.kind {
        recell_cell::EventKind::ProtectiveStop { reason, .. } => reason.clone(),
        _ => unreachable!(),
    };
    assert!(message.contains(&reason), "{message} lacks {reason}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_operator_reports_progress_and_wrong_reports_are_refused() {
    use recell_cell::executive::TaskState;
    use recell_cell::{Dispatcher, HumanByReports};
    let (cell, schedule) = short_cell(6);
    let inst = &cell.instance;
    let mut dispatch = Dispatcher::new(inst, &schedule);
    let mut human = HumanByReports::new();
    assert!(human.report_done(inst, &mut dispatch, "D1", 0.0).unwrap_err().to_string().contains("no operator task"));
    let first = human.advance(&mut dispatch, 1.0).expect("the operator's first task may start at once");
    assert_eq!(Some(first), human.running());
    assert_eq!(first, schedule_first_human(&cell, &schedule));
    // One task at a time, and it does not end by itself.
    assert_eq!(human.advance(&mut dispatch, 500.0), None);
    assert!(matches!(dispatch.states[first], TaskState::Running { agent: AgentKind::Human, .. }));
    let other = inst.tasks.iter().position(|t| t.id != inst.tasks[first].id).unwrap();
    let e = human.report_done(inst, &mut dispatch, &inst.tasks[other].id, 2.0).unwrap_err();
    assert!(e.to_string().contains("not the operator's current task"), "{e}");
    assert!(human.report_done(inst, &mut dispatch, "D99", 2.0).unwrap_err().to_string().contains("not a task"));
    let id = inst.tasks[first].id.clone();
    assert_eq!(human.report_done(inst, &mut dispatch, &format!(" {id}\n"), 3.0), Ok(first));
    assert!(matches!(dispatch.states[first], TaskState::Done { end_s, .. } if end_s == 3.0));
    assert_eq!(human.running(), None);
    // The next one starts when it may: at once, or once the robot has done its part.
    let next = dispatch.remaining(AgentKind::Human)[0];
    let may = dispatch.ready(next, AgentKind::Human);
    assert_eq!(human.advance(&mut dispatch, 4.0), may.then_some(next));
}

/// The first human task of the plan.
fn schedule_first_human(cell: &Cell, schedule: &Schedule) -> usize {
    let a = cell.instance.agents.iter().position(|a| a.kind == recell_plan::AgentKind::Human).unwrap();
    schedule.agents[a].tasks[0].task
}

/// Checks precedence and zone exclusion on the executed tasks of a run.
fn assert_precedence_and_zones(cell: &Cell, log: &CellLog) {
    let inst = &cell.instance;
    let by_id: HashMap<&str, &TaskRecord> = log.executed.iter().map(|t| (t.task.as_str(), t)).collect();
    for task in &inst.tasks {
        let Some(done) = by_id.get(task.id.as_str()) else { continue };
        for p in &task.predecessors {
            let pred = by_id[inst.tasks[*p].id.as_str()];
            assert!(done.start_s >= pred.end_s - 1e-9, "{} started before {} ended", task.id, inst.tasks[*p].id);
        }
    }
    for r in robot_tasks(log) {
        for h in log.executed.iter().filter(|t| t.agent == "human" && t.zone == r.zone) {
            assert!(h.end_s <= r.start_s + 1e-9 || r.end_s <= h.start_s + 1e-9, "{} and {} overlap", r.task, h.task);
        }
    }
}

#[test]
fn markers_lost_for_good_hand_the_robot_task_to_the_operator() {
    let (mut cell, schedule, _) = baseline(6);
    cell.file.sim.max_time_s = 900.0;
    cell.file.replan.localisation_attempts = 5;
    let options =
        SimOptions { faults: Faults { marker_loss: vec![[0.0, 1e9]], ..Faults::default() }, ..SimOptions::default() };
    let run = simulate(&cell, &schedule, &options, None).unwrap();
    assert!(robot_tasks(&run.log).is_empty(), "the arm worked without localisation");
    let requested: Vec<_> = events(&run.log, "replan_requested");
    assert!(
        requested.iter().any(|e| matches!(
            &e.kind,
            EventKind::ReplanRequested { cause: recell_cell::types::ReplanCause::LocalisationLost { .. }, .. }
        )),
        "{requested:?}"
    );
    assert!(run.metrics.replans >= 1, "{:?}", run.metrics);
    // Every robot task the operator can do went to the operator and was done.
    let inst = &cell.instance;
    let planned_robot: Vec<&str> =
        run.log.planned.iter().filter(|t| t.agent == "robot").map(|t| t.task.as_str()).collect();
    for id in planned_robot {
        let k = inst.task_index(id).unwrap();
        if inst.tasks[k].mode(recell_plan::AgentKind::Human).is_some() {
            assert!(run.log.executed.iter().any(|t| t.task == id && t.agent == "human"), "{id} not handed over");
        }
    }
    assert_precedence_and_zones(&cell, &run.log);
}

#[test]
fn an_operator_30_percent_slower_is_replanned_and_the_cycle_is_shorter() {
    let cell = Cell::bundled().unwrap();
    let schedule = plan(&cell);
    let options = SimOptions { operator_work_scale: 1.3, keep_samples: false, ..SimOptions::default() };
    let mut fixed = cell.clone();
    fixed.file.replan.enabled = false;
    let without = simulate(&fixed, &schedule, &options, None).unwrap();
    let with = simulate(&cell, &schedule, &options, None).unwrap();
    assert!(without.metrics.completed && with.metrics.completed);
    assert_eq!(without.metrics.replans, 0);
    assert!(with.metrics.replans >= 1, "{:?}", with.metrics);
    // The re-plan is recorded with its old and new cycle estimates, and the
    // new one is the shorter.
    let replans: Vec<_> = events(&with.log, "replanned");
    assert!(replans.iter().any(|e| matches!(
        e.kind,
        EventKind::Replanned { old_estimate_s, new_estimate_s, reassigned } if new_estimate_s < old_estimate_s && reassigned > 0
    )), "{replans:?}");
    let pace = events(&with.log, "replan_requested");
    assert!(pace.iter().any(|e| matches!(
        e.kind,
        EventKind::ReplanRequested { cause: recell_cell::types::ReplanCause::OperatorPace { ratio }, .. } if (ratio - 1.3).abs() < 0.02
    )), "{pace:?}");
    println!(
        "operator x1.3: cycle {:.0} s without re-planning, {:.0} s with ({} re-plans); planned {:.0} s",
        without.metrics.executed_makespan_s,
        with.metrics.executed_makespan_s,
        with.metrics.replans,
        schedule.makespan_s
    );
    assert!(
        with.metrics.executed_makespan_s < without.metrics.executed_makespan_s,
        "with {} vs without {}",
        with.metrics.executed_makespan_s,
        without.metrics.executed_makespan_s
    );
    assert_eq!(with.metrics.contacts, 0);
    assert_precedence_and_zones(&cell, &with.log);
    assert_precedence_and_zones(&cell, &without.log);
}

#[test]
fn a_recording_cut_short_is_read_up_to_its_last_whole_record_and_the_report_says_so() {
    let (cell, schedule) = short_cell(4);
    let dir = std::env::temp_dir().join(format!("recell-cell-cut-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let run = simulate(&cell, &schedule, &SimOptions::default(), Some((&path, RecordingForm::Ros2))).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let back = CellLog::from_recording(&cut).unwrap();
    let why = back.truncated.clone().expect("the cut is reported");
    assert!(!why.is_empty());
    // What was read is a prefix of the run: the events it has are the run's first ones.
    assert!(!back.events.is_empty() && back.events.len() < run.log.events.len());
    assert_eq!(back.events[..], run.log.events[..back.events.len()]);
    assert!(back.metrics.is_none(), "the metrics come last and were cut off");
    let report = back.report();
    assert!(report.summary.iter().any(|(k, v)| k == "recording" && v.contains("cut short")), "{:?}", report.summary);
    // A whole recording reports no cut.
    assert!(CellLog::from_recording(&path).unwrap().truncated.is_none());
    std::fs::remove_dir_all(&dir).ok();
}

/// The campaign's sample that found it: while driving, the base carried the
/// arm (which reaches beyond its footprint) into the operator working at the
/// next zone, with no protective stop. The base's supervisor now watches the
/// whole robot and slows or stops the base while the arm closes on the
/// operator: the cycle completes with no contact at all.
#[test]
fn the_base_supervisor_watches_the_arm_it_carries() {
    let m = run_case(&Cell::bundled().unwrap(), "campaign_drive_contact.json").metrics;
    assert!(m.completed, "{m:?}");
    assert_eq!((m.contacts, m.contacts_robot_approaching), (0, 0), "{m:?}");
}

/// Runs a campaign case file from `tests/data` on `cell`.
fn run_case(cell: &Cell, file: &str) -> CellRun {
    let path = format!("{}/tests/data/{file}", env!("CARGO_MANIFEST_DIR"));
    let case: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let options: SimOptions = serde_json::from_value(case["options"].clone()).unwrap();
    simulate(cell, &plan(cell), &options, None).unwrap()
}

/// Two of the campaign's samples, each with a contact the robot moved into
/// while the supervisor watched the measured operator speed and let the arm
/// retreat inside the protective distance: in 856 the operator stood still
/// 0.15 m from the working arm (measured speed 0, so a protective distance
/// of 4 cm) and then walked out through it; in 240 the arm's retreat, chosen
/// from the skeleton of 60 ms before, closed on an operator already walking
/// through. The bundled cell's supervisor takes ISO 13855's speeds and stops
/// every motion inside the protective distance: neither contact is the
/// robot's doing any more, and both cycles still complete.
#[test]
fn the_cell_supervisor_assumes_the_operator_can_move_and_stops_inside_the_protective_distance() {
    let strict = Cell::bundled().unwrap();
    let supervisor = &strict.file.safety.supervisor;
    assert!(supervisor.stop_inside_protective);
    assert_eq!(supervisor.ssm.human_speed, recell_arm::HumanSpeedModel::ISO_13855);
    let mut lenient = strict.clone();
    lenient.file.safety.supervisor.stop_inside_protective = false;
    lenient.file.safety.supervisor.ssm.human_speed = recell_arm::HumanSpeedModel::Measured { min_m_s: 0.0 };
    for file in ["campaign_walk_out_contact.json", "campaign_retreat_contact.json"] {
        let before = run_case(&lenient, file).metrics;
        assert!(before.contacts_robot_approaching > 0, "{file}: {before:?}");
        let now = run_case(&strict, file).metrics;
        assert!(now.completed, "{file}: {now:?}");
        assert!(now.contacts > 0, "{file}: the operator still walks into the standing arm");
        assert_eq!(now.contacts_robot_approaching, 0, "{file}: {now:?}");
        assert!(now.protective_stops > 0);
    }
}

/// Two of the campaign's cycles that never completed. In sample 281 the
/// base stood a few centimetres off zone 6's station after a pose jump, and
/// the lift after D30 ended beyond the arm's reach: the lift waited for its
/// end for ever. Now it ends 5 s after its time where the arm got to. In
/// sample 960 a re-plan gave the robot D27 while it stood committed to D29,
/// which waits for D28 (the operator's), which waits for D27: the robot
/// kept D29 first and both agents waited. A committed task's pending
/// predecessors now stay with the other agent.
#[test]
fn the_campaigns_hung_cycles_complete() {
    let cell = Cell::bundled().unwrap();
    let lift = run_case(&cell, "campaign_lift_beyond_reach.json");
    assert!(lift.metrics.completed, "{:?}", lift.metrics);
    let cut = events(&lift.log, "lift_cut_short");
    assert!(!cut.is_empty());
    assert!(
        cut.iter().all(|e| matches!(e.kind, EventKind::LiftCutShort { short_m } if short_m > 0.01 && short_m < 0.05))
    );
    let replanned = run_case(&cell, "campaign_replan_deadlock.json");
    assert!(replanned.metrics.completed, "{:?}", replanned.metrics);
    assert!(events(&replanned.log, "replanned").len() >= 3);
    assert_eq!(replanned.metrics.tasks_done, replanned.metrics.tasks_total);
}

/// The campaign's one cycle of 10,000 that did not complete (sample 9470).
/// The robot ran out of tasks at 1,925 s and stood done; at 1,972 s the
/// operator's pace asked for a re-plan, which gave the robot D13 and D38,
/// and a robot that was done never chose again: the operator waited for
/// D38 for ever. A robot that is done now takes up the work a re-plan gives
/// it.
#[test]
fn a_robot_that_is_done_takes_up_work_a_replan_gives_it() {
    let run = run_case(&Cell::bundled().unwrap(), "campaign_work_after_done.json");
    assert!(run.metrics.completed, "{:?}", run.metrics);
    assert_eq!(run.metrics.tasks_done, run.metrics.tasks_total);
    let done = events(&run.log, "robot_done");
    assert!(done.len() >= 2, "done, then given work, then done again: {done:?}");
    let first_done_s = done[0].t_s;
    let handed = events(&run.log, "replanned")
        .into_iter()
        .any(|e| e.t_s > first_done_s && matches!(e.kind, EventKind::Replanned { reassigned, .. } if reassigned > 0));
    assert!(handed, "a re-plan reassigned tasks after the robot was done");
    let later_robot_tasks = events(&run.log, "task_start")
        .into_iter()
        .filter(|e| e.t_s > first_done_s && matches!(e.kind, EventKind::TaskStart { agent: AgentKind::Robot }))
        .count();
    assert!(later_robot_tasks >= 1, "the robot worked after it was first done");
}

/// A target the arm cannot reach from its station (here 1.5 m above the
/// bolt) made the approach wait for ever. The approach is abandoned 5 s
/// after its time, the arm returns home with the task not done, the robot
/// localises and tries again, and after the second attempt a re-plan gives
/// the task to the operator: the cycle completes.
#[test]
fn a_target_out_of_reach_is_abandoned_and_goes_to_the_operator() {
    let (mut cell, schedule, log) = baseline(6);
    let first = robot_tasks(&log)[0].task.clone();
    let inst = &cell.instance;
    let k = inst.task_index(&first).unwrap();
    assert!(inst.tasks[k].mode(AgentKind::Human).is_some(), "the operator can do {first}");
    let zone = inst.tasks[k].zone;
    let target = cell.zones[zone].robot_target_in_pack.unwrap();
    cell.zones[zone].robot_target_in_pack = Some(target + nalgebra::Vector3::new(0.0, 0.0, 1.5));
    cell.file.sim.max_time_s = 1500.0;
    // Without the stall time the approach waits to the end of the run.
    let mut waiting = cell.clone();
    waiting.file.robot.task.approach_stall_s = 1e5;
    let before = simulate(&waiting, &schedule, &SimOptions::default(), None).unwrap();
    assert!(!before.metrics.completed, "{:?}", before.metrics);
    assert!(events(&before.log, "approach_abandoned").is_empty());
    let run = simulate(&cell, &schedule, &SimOptions::default(), None).unwrap();
    assert!(run.metrics.completed, "{:?}", run.metrics);
    let abandoned: Vec<_> =
        events(&run.log, "approach_abandoned").into_iter().filter(|e| e.task == Some(first.clone())).collect();
    assert_eq!(abandoned.len(), 2, "{abandoned:?}");
    assert!(abandoned.iter().all(|e| matches!(e.kind, EventKind::ApproachAbandoned { short_m, .. } if short_m > 0.3)));
    let requested = events(&run.log, "replan_requested");
    assert!(
        requested.iter().any(|e| matches!(
            &e.kind,
            EventKind::ReplanRequested { cause: recell_cell::types::ReplanCause::OutOfReach { attempts: 2 }, .. }
        )),
        "{requested:?}"
    );
    assert!(run.log.executed.iter().any(|t| t.task == first && t.agent == "human"), "{first} went to the operator");
    assert!(!run.log.executed.iter().any(|t| t.task == first && t.agent == "robot"));
}
