//! The cell runtime on its own: a run's inputs fed back reproduce its
//! commands bit for bit, and the staleness rules hold whoever drives it.

mod common;

use recell_cell::cell::Cell;
use recell_cell::run::{SimOptions, plan, runtime_options, simulate};
use recell_cell::runtime::{
    CellInput, CellOutput, CellRuntime, InputRecord, OperatorInterface, RuntimeOptions, Stamped,
};
use recell_nav::Pose2;
use recell_plan::Schedule;

/// Every number of an output, as bits.
fn bits(o: &CellOutput) -> Vec<u64> {
    let mut v = vec![o.base_v_m_s.to_bits(), o.base_omega_rad_s.to_bits()];
    v.extend(o.arm_joint_velocities.iter().map(|x| x.to_bits()));
    v.extend([
        o.arm_joints as u64,
        o.display.current.map_or(u64::MAX, |k| k as u64),
        o.display.next.map_or(u64::MAX, |k| k as u64),
        u64::from(o.display.may_start),
        u64::from(o.camera_trigger),
        u64::from(o.plan_request),
        u64::from(o.held),
        u64::from(o.done),
        o.verdict as u64,
    ]);
    v
}

/// The bundled cell cut to its first six tasks, its plan, and the inputs
/// and commands of its simulated run with `options` (which keep the inputs).
fn six_task_run(options: &SimOptions) -> (Cell, Schedule, Vec<InputRecord>, Vec<CellOutput>) {
    let cell = Cell::bundled().unwrap().with_first_tasks(6).unwrap();
    let schedule = plan(&cell);
    let run = simulate(&cell, &schedule, options, None).unwrap();
    let (inputs, outputs) = run.trace.expect("the trace was kept");
    (cell, schedule, inputs, outputs)
}

#[test]
fn the_recorded_inputs_replay_to_the_same_commands_bit_for_bit() {
    let options = SimOptions { keep_inputs: true, operator_work_scale: 1.3, ..SimOptions::default() };
    let (cell, schedule, inputs, outputs) = six_task_run(&options);
    assert_eq!(inputs.len(), outputs.len());
    assert!(outputs.len() > 10_000, "{} ticks", outputs.len());
    // The run moved the base and the arm, asked for images, and finished.
    assert!(outputs.iter().any(|o| o.base_v_m_s.abs() > 0.1));
    assert!(outputs.iter().any(|o| o.arm().iter().any(|v| v.abs() > 1e-3)));
    assert!(outputs.iter().any(|o| o.camera_trigger));
    assert!(inputs.iter().any(|i| i.image.is_some()) && inputs.iter().any(|i| !i.reports.is_empty()));
    assert!(outputs.last().unwrap().done);
    let replayed = CellRuntime::replay(&cell, &schedule, runtime_options(&cell, &options), &inputs).unwrap();
    assert_eq!(replayed.len(), outputs.len());
    for (k, (a, b)) in outputs.iter().zip(&replayed).enumerate() {
        assert_eq!(bits(a), bits(b), "tick {k} at {} s differs: {a:?} vs {b:?}", inputs[k].t_s);
    }
    // A changed input changes the commands: the replay is not a copy.
    let mut changed = inputs.clone();
    for i in changed.iter_mut().skip(200) {
        if let Some(p) = i.base_pose.as_mut() {
            p.value.position.y += 0.2;
        }
    }
    let other = CellRuntime::replay(&cell, &schedule, runtime_options(&cell, &options), &changed).unwrap();
    assert!(outputs.iter().zip(&other).any(|(a, b)| bits(a) != bits(b)));
}

