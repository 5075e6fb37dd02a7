//! The smallest separation while the robot approached
//! (`RuntimeOptions::approach_metric`): the same whether the separation is
//! measured lazily or every tick, equal to a brute-force recomputation from
//! every tick's robot and operator, and, when off, absent from the metrics
//! and the sweep's rows, with every other figure unchanged.

mod common;

use recell_arm::distances::operator_distance;
use recell_cell::cell::Cell;
use recell_cell::executive::base_operator_distance;
use recell_cell::run::{Intrusion, SimOptions, SuddenReach, plan, runtime_options};
use recell_cell::runtime::{CellRun, CellRuntime};
use recell_cell::sweep::{CellSweep, SweepRanges, SweepSample, run_draw_with};
use recell_core::shapes::Sphere;
use recell_nav::Pose2;
use recell_plan::Schedule;

/// The robot as one tick measured it: spheres, base pose, time.
type Robot = (Vec<Sphere>, Pose2, f64);

/// `recell_cell::simulate`'s loop with the separation measured lazily or
/// every tick; `observe` sees the runtime after every tick.
fn run(
    cell: &Cell,
    schedule: &Schedule,
    options: &SimOptions,
    metrics_only: bool,
    observe: &mut dyn FnMut(&CellRuntime),
) -> CellRun {
    let mut runtime_options = runtime_options(cell, options);
    assert_eq!(runtime_options.approach_metric, options.approach_metric);
    runtime_options.metrics_only = metrics_only;
    common::run_cell(cell, schedule, options, runtime_options, observe)
}

/// A short cell run in which the operator walks up to the robot and
/// reaches for its tool again and again.
fn busy_options(approach_metric: bool) -> SimOptions {
    let mut options = SimOptions { seed: Some(4), keep_samples: false, approach_metric, ..SimOptions::default() };
    options.behaviours.intrusions =
        (0..6).map(|k| Intrusion { at_s: 40.0 + 60.0 * k as f64, duration_s: 8.0 }).collect();
    options.behaviours.sudden_reaches =
        (0..40).map(|k| SuddenReach { at_s: 20.0 + 9.0 * k as f64, extend_s: 0.3, hold_s: 1.0 }).collect();
    options
}

#[test]
fn the_approach_metric_is_exact_with_lazy_separation_and_equals_a_brute_force_recomputation() {
    let cell = Cell::bundled().unwrap().with_first_tasks(6).unwrap();
    let schedule = plan(&cell);
    let tolerance = cell.file.safety.supervisor.approach_tolerance_m_s;
    let radius = recell_sim::base::BaseModel::by_name(&cell.file.robot.base).unwrap().radius_m;

    let on = busy_options(true);
    let lazy = run(&cell, &schedule, &on, true, &mut |_| {});
    let every_tick = run(&cell, &schedule, &on, false, &mut |_| {});
    let (a, b) = (&lazy.metrics, &every_tick.metrics);
    let approaching = a.min_separation_robot_approaching_m.expect("measured when asked for");
    assert_eq!(approaching.to_bits(), b.min_separation_robot_approaching_m.unwrap().to_bits(), "{a:?}\n{b:?}");
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    assert_eq!(format!("{:?}", lazy.log.events), format!("{:?}", every_tick.log.events));

    // Brute force, on the run without the metric (every tick measured): the
    // separation of the robot as it was a tick ago from the operator as
    // they are now, minus this tick's, over the time between; the smallest
    // separation over the ticks where that exceeds the tolerance.
    let mut previous: Option<Robot> = None;
    let mut brute = f64::INFINITY;
    let mut approaching_ticks = 0;
    let off = busy_options(false);
    let plain = run(&cell, &schedule, &off, false, &mut |rt| {
        let state = rt.state();
        let Some(pose) = state.base_pose else { return };
        if let Some((spheres, was, t0)) = &previous
            && state.t_s > *t0
        {
            let before = operator_distance(spheres, state.operator)
                .unwrap_or(f64::INFINITY)
                .min(base_operator_distance(was, radius, state.operator));
            if (before - state.separation_m) / (state.t_s - t0) > tolerance {
                approaching_ticks += 1;
                brute = brute.min(state.separation_m);
            }
        }
        previous = Some((state.spheres.to_vec(), pose, state.t_s));
    });
    assert!(approaching_ticks > 100, "the robot approached in {approaching_ticks} ticks");
    assert_eq!(approaching.to_bits(), brute.to_bits(), "metric {approaching} m, brute force {brute} m");
    assert!(approaching.is_finite() && approaching >= a.min_separation_m, "{a:?}");

    // Off, the metric is absent and every other figure and event is the same.
    let m = &plain.metrics;
    assert_eq!(m.min_separation_robot_approaching_m, None);
    let mut cleared = a.clone();
    cleared.min_separation_robot_approaching_m = None;
    assert_eq!(format!("{cleared:?}"), format!("{m:?}"));
    assert_eq!(format!("{:?}", plain.log.events), format!("{:?}", lazy.log.events));
    let text = serde_json::to_string(m).unwrap();
    assert!(!text.contains("robot_approaching_m"), "{text}");
    let read: recell_cell::CellMetrics = serde_json::from_str(&serde_json::to_string(a).unwrap()).unwrap();
    assert_eq!(read.min_separation_robot_approaching_m.map(f64::to_bits), Some(approaching.to_bits()));
}

#[test]
fn a_sweep_row_carries_the_metric_only_when_measured_and_old_rows_still_read() {
    let cell = Cell::bundled().unwrap().with_first_tasks(6).unwrap();
    let schedule = plan(&cell);
    let mut ranges = SweepRanges::default();
    ranges.campaign.insert("intrude_at_s".into(), [20.0, 200.0]);
    ranges.campaign.insert("intrude_s".into(), [5.0, 10.0]);
    let sweep = CellSweep { ranges, draws: 1, seed: 3, gaze: None };
    let draw = sweep.draw(0);
    let off = run_draw_with(&cell, &schedule, &draw, None, false).unwrap();
    let on = run_draw_with(&cell, &schedule, &draw, None, true).unwrap();
    assert_eq!(off, sweep.run(&cell, &schedule, 0).unwrap(), "the sweep's own run is the one without the metric");
    assert_eq!(off.min_separation_robot_approaching_m, None);
    let approaching = on.min_separation_robot_approaching_m.unwrap();
    assert!(approaching.is_finite() && approaching >= on.min_separation_m, "{on:?}");
    // The rest of the row is the same.
    assert_eq!(SweepSample { min_separation_robot_approaching_m: None, ..on.clone() }, off);
    // Off, the row's text has no such field, and a row without it (an old
    // result file's) reads back as not measured; on, it round-trips.
    let text = serde_json::to_string(&off).unwrap();
    assert!(!text.contains("min_separation_robot_approaching_m"), "{text}");
    assert_eq!(serde_json::from_str::<SweepSample>(&text).unwrap(), off);
    let on_text = serde_json::to_string(&on).unwrap();
    assert_eq!(serde_json::from_str::<SweepSample>(&on_text).unwrap(), on);
    // A run in which the robot never approached reads back as infinite.
    let never = SweepSample { min_separation_robot_approaching_m: Some(f64::INFINITY), ..off };
    let never_text = serde_json::to_string(&never).unwrap();
    assert!(never_text.contains(r#""min_separation_robot_approaching_m":"inf""#), "{never_text}");
    assert_eq!(serde_json::from_str::<SweepSample>(&never_text).unwrap(), never);
}
