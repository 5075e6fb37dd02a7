//! The whole cell in simulation, in process: the plan from the planner, the
//! [`CellRuntime`] on the robot, and the [`SimWorld`] around it (the
//! simulated operator doing the human tasks of the same plan, Kinect
//! skeleton streams and the SLAM pose through their sensor models, the
//! synthetic marker camera, and the faults of [`Faults`]). Metrics are taken
//! against the world's truth; the robot only sees its sensors.

use std::path::Path;

use nalgebra::{Point2, Point3};
use recell_io::report::Polyline;
use recell_plan::{OptimizeOptions, Schedule, optimize};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::cell::{Cell, GazeSection};
use crate::error::RunError;
use crate::log::{CellRecorder, RecordingForm, TaskRecord};
use crate::replan::PlanReply;
use crate::runtime::{CellOutput, CellRun, CellRuntime, OperatorInterface, RuntimeOptions};
use crate::sim_world::SimWorld;

/// A time window, s.
pub type Window = [f64; 2];

/// A jump of the base pose estimate (a SLAM relocalisation error).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseJump {
    /// From when, s.
    pub t_s: f64,
    /// Offset of the estimate in x, m.
    pub dx_m: f64,
    /// Offset of the estimate in y, m.
    pub dy_m: f64,
    /// How long the offset lasts, s (the estimate then recovers).
    pub duration_s: f64,
}

/// Faults injected into a simulated run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Faults {
    /// No skeleton frames reach the robot in these windows.
    pub skeleton_dropouts: Vec<Window>,
    /// Extra latency of every skeleton stream, s.
    pub skeleton_extra_latency_s: f64,
    /// The marker camera sees no markers (occluded) in these windows.
    pub marker_loss: Vec<Window>,
    /// Jumps of the base pose estimate.
    pub pose_jumps: Vec<PoseJump>,
    /// Nobody reads the base's velocity commands in these windows (the base stands).
    pub base_commands_unread: Vec<Window>,
}

/// The operator leaves what they do, walks into the robot's zone (next to
/// the base), stays, and goes back to their work (a behaviour of the
/// simulated world; the robot only sees it through the Kinects).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrusion {
    /// When the operator sets off, s.
    pub at_s: f64,
    /// How long they stay by the robot, s.
    pub duration_s: f64,
}

/// The operator suddenly reaches towards the arm's tool (where it is when
/// the reach starts), as far as their arm goes, and withdraws.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuddenReach {
    /// When the reach starts, s.
    pub at_s: f64,
    /// Time to extend (and to withdraw), s.
    pub extend_s: f64,
    /// Time held extended, s.
    pub hold_s: f64,
}

/// The operator's behaviours beyond the plan, injected into a simulated run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Behaviours {
    /// Walks into the robot's zone, in time order.
    pub intrusions: Vec<Intrusion>,
    /// Sudden reaches towards the arm, in time order.
    pub sudden_reaches: Vec<SuddenReach>,
}

/// Whether `t` falls in one of the windows.
pub(crate) fn inside(windows: &[Window], t: f64) -> bool {
    windows.iter().any(|w| t >= w[0] && t < w[1])
}

/// Options of one simulated run.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimOptions {
    /// Seed of noise, dropouts and gaze misreadings (default: the cell's).
    pub seed: Option<u64>,
    /// Faults.
    pub faults: Faults,
    /// The operator's behaviours beyond the plan.
    pub behaviours: Behaviours,
    /// The gaze cue, replacing the cell's (None: the cell's).
    pub gaze: Option<GazeSection>,
    /// The operator's work takes this factor of the planned durations.
    pub operator_work_scale: f64,
    /// The operator's walking speed factor.
    pub operator_speed_scale: f64,
    /// Skeleton noise replacing the cell's, m.
    pub skeleton_noise_m: Option<f64>,
    /// Keep the samples (off in sweeps).
    pub keep_samples: bool,
    /// Keep every tick's inputs and outputs ([`CellRun::trace`]), for an
    /// offline replay.
    pub keep_inputs: bool,
    /// Also measure the smallest separation while the robot approached
    /// ([`crate::runtime::RuntimeOptions::approach_metric`]); written only
    /// when on.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub approach_metric: bool,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            seed: None,
            faults: Faults::default(),
            behaviours: Behaviours::default(),
            gaze: None,
            operator_work_scale: 1.0,
            operator_speed_scale: 1.0,
            skeleton_noise_m: None,
            keep_samples: true,
            keep_inputs: false,
            approach_metric: false,
        }
    }
}

