//! The identification pipeline on synthetic runs: calibration, recovery of
//! the parameters from noise-free data, validation, sensitivity, monitoring.

use recell_dyn::calibration::run_in_mir_frame;
use recell_dyn::generate::{Fault, FaultKind, GeneratorOptions, SCENARIOS, calibration_points, generate_run};
use recell_dyn::identify::{IdentifyOptions, PreparedRun, Problem, identify, validate};
use recell_dyn::monitor::{MonitorOptions, monitor};
use recell_dyn::sensitivity::{SensitivityOptions, sensitivity};
use recell_dyn::{BaseModel, BaseParams, ParamId};
use recell_kin::rnea::ArmInertials;
use recell_kin::ur5e;

/// Table 3.6's identified values as the "true" robot.
fn truth() -> BaseParams {
    let mut p = BaseParams::bundled("mir250").unwrap();
    p.set(ParamId::F, 0.48);
    p.set(ParamId::FA, 0.50);
    p.set(ParamId::CurrentKi, 5.5);
    p.set(ParamId::RotorMass, 1.62);
    p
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
        options: IdentifyOptions::default(),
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