#[test]
fn stale_or_missing_base_pose_and_joints_hold_the_robot() {
    let cell = Cell::bundled().unwrap().with_first_tasks(6).unwrap();
    let schedule = plan(&cell);
    let options = RuntimeOptions::for_cell(&cell, OperatorInterface::ByPlan);
    let mut runtime = CellRuntime::new(&cell, &schedule, options).unwrap();
    let q = cell.arm_home().unwrap();
    let mut q_full = q.clone();
    if cell.file.robot.lock_joint > 0 {
        q_full.insert(cell.file.robot.lock_joint - 1, cell.file.robot.lock_value_rad);
    }
    let start = cell.robot_start();
    let input = |t: f64, pose_t: Option<f64>, joints_t: Option<f64>| CellInput {
        t_s: t,
        base_pose: pose_t.map(|t_s| Stamped { t_s, value: start }),
        joint_positions: joints_t.map(|t_s| Stamped { t_s, value: q_full.as_slice() }),
        skeletons: &[],
        image: None,
        reports: &[],
        gazed_zone: None,
        plan: None,
        truth: None,
        driver_stop: None,
    };
    let age = cell.file.ros.max_input_age_s;
    let fresh = runtime.tick(&input(0.0, Some(0.0), Some(0.0)));
    assert!(!fresh.held);
    // Missing pose, missing joints, a pose older than the limit, one from the future.
    for (k, (pose_t, joints_t)) in
        [(None, Some(0.01)), (Some(0.01), None), (Some(0.02 - age - 0.01), Some(0.02)), (Some(1.0), Some(0.03))]
            .into_iter()
            .enumerate()
    {
        let t = 0.01 * (k + 1) as f64;
        let out = runtime.tick(&input(t, pose_t, joints_t));
        assert!(out.held, "case {k}");
        assert_eq!((out.base_v_m_s, out.base_omega_rad_s), (0.0, 0.0));
        assert!(out.arm().iter().all(|v| *v == 0.0));
    }
    let back = runtime.tick(&input(0.06, Some(0.06), Some(0.06)));
    assert!(!back.held);
    let events: Vec<&str> = runtime.take_new_events().iter().map(|e| e.name()).collect();
    assert!(events.contains(&"inputs_stale") && events.contains(&"inputs_fresh"), "{events:?}");
    assert!(runtime.metrics().stale_ticks >= 4);
    // A pose that is not finite is no pose.
    let bad = Pose2::new(f64::NAN, 0.0, 0.0);
    let out = runtime
        .tick(&CellInput { base_pose: Some(Stamped { t_s: 0.07, value: bad }), ..input(0.07, Some(0.07), Some(0.07)) });
    assert!(out.held);
    // A joint read a little past its limit is believed; far past it, not.
    let upper = recell_kin::Robot::Fr3.chain().joints()[0].limits.upper;
    let mut reading = |t: f64, q0: f64| {
        let mut q = q_full.clone();
        q[0] = q0;
        let stamped = Stamped { t_s: t, value: q.as_slice() };
        let out = runtime.tick(&CellInput { joint_positions: Some(stamped), ..input(t, Some(t), None) });
        out.held
    };
    assert!(!reading(0.08, upper + 0.01));
    assert!(reading(0.09, upper + 0.2));
    assert!(!reading(0.10, upper));
    assert!(reading(0.11, 1e300));
    // A pose on the cell's floor is believed; one far off it, not.
    let mut pose_at = |t: f64, dx: f64| {
        let mut pose = start;
        pose.position.x += dx;
        let out =
            runtime.tick(&CellInput { base_pose: Some(Stamped { t_s: t, value: pose }), ..input(t, None, Some(t)) });
        out.held
    };
    assert!(!pose_at(0.12, 1.0));
    assert!(pose_at(0.13, 1e3));
    assert!(pose_at(0.14, -1e300));
    assert!(!pose_at(0.15, 0.0));
}

#[test]
fn a_driver_stop_holds_the_robot_and_is_logged() {
    let cell = Cell::bundled().unwrap().with_first_tasks(6).unwrap();
    let schedule = plan(&cell);
    let options = RuntimeOptions::for_cell(&cell, OperatorInterface::ByPlan);
    let mut runtime = CellRuntime::new(&cell, &schedule, options).unwrap();
    let mut q = cell.arm_home().unwrap();
    if cell.file.robot.lock_joint > 0 {
        q.insert(cell.file.robot.lock_joint - 1, cell.file.robot.lock_value_rad);
    }
    let start = cell.robot_start();
    let why = "safety mode PROTECTIVE_STOP on /io_and_status_controller/safety_mode";
    let input = |t: f64, driver_stop: Option<&'static str>| CellInput {
        t_s: t,
        base_pose: Some(Stamped { t_s: t, value: start }),
        joint_positions: Some(Stamped { t_s: t, value: q.as_slice() }),
        skeletons: &[],
        image: None,
        reports: &[],
        gazed_zone: None,
        plan: None,
        truth: None,
        driver_stop,
    };
    // Fresh inputs: the robot is not held...
    let mut t = 0.0;
    for _ in 0..50 {
        assert!(!runtime.tick(&input(t, None)).held);
        t += 0.01;
    }
    // ...and holds still while its driver says it is stopped.
    for _ in 0..20 {
        let out = runtime.tick(&input(t, Some(why)));
        assert!(out.held);
        assert_eq!((out.base_v_m_s, out.base_omega_rad_s), (0.0, 0.0));
        assert!(out.arm().iter().all(|v| *v == 0.0));
        t += 0.01;
    }
    let out = runtime.tick(&input(t, None));
    assert!(!out.held);
    let events: Vec<(String, String)> =
        runtime.take_new_events().iter().map(|e| (e.name().to_string(), e.kind.to_string())).collect();
    let stops: Vec<&(String, String)> = events.iter().filter(|(n, _)| n == "driver_stop").collect();
    assert_eq!(stops.len(), 1, "{events:?}");
    assert!(stops[0].1.contains("PROTECTIVE_STOP"), "{events:?}");
    assert_eq!(events.iter().filter(|(n, _)| n == "driver_running").count(), 1, "{events:?}");
    // Held by the driver is not stale input.
    assert_eq!(runtime.metrics().stale_ticks, 0);
}

