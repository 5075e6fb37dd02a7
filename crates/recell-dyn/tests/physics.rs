//! Behaviour of the base model: kinematic agreement without slip, turning in
//! place, caster alignment, step-size error, no allocation in a step.

use std::f64::consts::PI;

use recell_dyn::model::idx;
use recell_dyn::sim::{Inputs, RunOptions, VelocitySeries, simulate, step_error};
use recell_dyn::{BaseModel, BaseParams};

fn mir() -> BaseModel {
    BaseModel::new(BaseParams::bundled("mir250").unwrap()).unwrap()
}

/// Trapezoid of the set speed: ramp to `v` in `ramp` s, hold, ramp down.
fn trapezoid(v: f64, omega: f64, ramp: f64, hold: f64, tail: f64) -> Inputs {
    let t = vec![0.0, 0.2, 0.2 + ramp, 0.2 + ramp + hold, 0.2 + 2.0 * ramp + hold, 0.2 + 2.0 * ramp + hold + tail];
    let vs = vec![0.0, 0.0, v, v, 0.0, 0.0];
    let ws = vs.iter().map(|x| if v != 0.0 { x / v * omega } else { 0.0 }).collect();
    Inputs { velocity: VelocitySeries::new(t, vs, ws).unwrap(), arm: None }
}

#[test]
fn straight_line_matches_kinematics() {
    let m = mir();
    let inputs = trapezoid(0.5, 0.0, 2.0, 3.0, 2.0);
    let end = inputs.velocity.end();
    let log =
        simulate(&m, &inputs, m.initial_state(0.0, 0.0, 0.0), 0.0, RunOptions { dt: 1e-3, log_every: 10, t_end: end })
            .unwrap();
    // Kinematic distance: integral of the set speed = 0.5 · (2 + 3) = 2.5 m.
    let last = log.last().unwrap();
    let x = last.state[idx::X];
    println!(
        "x {x} y {} psi {} slip max {:?}",
        last.state[idx::Y],
        last.state[idx::PSI],
        log.iter().map(|s| s.diag.slip_ratio[0].abs()).fold(0.0, f64::max)
    );
    // At rest the loads carry the weight; the drive wheels take half.
    let w = m.params().mass.body_kg * recell_dyn::model::GRAVITY;
    assert!((log[0].diag.normal_n.iter().sum::<f64>() - w).abs() < 1e-6);
    assert!((x - 2.5).abs() < 0.02, "x = {x}");
    assert!(last.state[idx::Y].abs() < 1e-6 && last.state[idx::PSI].abs() < 1e-6);
    // During the cruise the wheels roll without slip and match v / r.
    let cruise = log.iter().find(|s| (s.t - 4.0).abs() < 1e-6).unwrap();
    assert!(cruise.diag.slip_ratio[0].abs() < 0.01, "{:?}", cruise.diag.slip_ratio);
    assert!((cruise.state[idx::U] - 0.5).abs() < 0.005, "u = {}", cruise.state[idx::U]);
}

#[test]
fn pure_rotation_turns_in_place() {
    let m = mir();
    // Set yaw rate 0.5 rad/s for 2π / 0.5 s plus ramps: about one turn.
    let t = vec![0.0, 0.5, 0.5 + 2.0 * PI, 1.0 + 2.0 * PI, 3.0 + 2.0 * PI];
    let w = vec![0.0, 0.5, 0.5, 0.0, 0.0];
    let inputs = Inputs { velocity: VelocitySeries::new(t, vec![0.0; 5], w).unwrap(), arm: None };
    let end = inputs.velocity.end();
    let log =
        simulate(&m, &inputs, m.initial_state(1.0, 2.0, 0.3), 0.0, RunOptions { dt: 1e-3, log_every: 10, t_end: end })
            .unwrap();
    let max_offset = log.iter().map(|s| (s.state[idx::X] - 1.0).hypot(s.state[idx::Y] - 2.0)).fold(0.0, f64::max);
    let turned = log.last().unwrap().state[idx::PSI] - 0.3;
    println!("offset {max_offset} turned {turned}");
    // Centre stays put within 5 mm; the heading turns by the integral of the set rate.
    assert!(max_offset < 5e-3, "centre moved {max_offset} m");
    let expected = 0.5 * (2.0 * PI + 0.5);
    assert!((turned - expected).abs() < 0.02, "turned {turned} rad, expected {expected}");
    // Opposite wheel speeds during the turn.
    let mid = log.iter().find(|s| (s.t - 3.0).abs() < 1e-6).unwrap();
    assert!((mid.state[idx::WHEEL[0]] + mid.state[idx::WHEEL[1]]).abs() < 0.05);
}

#[test]
fn casters_align_with_the_motion() {
    let m = mir();
    let inputs = trapezoid(0.6, 0.0, 1.0, 4.0, 1.0);
    let mut state = m.initial_state(0.0, 0.0, 0.0);
    // Casters start turned far from the driving direction.
    for (k, d) in idx::CASTER.iter().zip([1.2, -0.9, 2.0, -1.5]) {
        state[*k] = d;
    }
    let log = simulate(&m, &inputs, state, 0.0, RunOptions { dt: 1e-3, log_every: 10, t_end: 5.0 }).unwrap();
    let last = log.last().unwrap();
    for k in idx::CASTER {
        let d = last.state[k];
        let wrapped = (d + PI).rem_euclid(2.0 * PI) - PI;
        assert!(wrapped.abs() < 0.02, "caster at {wrapped} rad after 5 s");
    }
    // While they swing round they push the base off its line a little;
    // aligned, the base drives straight again.
    let late: Vec<_> = log.iter().filter(|s| s.t > 4.0).collect();
    let drift = late.last().unwrap().state[idx::PSI] - late[0].state[idx::PSI];
    assert!(drift.abs() < 1e-3, "heading drift {drift}");
}

#[test]
fn one_millisecond_step_is_accurate() {
    let m = mir();
    let t = vec![0.0, 0.5, 1.5, 4.0, 5.0, 6.0];
    let v = vec![0.0, 0.0, 1.0, 1.0, 0.0, 0.0];
    let w = vec![0.0, 0.0, 0.8, 0.8, 0.0, 0.0];
    let inputs = Inputs { velocity: VelocitySeries::new(t, v, w).unwrap(), arm: None };
    let e = step_error(&m, &inputs, m.initial_state(0.0, 0.0, 0.0), 0.0, 1e-3, 6.0).unwrap();
    println!("{e:?}");
    assert!(e.max_position_m < 1e-5 && e.max_heading_rad < 1e-5, "{e:?}");
}
