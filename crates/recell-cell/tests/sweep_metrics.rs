//! Sweep mode measures the separation exactly only when it can change a
//! metric (`RuntimeOptions::metrics_only`): its metrics and events must be
//! bit for bit those of measuring it every tick, on ordinary runs and on
//! runs with contacts and near misses.

mod common;

use recell_cell::cell::Cell;
use recell_cell::run::{Intrusion, SimOptions, SuddenReach, plan, runtime_options};
use recell_cell::runtime::CellRun;
use recell_plan::Schedule;

/// `recell_cell::simulate`'s loop, with the separation measured lazily or every tick.
fn run(cell: &Cell, schedule: &Schedule, options: &SimOptions, metrics_only: bool) -> CellRun {
    let mut runtime_options = runtime_options(cell, options);
    assert!(runtime_options.metrics_only, "a sweep run measures lazily by default");
    runtime_options.metrics_only = metrics_only;
    common::run_cell(cell, schedule, options, runtime_options, &mut |_| {})
}

fn assert_same(cell: &Cell, schedule: &Schedule, options: &SimOptions) -> CellRun {
    let lazy = run(cell, schedule, options, true);
    let every_tick = run(cell, schedule, options, false);
    let (a, b) = (&lazy.metrics, &every_tick.metrics);
    assert_eq!(a.min_separation_m.to_bits(), b.min_separation_m.to_bits(), "{a:?}\n{b:?}");
    assert_eq!((a.contacts, a.near_misses), (b.contacts, b.near_misses));
    // Every figure (Debug prints each float exactly) and every event, in order.
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
    assert_eq!(format!("{:?}", lazy.log.events), format!("{:?}", every_tick.log.events));
    lazy
}

#[test]
fn lazy_separation_gives_the_metrics_of_every_tick_on_several_seeds() {
    let cell = Cell::bundled().unwrap().with_first_tasks(6).unwrap();
    let schedule = plan(&cell);
    for seed in [1, 7, 2026] {
        let options = SimOptions { seed: Some(seed), keep_samples: false, ..SimOptions::default() };
        let run = assert_same(&cell, &schedule, &options);
        assert!(run.metrics.completed, "seed {seed}");
        assert!(run.metrics.min_separation_m.is_finite(), "seed {seed}");
    }
}

#[test]
fn lazy_separation_gives_the_metrics_of_every_tick_with_contacts_and_near_misses() {
    let cell = Cell::bundled().unwrap().with_first_tasks(6).unwrap();
    let schedule = plan(&cell);
    let mut options = SimOptions { seed: Some(4), keep_samples: false, ..SimOptions::default() };
    // The operator walks up to the robot and reaches for its tool, again and again.
    options.behaviours.intrusions =
        (0..6).map(|k| Intrusion { at_s: 40.0 + 60.0 * k as f64, duration_s: 8.0 }).collect();
    options.behaviours.sudden_reaches =
        (0..40).map(|k| SuddenReach { at_s: 20.0 + 9.0 * k as f64, extend_s: 0.3, hold_s: 1.0 }).collect();
    let run = assert_same(&cell, &schedule, &options);
    let m = &run.metrics;
    assert!(m.contacts > 0 && m.near_misses > 0, "{m:?}");
    // Every contact is the operator walking or reaching into a robot that
    // stands or retreats: the supervisors stopped it first.
    assert_eq!(m.contacts_robot_approaching, 0, "{:?}", run.log.events);
}