/// `CellRuntime::sampled` turns true on the tick of the first sample
/// whether the samples are kept or not: the live view aligns its scenes on
/// it, and the ROS 2 executive keeps no samples.
#[test]
fn the_first_sample_is_seen_whether_or_not_the_samples_are_kept() {
    let cell = Cell::bundled().unwrap().with_first_tasks(2).unwrap();
    let schedule = plan(&cell);
    let options = SimOptions { seed: Some(5), ..SimOptions::default() };
    let trace = |keep: bool| {
        let mut runtime = runtime_options(&cell, &options);
        (runtime.keep_samples, runtime.metrics_only) = (keep, false);
        let mut seen = Vec::new();
        let run = common::run_cell(&cell, &schedule, &options, runtime, &mut |r| {
            seen.push((r.sampled(), r.log().samples.len()));
        });
        (seen, run.log.samples.len())
    };
    let (kept, kept_samples) = trace(true);
    let (not_kept, no_samples) = trace(false);
    assert!(kept.iter().all(|&(sampled, n)| sampled == (n > 0)), "sampled() is not 'a sample was taken'");
    assert!(kept_samples > 10 && no_samples == 0 && not_kept.iter().all(|&(_, n)| n == 0));
    let sampled = |t: &[(bool, usize)]| t.iter().map(|x| x.0).collect::<Vec<_>>();
    assert_eq!(sampled(&kept), sampled(&not_kept));
}

#[test]
fn two_runs_of_the_same_cell_and_seed_are_identical() {
    let cell = Cell::bundled().unwrap().with_first_tasks(4).unwrap();
    let schedule = plan(&cell);
    let options = SimOptions { seed: Some(3), keep_samples: false, ..SimOptions::default() };
    let a = simulate(&cell, &schedule, &options, None).unwrap();
    let b = simulate(&cell, &schedule, &options, None).unwrap();
    assert_eq!(a.log, b.log);
    assert_eq!(a.metrics, b.metrics);
}

/// A contact the robot drives into counts as the robot approaching (with
/// its closing speed in the event); one the operator walks into, with the
/// robot standing, does not.
#[test]
fn a_contact_the_robot_moves_into_is_told_from_one_the_operator_walks_into() {
    use recell_cell::runtime::Truth;
    use recell_cell::types::EventKind;
    use recell_core::Point3;
    use recell_core::shapes::Capsule;
    use recell_core::skeleton::OperatorCapsules;

    let cell = Cell::bundled().unwrap().with_first_tasks(6).unwrap();
    let schedule = plan(&cell);
    let mut q = cell.arm_home().unwrap();
    if cell.file.robot.lock_joint > 0 {
        q.insert(cell.file.robot.lock_joint - 1, cell.file.robot.lock_value_rad);
    }
    let start = cell.robot_start();
    // A standing person, as one capsule, 3 m from the base's centre.
    let person_at = |x: f64| {
        let mut o = OperatorCapsules::none(0.0);
        o.capsules[0] = Capsule::new(Point3::new(x, start.position.y, 0.2), Point3::new(x, start.position.y, 1.6), 0.2);
        o.valid[0] = true;
        o
    };
    let step_m = 0.02; // per 10 ms tick: 2 m/s
    let run = |robot_moves: bool| {
        let options = RuntimeOptions::for_cell(&cell, OperatorInterface::ByPlan);
        let mut runtime = CellRuntime::new(&cell, &schedule, options).unwrap();
        for k in 0..200 {
            let t = 0.01 * k as f64;
            let travelled = step_m * k as f64;
            let mut pose = start;
            let operator = if robot_moves {
                pose.position.x += travelled;
                person_at(start.position.x + 3.0)
            } else {
                person_at(start.position.x + 3.0 - travelled)
            };
            runtime.tick(&CellInput {
                t_s: t,
                base_pose: Some(Stamped { t_s: t, value: pose }),
                joint_positions: Some(Stamped { t_s: t, value: q.as_slice() }),
                skeletons: &[],
                image: None,
                reports: &[],
                gazed_zone: None,
                plan: None,
                truth: Some(Truth { base_pose: pose, operator: &operator }),
                driver_stop: None,
            });
        }
        let closing: Vec<f64> = runtime
            .take_new_events()
            .iter()
            .filter_map(|e| match e.kind {
                EventKind::Contact { robot_towards_m_s, .. } => Some(robot_towards_m_s),
                _ => None,
            })
            .collect();
        (runtime.finish().unwrap().metrics, closing)
    };
    let (driven, closing) = run(true);
    assert_eq!(driven.contacts, 1, "{driven:?}");
    assert_eq!(driven.contacts_robot_approaching, 1, "{driven:?}");
    assert!(closing.len() == 1 && (closing[0] - 2.0).abs() < 0.5, "closing speed {closing:?} m/s for a base at 2 m/s");
    let (walked_into, closing) = run(false);
    assert_eq!(walked_into.contacts, 1, "{walked_into:?}");
    assert_eq!(walked_into.contacts_robot_approaching, 0, "{walked_into:?}");
    assert!(closing.len() == 1 && closing[0].abs() < 1e-9, "closing speed {closing:?} m/s for a standing robot");
}

