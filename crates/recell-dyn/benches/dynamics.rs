//! Simulating 10 s of MiR250 motion with the UR5e attached and swinging
//! (1 ms RK4 step), and one derivative evaluation of the base model.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use recell_core::planar::PlanarTwist;
use recell_dyn::generate::arm_pose;
use recell_dyn::sim::{ArmSeries, Inputs, RunOptions, VelocitySeries, simulate, simulate_poses};
use recell_dyn::{ArmLoad, BaseModel, BaseParams, Diagnostics};
use recell_kin::rnea::ArmInertials;
use recell_kin::ur5e;

fn inputs(model: &BaseModel) -> Inputs {
    // Straight 1 m/s, a 1.25 m-radius curve, straight, stop: 10 s.
    let t = vec![0.0, 0.5, 0.8, 2.0, 2.2, 4.0, 4.2, 9.0, 9.5, 10.0];
    let v = vec![0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0];
    let w = vec![0.0, 0.0, 0.0, 0.0, 0.8, 0.8, 0.0, 0.0, 0.0, 0.0];
    let rate = 125.0;
    let ts: Vec<f64> = (0..=(10.0 * rate) as usize).map(|k| k as f64 / rate).collect();
    let q: Vec<Vec<f64>> = ts.iter().map(|&t| arm_pose(t).to_vec()).collect();
    let arm = ArmSeries::from_trajectory(model, &ur5e(), &ArmInertials::ur5e(), &ts, &q).unwrap();
    Inputs { velocity: VelocitySeries::new(t, v, w).unwrap(), arm: Some(arm) }
}

fn bench(c: &mut Criterion) {
    let model = BaseModel::new(BaseParams::bundled("mir250").unwrap()).unwrap();
    let inputs = inputs(&model);
    let state0 = model.initial_state(0.0, 0.0, 0.0);
    let mut group = c.benchmark_group("mir250");
    group.sample_size(10);
    group.bench_function("simulate_10s_with_arm_dt1ms", |b| {
        b.iter(|| black_box(simulate_poses(&model, &inputs, state0, 0.0, 1e-3, 10.0).unwrap().len()))
    });
    group.bench_function("simulate_10s_with_arm_dt1ms_logged", |b| {
        b.iter(|| {
            black_box(
                simulate(&model, &inputs, state0, 0.0, RunOptions { dt: 1e-3, log_every: 10, t_end: 10.0 })
                    .unwrap()
                    .len(),
            )
        })
    });
    group.finish();
    let mut state = state0;
    state[3] = 1.0;
    state[6] = 10.0;
    state[7] = 10.0;
    let mut diag = Diagnostics::default();
    let arm = inputs.arm.as_ref().map_or(ArmLoad::NONE, |a| a.at(3.0));
    c.bench_function("base_derivative", |b| {
        b.iter(|| {
            black_box(model.derivative(
                black_box(&state),
                PlanarTwist { v_m_s: 1.0, omega_rad_s: 0.2 },
                &arm,
                &mut diag,
            ))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
