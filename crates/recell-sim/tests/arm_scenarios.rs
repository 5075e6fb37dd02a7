//! The dissertation's arm experiments (5.3.3 test b, 5.4.3 tests 1–4) as
//! bundled scenarios, with their outcomes asserted.

use recell_arm::{StopReason, Verdict};
use recell_sim::arm::scenario::bundled_source;
use recell_sim::arm::{ArmMetrics, ArmRun, ArmScenario, run};

fn run_with(name: &str, overrides: &[&str]) -> ArmRun {
    let src = bundled_source(name).unwrap();
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let s = ArmScenario::load(&src, &overrides).unwrap();
    run(&s, 1, None).unwrap()
}

fn metrics(name: &str) -> ArmMetrics {
    run_with(name, &[]).metrics
}

#[test]
fn robot_never_touches_the_operator_deviates_returns_and_completes() {
    for (name, _) in recell_sim::arm::BUNDLED {
        let m = metrics(name);
        assert!(!m.contact && m.min_distance_m > 0.0, "{name}: min distance {}", m.min_distance_m);
        assert!(m.task_completed, "{name}: task not completed");
        // It did deviate (the repulsion acted and pulled the TCP off its
        // reference by centimetres), and it took longer than nominal.
        assert!(m.max_repulsion_m_s > 0.2, "{name}: max repulsion {}", m.max_repulsion_m_s);
        assert!(m.max_deviation_m > 0.05, "{name}: max deviation {}", m.max_deviation_m);
        assert!(m.task_time_s > m.nominal_task_time_s + 0.5, "{name}: {} vs {}", m.task_time_s, m.nominal_task_time_s);
        // The table is never touched either.
        assert!(m.min_table_distance_m.unwrap() > 0.0, "{name}");
    }
}

#[test]
fn larger_rho_reacts_earlier_and_keeps_a_larger_distance() {
    for (low, high) in [("franka-exp-1", "franka-exp-3"), ("franka-exp-2", "franka-exp-4")] {
        let (a, b) = (metrics(low), metrics(high));
        assert_eq!((a.rho_m, b.rho_m), (0.33, 0.40));
        let (oa, ob) = (a.avoidance_onset_distance_m.unwrap(), b.avoidance_onset_distance_m.unwrap());
        assert!(ob > oa, "{high} onset {ob} <= {low} onset {oa}");
        // The onset is where the sigmoid passes 1 %: ρ/2 (1 + ln 99 / α),
        // reached from above within one skeleton frame of operator motion.
        for (m, o) in [(&a, oa), (&b, ob)] {
            let expected = m.rho_m / 2.0 * (1.0 + 99f64.ln() / 6.0);
            assert!(o <= expected + 1e-9 && o > expected - 0.03, "{}: onset {o} vs {expected}", m.scenario);
        }
        assert!(b.min_distance_m > a.min_distance_m, "{high} {} <= {low} {}", b.min_distance_m, a.min_distance_m);
        // A smaller ρ keeps working longer: it starts avoiding later.
        assert!(a.avoidance_onset_time_s.unwrap() >= b.avoidance_onset_time_s.unwrap());
    }
}

#[test]
fn without_intrusion_the_task_completes_on_the_nominal_schedule() {
    for name in ["franka-exp-2", "franka-sim-b"] {
        let m = run_with(name, &["operator.start_s=1000.0"]).metrics;
        assert!(m.task_completed);
        assert!(
            (m.task_time_s - m.nominal_task_time_s).abs() < 0.05,
            "{name}: {} vs {}",
            m.task_time_s,
            m.nominal_task_time_s
        );
        assert_eq!(m.protective_stops, 0, "{name}");
        assert!(m.max_repulsion_m_s < 0.005, "{name}: {}", m.max_repulsion_m_s);
        assert!(m.max_deviation_m < 0.005, "{name}: {}", m.max_deviation_m);
    }
}

#[test]
fn a_skeleton_dropout_stops_the_arm_within_one_tick() {
    // The stream drops for 0.5 s while the robot moves towards the bolt.
    let r = run_with("franka-exp-2", &["dropouts=[[2.0, 2.5]]"]);
    let dt = 1.0 / r.metrics.rate_hz;
    let stale: Vec<_> = r.decisions.iter().filter(|d| d.reason == StopReason::StaleOperator).collect();
    let first = stale.first().expect("the dropout must stop the arm");
    // The first tick whose data is older than the limit is already a stop.
    assert!(first.operator_age_s > 0.1 && first.operator_age_s <= 0.1 + dt + 1e-9, "age {}", first.operator_age_s);
    assert!(first.time_s > 2.0 && first.time_s < 2.0 + 0.1 + 0.07, "{}", first.time_s);
    assert!(stale.iter().all(|d| d.verdict == Verdict::ProtectiveStop && d.scale == 0.0));
    // While stopped the arm does not move.
    let stopped: Vec<_> = r.samples.iter().filter(|s| s.t_s > first.time_s && s.t_s < 2.5).collect();
    assert!(stopped.len() > 10);
    for s in &stopped {
        assert!(s.verdict == Verdict::ProtectiveStop);
        for k in 0..3 {
            assert!((s.tcp_m[k] - stopped[0].tcp_m[k]).abs() < 1e-12);
        }
    }
    assert!(r.metrics.protective_stops >= 1);
    assert!(r.metrics.task_completed, "the task resumes after the dropout");
    // Without the supervisor the arm would keep moving blind.
    let blind = run_with("franka-exp-2", &["dropouts=[[2.0, 2.5]]", "supervisor_enabled=false"]);
    let moving: Vec<_> = blind.samples.iter().filter(|s| s.t_s > 2.2 && s.t_s < 2.5).collect();
    assert!((moving[0].tcp_m[2] - moving[moving.len() - 1].tcp_m[2]).abs() > 1e-3);
}

#[test]
fn runs_are_deterministic_per_seed() {
    let s = ArmScenario::bundled("franka-sim-b").unwrap();
    let a = run(&s, 7, None).unwrap().metrics;
    let b = run(&s, 7, None).unwrap().metrics;
    assert_eq!(a.min_distance_m, b.min_distance_m);
    assert_eq!(a.task_time_s, b.task_time_s);
}

#[test]
fn bad_scenarios_are_rejected_with_the_field_named() {
    let src = bundled_source("franka-exp-2").unwrap();
    let load = |o: &str| ArmScenario::load(&src, &[o.to_string()]).unwrap_err().to_string();
    assert!(load("control.repulsion.rho_m=-1").contains("control.repulsion"), "{}", load("control.repulsion.rho_m=-1"));
    assert!(load("camera.0.occlusions.0.joints=[\"Elbow\"]").contains("camera.0.occlusions.0.joints"));
    assert!(load("speed=3").contains("speed"));
    assert!(load("kind=\"base\"").contains("kind"));
    assert!(load("dropouts=[[3.0, 1.0]]").contains("dropouts.0"));
    let missing = recell_sim::Source { name: "x.toml".into(), text: "kind = \"arm\"\nname = \"x\"".into(), dir: None };
    assert!(ArmScenario::load(&missing, &[]).unwrap_err().to_string().contains("x.toml"));
}
