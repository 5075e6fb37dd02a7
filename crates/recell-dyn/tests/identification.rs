//! The identification pipeline on synthetic runs: calibration, recovery of
//! the parameters from noise-free data, validation, sensitivity, monitoring.

use recell_dyn::calibration::run_in_mir_frame;
use recell_dyn::design::suggest_runs;
use recell_dyn::generate::{
    Fault, FaultKind, GeneratorOptions, SCENARIOS, Scenario, TABLE_3_6, calibration_points, estimation_scenarios,
    excitation_scenarios, generate_run, synthetic_runs,
};
use recell_dyn::identify::{Determination, Estimate, IdentifyOptions, PreparedRun, Problem, identify, validate};
use recell_dyn::monitor::{MonitorOptions, monitor};
use recell_dyn::sensitivity::{SensitivityOptions, sensitivity};
use recell_dyn::{BaseModel, BaseParams, ParamId};
use recell_kin::rnea::ArmInertials;
use recell_kin::ur5e;

/// Table 3.6's identified values as the "true" robot.
fn truth() -> BaseParams {
    recell_dyn::generate::with_table_3_6(&BaseParams::bundled("mir250").unwrap())
}

fn noise_free() -> GeneratorOptions {
    GeneratorOptions { position_noise_m: 0.0, heading_noise_rad: 0.0, ..GeneratorOptions::default() }
}

fn prepared(opts: &GeneratorOptions, names: &[&str], truth: &BaseParams) -> Vec<PreparedRun> {
    let chain = ur5e();
    let arm = ArmInertials::ur5e();
    let mir_from_mocap = calibration_points(opts).mir_from_mocap().unwrap();
    let model = BaseModel::new(BaseParams::bundled("mir250").unwrap()).unwrap();
    SCENARIOS
        .iter()
        .enumerate()
        .filter(|(_, s)| names.contains(&s.name))
        .map(|(i, s)| {
            let run = generate_run(truth, i, s, Some((&chain, &arm)), opts, None).unwrap();
            PreparedRun::new(&model, run_in_mir_frame(&run, &mir_from_mocap), Some((&chain, &arm))).unwrap()
        })
        .collect()
}

#[test]
fn calibration_recovers_the_frames() {
    let exact = noise_free();
    let t = calibration_points(&exact).mir_from_mocap().unwrap();
    let err = (t * exact.mocap_from_mir).to_homogeneous() - nalgebra::Matrix4::identity();
    assert!(err.abs().max() < 1e-9);
    let noisy = GeneratorOptions::default();
    let t = calibration_points(&noisy).mir_from_mocap().unwrap();
    let residual = t * noisy.mocap_from_mir;
    assert!(residual.translation.vector.norm() < 5e-3 && residual.rotation.angle() < 2e-3);
}

#[test]
fn noise_free_identification_recovers_the_parameters() {
    let truth = truth();
    let opts = noise_free();
    let runs = prepared(&opts, &["IN1", "IN2", "IN3"], &truth);
    let problem = Problem {
        base: BaseParams::bundled("mir250").unwrap(),
        ids: ParamId::DEFAULT_IDENTIFIED.to_vec(),
        runs: &runs,
        options: IdentifyOptions { starts: 2, ..IdentifyOptions::default() },
    };
    let initial: Vec<f64> = problem.ids.iter().map(|id| problem.base.get(*id)).collect();
    let est = identify(&problem, &initial, &|k, i, c| println!("start {k} iteration {i}: cost {c:.3e}")).unwrap();
    println!("{est:#?}");
    for (e, id) in est.params.iter().zip(&problem.ids) {
        let want = truth.get(*id);
        assert!(((e.value - want) / want).abs() < 1e-3, "{}: {} vs {want}", e.name, e.value);
    }
    // The validation runs (curves, arm motion) are reproduced too.
    let identified = problem.with_values(&est.params.iter().map(|e| e.value).collect::<Vec<_>>());
    let held_back = prepared(&opts, &["CN1", "IY1"], &truth);
    for r in validate(&identified, &held_back, 1e-3).unwrap() {
        assert!(r.x_m < 1e-3 && r.y_m < 1e-3 && r.phi_rad < 1e-3, "{r:?}");
    }
    // With the initial guess they are not.
    let before = validate(&problem.base, &held_back, 1e-3).unwrap();
    assert!(before.iter().any(|r| r.x_m.max(r.y_m) > 2e-3), "{before:?}");
}

#[test]
fn sensitivity_indices_are_bounded_and_rank_the_parameters() {
    let truth = truth();
    let runs = prepared(&noise_free(), &["IN1"], &truth);
    let ids = [ParamId::F, ParamId::FA, ParamId::CurrentKi, ParamId::RotorMass, ParamId::WheelDensity];
    let opts = SensitivityOptions { samples: 12, ..SensitivityOptions::default() };
    let inf = sensitivity(&truth, &ids, &runs, &opts, &|_, _| {}).unwrap();
    println!("{inf:#?}");
    assert_eq!(inf.len(), ids.len());
    for i in &inf {
        assert!(i.per_run.iter().all(|v| (-1.0..=1.0).contains(v)));
    }
    assert!(inf.windows(2).all(|w| w[0].mean_abs >= w[1].mean_abs));
}