/// The planner's schedule for the cell.
pub fn plan(cell: &Cell) -> Schedule {
    let p = &cell.file.plan;
    let options = OptimizeOptions {
        seed: p.seed,
        chains: p.chains,
        initial_runs: 500,
        iterations: p.iterations,
        // A budget, not a time limit: the same plan on every machine and
        // in every process of a distributed run.
        time_limit: None,
    };
    optimize(&cell.instance, &options).best
}

/// The planned tasks as records.
pub fn planned_records(cell: &Cell, schedule: &Schedule) -> Vec<TaskRecord> {
    let inst = &cell.instance;
    let mut out = Vec::new();
    for (a, agent) in inst.agents.iter().enumerate() {
        for t in &schedule.agents[a].tasks {
            out.push(TaskRecord {
                task: inst.tasks[t.task].id.clone(),
                agent: agent.kind.name().into(),
                zone: inst.zones[inst.tasks[t.task].zone].id.clone(),
                start_s: t.start_s,
                end_s: t.end_s,
            });
        }
    }
    out
}

/// The static top view: table, pack, field isolines, stations, spots.
pub fn static_scene(cell: &Cell) -> Vec<Polyline> {
    let w = &cell.file.workbench;
    let rect = |c: [f64; 2], s: [f64; 2]| {
        vec![
            [c[0] - s[0] / 2.0, c[1] - s[1] / 2.0],
            [c[0] + s[0] / 2.0, c[1] - s[1] / 2.0],
            [c[0] + s[0] / 2.0, c[1] + s[1] / 2.0],
            [c[0] - s[0] / 2.0, c[1] + s[1] / 2.0],
        ]
    };
    let mut out = vec![Polyline {
        label: "table".into(),
        points: rect(w.center_m, w.size_m),
        color: "#444".into(),
        closed: true,
    }];
    let o = cell.world_from_pack() * Point3::origin();
    out.push(Polyline {
        label: "pack".into(),
        points: vec![[o.x, o.y], [o.x + 1.6, o.y], [o.x + 1.6, o.y + 1.0], [o.x, o.y + 1.0]],
        color: "#888".into(),
        closed: true,
    });
    // Isolines of the table field (eq. 5.20) at 0.1, 0.5 and 0.9 of K_t.
    let table = recell_nav::TableField {
        center: Point2::new(w.center_m[0], w.center_m[1]),
        heading_rad: 0.0,
        half_size: nalgebra::Vector2::new(w.field_size_m[0] / 2.0, w.field_size_m[1] / 2.0),
        k: w.field_k,
        gamma: w.field_gamma,
    };
    let (hx, hy) = (w.field_size_m[0] / 2.0 + 0.6, w.field_size_m[1] / 2.0 + 0.6);
    let grid = recell_io::contour::Grid::sample(
        (w.center_m[0] - hx, w.center_m[0] + hx),
        (w.center_m[1] - hy, w.center_m[1] + hy),
        90,
        70,
        |x, y| table.eval(&Point2::new(x, y)).value,
    );
    for level in [0.1, 0.5, 0.9] {
        for seg in grid.isolines(level * w.field_k) {
            out.push(Polyline {
                label: format!("table field {level}"),
                points: vec![[seg[0].0, seg[0].1], [seg[1].0, seg[1].1]],
                color: "#e69f00".into(),
                closed: false,
            });
        }
    }
    let cross = |p: Point2<f64>, label: String, color: &str| Polyline {
        label,
        points: vec![[p.x - 0.05, p.y], [p.x + 0.05, p.y], [p.x, p.y], [p.x, p.y + 0.05], [p.x, p.y - 0.05]],
        color: color.into(),
        closed: false,
    };
    for z in &cell.zones {
        if let Some(s) = z.robot_station {
            out.push(cross(s.position, format!("station {}", z.id), "#0072b2"));
        }
        if let Some(s) = z.operator_spot {
            out.push(cross(s, format!("spot {}", z.id), "#cc79a7"));
        }
    }
    if let Some(b) = cell.file.operator.tool_board {
        out.push(Polyline {
            label: "tool board".into(),
            points: rect(b, [0.3, 0.1]),
            color: "#cc79a7".into(),
            closed: true,
        });
    }
    out
}

