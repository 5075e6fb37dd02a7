//! The SSM supervisor on base runs: a person walking into the base triggers
//! protective stops, the stop acts on the base's command, and the contacts
//! the base itself drives into disappear.

use nalgebra::Point2;
use recell_arm::{StopReason, SupervisorParams, Verdict};
use recell_nav::{PersonEstimate, PlanarTwist, Pose2};
use recell_sim::safety::BaseGuard;
use recell_sim::sweep::{Vary, sweep};
use recell_sim::{RunMetrics, RunOptions, Source, World};

fn run(name: &str, overrides: &[&str], seed: u64) -> RunMetrics {
    let ovr: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let s = Source::find(name).unwrap().load(&ovr).unwrap();
    World::new(s, None).unwrap().run(RunOptions { seed, record: false }).metrics
}

/// Test 3 of 5.4.1 (no attractor): the person walks straight into the base.
/// Without the supervisor the base drives into the person at speed; with it
/// the base is stopped (protective stops) and touches the person at no
/// more than the last braking tick's speed.
#[test]
fn person_walking_into_the_base_triggers_stops_and_the_base_does_not_drive_into_them() {
    for seed in 0..4 {
        let on = run("tiago-person-3", &[], seed);
        let off = run("tiago-person-3", &["supervisor.enabled=false"], seed);
        assert!(on.supervisor_enabled && !off.supervisor_enabled);
        assert!(on.protective_stops >= 1 && on.supervisor_stop_ticks > 0, "seed {seed}: {on:?}");
        assert_eq!(off.protective_stops, 0);
        // The dissertation's outcome stands either way: the person enters the
        // safety circle (a stopped base cannot keep a walker off).
        assert!(on.clearance_violated && off.clearance_violated);
        assert!(off.contact_while_approaching && off.max_contact_approach_m_s > 0.2, "seed {seed}: {off:?}");
        assert!(on.max_contact_approach_m_s <= 0.02, "seed {seed}: {}", on.max_contact_approach_m_s);
    }
}

/// Over a sweep of person speed, lateral start and Kinect latency, the
/// supervisor lowers the rate of contacts the base drives into.
#[test]
fn stops_reduce_the_contacts_the_base_drives_into() {
    let src = Source::find("tiago-person-1").unwrap();
    let vary =
        ["people.0.walk.speed_m_s=0.7..1.0", "people.0.walk.start.1=-0.3..0.3", "sensors.people.latency_s=0.0..0.2"]
            .map(|v| Vary::parse(v).unwrap());
    let on = sweep(&src, &[], &vary, 64, 3, &|| {}).unwrap();
    let off = sweep(&src, &["supervisor.enabled=false".into()], &vary, 64, 3, &|| {}).unwrap();
    assert!(on.protective_stops.supervisor_enabled && on.protective_stops.runs_with_stops_rate > 0.0);
    assert_eq!(off.protective_stops.max, 0);
    assert_eq!(off.protective_stops.runs_by_count, vec![64]);
    let by_count = &on.protective_stops.runs_by_count;
    assert_eq!(by_count.len(), on.protective_stops.max + 1);
    assert_eq!(by_count.iter().sum::<usize>(), 64);
    let total: usize = by_count.iter().enumerate().map(|(k, n)| k * n).sum();
    assert!((total as f64 / 64.0 - on.protective_stops.mean).abs() < 1e-12);
    assert!(off.approach_contact_rate > 0.0, "the sweep has runs where the base drives into the person");
    assert!(
        on.approach_contact_rate < off.approach_contact_rate,
        "on {} vs off {}",
        on.approach_contact_rate,
        off.approach_contact_rate
    );
}

fn guard() -> BaseGuard {
    BaseGuard::new(SupervisorParams::default(), 0.32, vec![0.36], "test").unwrap()
}

fn reading(x: f64, t: f64) -> [Option<PersonEstimate>; 1] {
    [Some(PersonEstimate { position: Point2::new(x, 0.0), sampled_at_s: t })]
}