#[test]
fn monitor_flags_an_injected_dragging_caster() {
    let truth = truth();
    let opts = GeneratorOptions::default();
    let chain = ur5e();
    let arm = ArmInertials::ur5e();
    let mir_from_mocap = calibration_points(&opts).mir_from_mocap().unwrap();
    let model = BaseModel::new(truth.clone()).unwrap();
    let scenario = &SCENARIOS[0];
    let fault = Fault { start_s: 2.5, end_s: 4.0, kind: FaultKind::DraggingCaster { caster: 0, coefficient: 0.6 } };
    let mopts = MonitorOptions::default();
    for with_fault in [false, true] {
        let run = generate_run(&truth, 0, scenario, Some((&chain, &arm)), &opts, with_fault.then_some(&fault)).unwrap();
        let run = PreparedRun::new(&model, run_in_mir_frame(&run, &mir_from_mocap), Some((&chain, &arm))).unwrap();
        let report = monitor(&model, &run, &mopts).unwrap();
        let flagged: Vec<_> = report.flagged().collect();
        println!("fault {with_fault}: {:?}", report.windows);
        if with_fault {
            assert!(!flagged.is_empty(), "the fault was not flagged");
            // Only windows that overlap the fault (or end just after it) are flagged.
            assert!(flagged.iter().all(|w| w.end_s > fault.start_s && w.start_s < fault.end_s + mopts.window_s));
        } else {
            assert!(flagged.is_empty(), "false alarm: {flagged:?}");
        }
    }
}

/// Identifies Table 3.6's parameters from IN1–IN3 (plus `extra`) measured with `seed`.
fn identify_seed(seed: u64, extra: &[(usize, Scenario)], starts: usize) -> (Vec<PreparedRun>, Estimate) {
    let base = BaseParams::bundled("mir250").unwrap();
    let model = BaseModel::new(base.clone()).unwrap();
    let (chain, arm) = (ur5e(), ArmInertials::ur5e());
    let mut scenarios = estimation_scenarios();
    scenarios.extend_from_slice(extra);
    let opts = GeneratorOptions { seed, ..GeneratorOptions::default() };
    let runs = synthetic_runs(&truth(), &scenarios, Some((&chain, &arm)), &opts, &model).unwrap();
    let ids: Vec<ParamId> = TABLE_3_6.iter().map(|(id, _)| *id).collect();
    let initial: Vec<f64> = ids.iter().map(|id| base.get(*id)).collect();
    let options = IdentifyOptions { starts, seed, ..IdentifyOptions::default() };
    let est = identify(&Problem { base, ids, runs: &runs, options }, &initial, &|_, _, _| {}).unwrap();
    (runs, est)
}

/// The short version of the coverage study (examples/coverage.rs runs 20
/// seeds): on three noise seeds the 95 % intervals hold the truth (at
/// least 10 of the 12 parameter-seed pairs), f and f_a come within 0.5 %,
/// and K_i,i, which IN1–IN3 barely excite, is reported as not well
/// determined with an interval of at least ±5 %, never a collapsed one.
#[test]
fn intervals_hold_the_truth_over_noise_seeds() {
    let truth = truth();
    let mut covered = 0;
    for seed in 1..=3 {
        let (_, est) = identify_seed(seed, &[], 1);
        for p in &est.params {
            let want = truth.get(p.name.parse().unwrap());
            let inside = p.ci95[0] <= want && want <= p.ci95[1];
            println!(
                "seed {seed} {}: {:.5} [{:.5}, {:.5}] {inside} {:?}",
                p.name, p.value, p.ci95[0], p.ci95[1], p.determined
            );
            covered += usize::from(inside);
            let rel_error = ((p.value - want) / want).abs();
            let rel_half = 0.5 * (p.ci95[1] - p.ci95[0]) / p.value;
            match p.name.as_str() {
                "f" | "f_a" => {
                    assert!(rel_error < 0.005, "seed {seed}: {} off by {rel_error}", p.name);
                    assert_eq!(p.determined, Determination::Well);
                }
                "ki_current" => {
                    assert!(rel_half > 0.05, "seed {seed}: K_i interval collapsed to ±{rel_half}");
                    assert_ne!(p.determined, Determination::Well);
                    assert!(est.identifiability.undetermined.contains(&p.name));
                    assert!(est.identifiability.warnings.iter().any(|w| w.starts_with("ki_current")));
                }
                _ => {}
            }
        }
        // The weakest direction of the Fisher information is K_i,i's.
        let id = &est.identifiability;
        assert!(id.weakest_direction[2].abs() > 0.9, "{:?}", id.weakest_direction);
        assert!(id.fisher_condition > 1e3 && id.fisher_condition.is_finite());
        assert!(id.correlation.iter().enumerate().all(|(i, row)| (row[i] - 1.0).abs() < 1e-9));
    }
    assert!(covered >= 10, "only {covered} of 12 intervals hold the truth");
}