/// Runs the cell with `schedule` (from [`plan`]) in process: the world and
/// the runtime tick by tick, a plan the runtime asks for solved at once and
/// handed back on the next tick. Writes the recording to `recording` (path
/// and form) when given. The run ends when every task is done or at the cell's
/// `sim.max_time_s`.
pub fn simulate(
    cell: &Cell,
    schedule: &Schedule,
    options: &SimOptions,
    recording: Option<(&Path, RecordingForm)>,
) -> Result<CellRun, RunError> {
    simulate_observed(cell, schedule, options, recording, &mut |_, _| {})
}

/// [`simulate`], with `observer` called after every tick with the runtime
/// and the tick's commands (for a live view or a console; it runs outside
/// the runtime, on the simulation's thread).
pub fn simulate_observed(
    cell: &Cell,
    schedule: &Schedule,
    options: &SimOptions,
    recording: Option<(&Path, RecordingForm)>,
    observer: &mut dyn FnMut(&mut CellRuntime, &CellOutput),
) -> Result<CellRun, RunError> {
    let mut runtime = CellRuntime::new(cell, schedule, runtime_options(cell, options))?;
    if let Some((path, form)) = recording {
        let log = runtime.log();
        let tf_static = crate::ros_outputs::tf_static(cell, 0.0);
        runtime.record_to(CellRecorder::create(path, form, &log.settings, &log.scene, &log.planned, &tf_static)?);
    }
    let mut world = SimWorld::new(cell, options)?;
    let max_ticks = (cell.file.sim.max_time_s / world.dt_s()).ceil() as u64;
    let mut reply: Option<PlanReply> = None;
    let mut outputs = Vec::new();
    for _ in 0..=max_ticks {
        world.sense();
        let out = runtime.tick(&world.input(reply.as_ref()));
        observer(&mut runtime, &out);
        if options.keep_inputs {
            outputs.push(out);
        }
        reply = if out.plan_request { runtime.plan_request().map(|r| r.solve()) } else { None };
        world.apply(&out)?;
        if out.done && world.operator_done() {
            break;
        }
    }
    let inputs = runtime.inputs().map(<[_]>::to_vec);
    let mut run = runtime.finish()?;
    run.trace = inputs.map(|i| (i, outputs));
    Ok(run)
}

/// The runtime's options for a simulated run: the cell's Kinects, an
/// operator who reports starts and ends, the run's gaze cue and settings.
pub fn runtime_options(cell: &Cell, options: &SimOptions) -> RuntimeOptions {
    let mut o = RuntimeOptions::for_cell(cell, OperatorInterface::StartAndDoneReports);
    o.gaze = options.gaze;
    o.keep_samples = options.keep_samples;
    // Nothing reads a sweep's per-tick view but its metrics.
    o.metrics_only = !options.keep_samples;
    o.keep_inputs = options.keep_inputs;
    o.approach_metric = options.approach_metric;
    let seed = options.seed.unwrap_or(cell.file.sim.seed);
    o.settings = json!({ "cell": cell.file, "source": cell.source, "options": options, "seed": seed });
    o
}