/// A clock that stands still during an arm task leaves the arm's controller
/// without a time step: the arm holds still, the fault is told once when it
/// begins and once when it ends (not on every tick), and with the clock
/// going again the run goes on exactly as it would have.
#[test]
fn an_arm_fault_holds_the_arm_is_told_once_and_the_task_goes_on() {
    use recell_cell::types::EventKind;

    let options = SimOptions { keep_inputs: true, ..SimOptions::default() };
    let (cell, schedule, inputs, outputs) = six_task_run(&options);
    // A tick in the middle of an arm task: the arm moves there.
    let moving: Vec<usize> = (0..outputs.len()).filter(|&k| outputs[k].arm().iter().any(|v| v.abs() > 1e-3)).collect();
    let k = moving[moving.len() / 2];
    // The clock stands at tick k's time for 150 more ticks.
    let frozen = 150;
    let mut stalled = inputs[..=k].to_vec();
    stalled.extend(std::iter::repeat_n(inputs[k].clone(), frozen));
    stalled.extend_from_slice(&inputs[k + 1..]);

    let mut runtime = CellRuntime::new(&cell, &schedule, runtime_options(&cell, &options)).unwrap();
    let replayed: Vec<CellOutput> = stalled.iter().map(|r| runtime.tick(&r.input())).collect();
    let events = runtime.take_new_events();
    let named = |name: &str| events.iter().filter(|e| e.name() == name).collect::<Vec<_>>();
    let (errors, recovered) = (named("arm_error"), named("arm_recovered"));
    assert_eq!(errors.len(), 1, "one arm_error for {frozen} ticks without a time step, not {}", errors.len());
    assert_eq!(recovered.len(), 1, "{recovered:?}");
    assert!(errors[0].kind.to_string().contains("time step"), "{}", errors[0].kind);
    assert_eq!(errors[0].t_s, inputs[k].t_s);
    assert_eq!(recovered[0].t_s, inputs[k + 1].t_s);
    let EventKind::ArmRecovered { after_s } = recovered[0].kind else { unreachable!() };
    assert!((after_s - (inputs[k + 1].t_s - inputs[k].t_s)).abs() < 1e-9, "{after_s}");
    assert_eq!(errors[0].task, recovered[0].task);
    // The arm held still while the clock stood, and nothing else moved.
    for out in &replayed[k + 1..=k + frozen] {
        assert!(out.arm().iter().all(|v| *v == 0.0), "{:?}", out.arm());
        assert_eq!((out.base_v_m_s, out.base_omega_rad_s), (0.0, 0.0));
    }
    // Before and after, the commands are those of the run without the fault.
    for (a, b) in outputs[..=k].iter().zip(&replayed[..=k]) {
        assert_eq!(bits(a), bits(b));
    }
    for (j, (a, b)) in outputs[k + 1..].iter().zip(&replayed[k + 1 + frozen..]).enumerate() {
        assert_eq!(bits(a), bits(b), "tick {} after the fault", j + 1);
    }
    assert!(replayed.last().unwrap().done);
    assert!(!runtime.take_new_events().iter().any(|e| e.name() == "replan_requested"));
}