/// The designed circle ON1, which the run design predicts to determine
/// K_i,i better than any of the dissertation's run types, does so when it
/// is added: the interval narrows and still holds the truth.
#[test]
fn designed_excitation_determines_ki() {
    let (runs, est) = identify_seed(2, &[], 1);
    let base = BaseParams::bundled("mir250").unwrap();
    let ids: Vec<ParamId> = TABLE_3_6.iter().map(|(id, _)| *id).collect();
    let problem = Problem { base, ids, runs: &runs, options: IdentifyOptions::default() };
    let (chain, arm) = (ur5e(), ArmInertials::ur5e());
    let design = suggest_runs(&problem, &est, Some((&chain, &arm))).unwrap();
    println!("{design:#?}");
    let ki = 2;
    let on1 = design.candidates.iter().find(|c| c.run == "ON1").unwrap();
    let best_dissertation =
        design.candidates.iter().filter(|c| c.dissertation).map(|c| c.shrink[ki]).fold(f64::INFINITY, f64::min);
    assert!(on1.shrink[ki] < best_dissertation && on1.shrink[ki] < 0.8, "{on1:?}");
    assert!(design.suggestions.iter().any(|s| s.starts_with("ki_current") && s.contains("ON1")));
    let (_, with) = identify_seed(2, &excitation_scenarios()[..1], 1);
    let width = |e: &Estimate| e.params[ki].ci95[1] - e.params[ki].ci95[0];
    println!("K_i: {:?} → {:?}", est.params[ki].ci95, with.params[ki].ci95);
    assert!(width(&with) < 0.85 * width(&est));
    assert!(with.params[ki].ci95[0] <= 5.5 && 5.5 <= with.params[ki].ci95[1]);
}

/// Starts spread around the initial guess of a well-determined parameter
/// reach the same minimum and are reported as agreeing.
#[test]
fn starts_agree_on_a_determined_parameter() {
    let truth = truth();
    let base = BaseParams::bundled("mir250").unwrap();
    let model = BaseModel::new(base.clone()).unwrap();
    let (chain, arm) = (ur5e(), ArmInertials::ur5e());
    let opts = GeneratorOptions { seed: 4, ..GeneratorOptions::default() };
    let runs = synthetic_runs(&truth, &estimation_scenarios()[..1], Some((&chain, &arm)), &opts, &model).unwrap();
    let options = IdentifyOptions { starts: 3, ..IdentifyOptions::default() };
    let problem = Problem { base: truth.clone(), ids: vec![ParamId::F], runs: &runs, options };
    let est = identify(&problem, &[0.3], &|_, _, _| {}).unwrap();
    println!("{:#?}", est.starts);
    assert_eq!(est.starts.len(), 3);
    assert!(est.starts_agree);
    assert!(est.starts.iter().all(|s| (s.values[0] - est.params[0].value).abs() < 1e-3));
    assert_eq!(est.starts.iter().filter(|s| s.initial[0] == 0.3).count(), 1);
}

/// A parameter the runs do not excite (the casters' swivel damping on a
/// straight run without turns) is reported as not determined.
#[test]
fn a_parameter_without_effect_is_not_determined() {
    let truth = truth();
    let runs = prepared(&GeneratorOptions::default(), &["IN1"], &truth);
    let options = IdentifyOptions { starts: 1, ..IdentifyOptions::default() };
    let problem = Problem { base: truth.clone(), ids: vec![ParamId::F, ParamId::SwivelDamping], runs: &runs, options };
    let est = identify(&problem, &[0.45, 0.01], &|_, _, _| {}).unwrap();
    println!("{:#?}", est.identifiability);
    assert_eq!(est.params[1].determined, Determination::Not);
    assert!(est.identifiability.undetermined.contains(&"swivel_damping".to_string()));
    assert!(est.identifiability.fisher_condition > 1e8);
    assert!(est.identifiability.weakest_direction[1].abs() > 0.99);
}

/// Fitting the start pose absorbs a rigid error of the measured run
/// (a turn of 3 mrad about a point and a 2 mm shift): the residuals with
/// the start fitted vanish, those without do not.
#[test]
fn fitted_start_pose_absorbs_a_rigid_error() {
    let truth = truth();
    let mut runs = prepared(&noise_free(), &["IN3"], &truth);
    let run = &mut runs[0];
    let (s, c) = 0.003_f64.sin_cos();
    for k in 0..run.run.t.len() {
        let (x, y) = (run.run.x[k] - 0.4, run.run.y[k] + 0.2);
        run.run.x[k] = 0.4 + c * x - s * y + 0.002;
        run.run.y[k] = -0.2 + s * x + c * y - 0.001;
        run.run.phi[k] += 0.003;
    }
    let plain = run.residuals(&truth, 1e-3, 1.0).unwrap();
    let aligned = run.aligned_residuals(&truth, 1e-3, 1.0).unwrap();
    let max = |r: &[f64]| r.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    assert!(max(&plain) > 2e-3, "{}", max(&plain));
    assert!(max(&aligned) < 1e-6, "{}", max(&aligned));
}