/// The decision acts on the command: a slow-down scales speed and turn
/// alike, a stop zeroes the speed but keeps the turn; motion away passes;
/// stale data stops both;
/// before the person is seen the base is held without a protective stop.
#[test]
fn the_stop_acts_on_the_base_command() {
    let cmd = PlanarTwist { v_m_s: 0.3, omega_rad_s: 0.5 };
    let toward = Pose2::new(0.0, 0.0, 0.0);
    let mut g = guard();
    let (out, d) = g.guard(0.0, Some(&toward), &[None], cmd);
    assert_eq!((out, d), (PlanarTwist::STOP, None));
    assert_eq!((g.holding_ticks(), g.supervisor().protective_stops()), (1, 0));
    // The person walks in at 0.6 m/s from 3 m; readings every 1/30 s.
    let mut stopped_at = None;
    for k in 0..115 {
        let t = k as f64 / 30.0;
        let (out, d) = g.guard(t + 0.01, Some(&toward), &reading(3.0 - 0.6 * t, t), cmd);
        let (verdict, reason) = d.unwrap();
        assert!(out.v_m_s <= cmd.v_m_s && out.v_m_s >= 0.0);
        match verdict {
            Verdict::Pass => assert_eq!(out, cmd),
            // Slower along the same path: the curvature ω/v is kept.
            Verdict::Limited => {
                assert!(
                    out.v_m_s < cmd.v_m_s && (out.omega_rad_s / out.v_m_s - cmd.omega_rad_s / cmd.v_m_s).abs() < 1e-9,
                    "{out:?}"
                )
            }
            // Stopped: no translation, the turn is kept.
            Verdict::ProtectiveStop => assert_eq!(out, PlanarTwist { v_m_s: 0.0, omega_rad_s: 0.5 }),
        }
        if verdict == Verdict::ProtectiveStop {
            assert_eq!((out.v_m_s, reason), (0.0, StopReason::Separation));
            stopped_at.get_or_insert(3.0 - 0.6 * t);
        }
    }
    let at = stopped_at.expect("a protective stop");
    // Stopped with the footprints still apart (centre distance > 0.68 m).
    assert!(at > 0.68 && at < 1.0, "stopped at {at} m");
    assert_eq!(g.supervisor().protective_stops(), 1);
    // Driving away from the person passes unchanged.
    let away = Pose2::new(0.0, 0.0, std::f64::consts::PI);
    let (out, d) = g.guard(2.0, Some(&away), &reading(1.0, 1.99), cmd);
    assert_eq!((out, d.unwrap().0), (cmd, Verdict::Pass));
    // Stale data (the sensor lost the person): everything stops.
    let (out, d) = g.guard(2.5, Some(&away), &[None], cmd);
    assert_eq!((out, d.unwrap().1), (PlanarTwist::STOP, StopReason::StaleOperator));
}

/// Issue 3's robustness sweep (person speed 0.4–1.0 m/s, lateral start
/// ±0.3 m, Kinect latency 0–0.2 s): the person controller with latency
/// compensation and the person's field stretched with its speed (reference
/// 0.4 m/s) collides far less often than the dissertation's controller.
#[test]
fn velocity_aware_person_field_lowers_the_collision_rate() {
    let src = Source::find("tiago-person-1").unwrap();
    let vary =
        ["people.0.walk.speed_m_s=0.4..1.0", "people.0.walk.start.1=-0.3..0.3", "sensors.people.latency_s=0.0..0.2"]
            .map(|v| Vary::parse(v).unwrap());
    let plain = sweep(&src, &[], &vary, 96, 11, &|| {}).unwrap();
    let aware = [
        "controller.prediction.latency_compensation=true".to_string(),
        "controller.prediction.field_scaling_speed_m_s=0.4".to_string(),
    ];
    let better = sweep(&src, &aware, &vary, 96, 11, &|| {}).unwrap();
    assert!(plain.collision_rate > 0.25, "the plain controller collides often: {}", plain.collision_rate);
    assert!(
        better.collision_rate < 0.6 * plain.collision_rate,
        "{} vs {}",
        better.collision_rate,
        plain.collision_rate
    );
    assert!(better.reached_rate > 0.95 && better.approach_contact_rate <= plain.approach_contact_rate);
}

/// The guard's fast path (no supervisor call where its verdict can only be a
/// pass) gives the same commands, verdicts and counts as consulting it on
/// every tick, on a person walking in, passing and walking away.
#[test]
fn fast_pass_agrees_with_consulting_every_tick() {
    let (mut fast, mut full) = (guard(), guard());
    full.consult_every_tick = true;
    let mut state = 9u64;
    for k in 0..600 {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let jitter = (state >> 40) as f64 / (1u64 << 24) as f64 - 0.5;
        let t = k as f64 / 60.0;
        let sample = (t * 30.0).floor() / 30.0;
        let person = reading(4.0 - 0.8 * sample + 0.01 * jitter, sample);
        let pose = Pose2::new(0.2 * t, 0.05 * t, 0.3 * (t * 0.7).sin());
        let cmd = PlanarTwist { v_m_s: 0.3 * (1.0 + jitter).min(1.0), omega_rad_s: jitter };
        let people = if k % 97 == 96 { [None] } else { person };
        let a = fast.guard(t + 0.06, Some(&pose), &people, cmd);
        let b = full.guard(t + 0.06, Some(&pose), &people, cmd);
        assert_eq!(a, b, "tick {k}");
    }
    assert!(fast.fast_passes() > 100, "{}", fast.fast_passes());
    let (f, g) = (fast.supervisor(), full.supervisor());
    assert!(f.protective_stops() > 0);
    assert_eq!(
        (f.protective_stops(), f.stop_ticks(), f.limited_ticks()),
        (g.protective_stops(), g.stop_ticks(), g.limited_ticks())
    );
}