/// Hostile inputs, as a broken driver or clock might send them, spread over
/// a whole run: clocks that are not finite, run backwards or leap ahead;
/// poses, joints, skeletons and images that are not finite, absurd or
/// stamped in the future; the wrong number of joints. The runtime never
/// panics, never commands anything that is not finite, and holds the robot
/// still on every tick whose clock, pose or joints are unusable.
#[test]
fn hostile_inputs_never_panic_never_give_a_non_finite_command_and_hold_the_robot() {
    use rand::{Rng, SeedableRng};

    let options = SimOptions { keep_inputs: true, ..SimOptions::default() };
    let (cell, schedule, inputs, _) = six_task_run(&options);
    let junk = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300];
    for seed in 0..3u64 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut hostile: Vec<(InputRecord, bool)> = Vec::with_capacity(inputs.len());
        for r in &inputs {
            let mut r = r.clone();
            let mut unusable = false;
            let pick = |rng: &mut rand_chacha::ChaCha8Rng| junk[rng.random_range(0..junk.len())];
            if rng.random_bool(0.01) {
                // Not finite, or so far off that every stamp is too old or
                // from the future.
                r.t_s = pick(&mut rng);
                unusable = true;
            } else if rng.random_bool(0.01) {
                r.t_s -= rng.random_range(0.0..10.0);
            } else if rng.random_bool(0.005) {
                r.t_s += rng.random_range(1.0..100.0);
            }
            if rng.random_bool(0.01)
                && let Some(p) = r.base_pose.as_mut()
            {
                let v = pick(&mut rng);
                // Not finite, far off the cell's floor, or stamped far from
                // the clock; a finite heading is an angle, whatever its size.
                unusable |= match rng.random_range(0..4) {
                    0 => {
                        p.value.position.x = v;
                        true
                    }
                    1 => {
                        p.value.position.y = v;
                        true
                    }
                    2 => {
                        p.value.heading_rad = v;
                        !v.is_finite()
                    }
                    _ => {
                        p.t_s = v;
                        true
                    }
                };
            }
            if rng.random_bool(0.01)
                && let Some(j) = r.joint_positions.as_mut()
            {
                let k = rng.random_range(0..j.value.len());
                let v = pick(&mut rng);
                match rng.random_range(0..3) {
                    0 => {
                        // Not finite, or far beyond the joint's limits.
                        j.value[k] = v;
                        unusable = true;
                    }
                    1 => {
                        j.value.pop();
                        unusable = true;
                    }
                    _ => {
                        // Not finite, or far older or newer than the clock.
                        j.t_s = v;
                        unusable = true;
                    }
                }
            }
            for f in &mut r.skeletons {
                if rng.random_bool(0.05) {
                    let k = rng.random_range(0..f.joints.len());
                    let v = pick(&mut rng);
                    match rng.random_range(0..3) {
                        0 => f.joints[k].x = v,
                        1 => f.time_s = v,
                        _ => f.joints = [recell_core::Point3::new(v, v, v); recell_core::skeleton::JOINT_COUNT],
                    }
                }
            }
            if let Some((t, _, _)) = r.image.as_mut()
                && rng.random_bool(0.2)
            {
                *t = pick(&mut rng);
            }
            hostile.push((r, unusable));
        }
        let mut runtime = CellRuntime::new(&cell, &schedule, runtime_options(&cell, &options)).unwrap();
        let mut held_unusable = 0;
        for (k, (r, unusable)) in hostile.iter().enumerate() {
            let out = runtime.tick(&r.input());
            let finite = out.base_v_m_s.is_finite()
                && out.base_omega_rad_s.is_finite()
                && out.arm().iter().all(|v| v.is_finite());
            assert!(finite, "seed {seed}, tick {k} at {} s: {out:?}", r.t_s);
            if *unusable {
                assert!(out.held, "seed {seed}, tick {k} at {} s: not held on unusable input", r.t_s);
                assert_eq!((out.base_v_m_s, out.base_omega_rad_s), (0.0, 0.0), "seed {seed}, tick {k}");
                assert!(out.arm().iter().all(|v| *v == 0.0), "seed {seed}, tick {k}: {:?}", out.arm());
                held_unusable += 1;
            }
        }
        assert!(held_unusable > 100, "seed {seed}: {held_unusable} unusable ticks");
        runtime.finish().unwrap();
    }
}
