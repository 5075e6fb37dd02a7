//! One tick of the gaze-following controller (FK, Jacobian, damped solve,
//! limits) on the UR5 with the RG2, beside its peer in the same run: the
//! bare recell-kin FK + Jacobian + DLS it is built on.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Point3, Vector6};
use recell_gaze::controller::ur5_home_q;
use recell_gaze::{FollowerConfig, GazeFollower, GazeInput, MovingMean, OneEuro, OneEuroParams};
use recell_kin::{ChainData, DampingSchedule, Jacobian, dls_solve, forward_kinematics, tcp_jacobian};

fn benches(c: &mut Criterion) {
    let chain = recell_kin::ur5().with_tool(recell_kin::catalog::rg2_tool());
    let mut follower = GazeFollower::new(chain.clone(), FollowerConfig::default()).unwrap();
    let mut q = ur5_home_q();
    q[0] += 0.2;
    let target = GazeInput::Point(Point3::new(-0.6, 0.2, 0.3));
    let dt = 1.0 / 125.0;
    c.bench_function("gaze/follower_step", |b| b.iter(|| black_box(follower.step(black_box(&q), target, dt))));

    let mut data = ChainData::new(&chain);
    let mut jac = Jacobian::zeros();
    let mut qdot = [0.0; 6];
    let twist = Vector6::new(0.1, -0.05, 0.0, 0.0, 0.0, 0.0);
    c.bench_function("gaze/peer_fk+jacobian+dls", |b| {
        b.iter(|| {
            forward_kinematics(&chain, &mut data, black_box(&q)).unwrap();
            tcp_jacobian(&chain, &data, &mut jac).unwrap();
            dls_solve(&jac, 6, black_box(&twist), DampingSchedule::default(), &mut qdot);
            black_box(&qdot);
        })
    });

    let mut mean = MovingMean::new(10, 1.0).unwrap();
    let mut euro =
        OneEuro::new(OneEuroParams { min_cutoff_hz: 1.0, beta: 0.1, d_cutoff_hz: 1.0, reset_gap_s: 1.0 }).unwrap();
    let mut t = 0.0;
    c.bench_function("gaze/filter_mean10", |b| {
        b.iter(|| {
            t += 0.04;
            black_box(mean.filter(t, black_box(nalgebra::Vector2::new(0.1, 0.2))))
        })
    });
    c.bench_function("gaze/filter_one_euro", |b| {
        b.iter(|| {
            t += 0.04;
            black_box(euro.filter(t, black_box(nalgebra::Vector2::new(0.1, 0.2))))
        })
    });
}

criterion_group!(gaze, benches);
criterion_main!(gaze);
