//! RNEA of the UR5e: joint torques and base wrench at a general state.

use criterion::{Criterion, criterion_group, criterion_main};
use recell_kin::rnea::{ArmInertials, BaseMotion, RneaData, rnea};
use recell_kin::ur5e;
use std::hint::black_box;

fn bench_rnea(c: &mut Criterion) {
    let chain = ur5e();
    let arm = ArmInertials::ur5e();
    let mut data = RneaData::new(&chain);
    let q = [0.1, -1.0, 1.2, -0.3, 0.9, 0.0];
    let qd = [0.8, -0.5, 0.6, 1.0, -0.7, 0.4];
    let qdd = [0.3, 0.2, -0.4, 0.5, 0.1, -0.2];
    let base = BaseMotion::default();
    c.bench_function("rnea_ur5e", |b| {
        b.iter(|| {
            rnea(&chain, &arm, &mut data, black_box(&q), black_box(&qd), black_box(&qdd), &base).unwrap();
            black_box(data.tau[0])
        })
    });
}

criterion_group!(benches, bench_rnea);
criterion_main!(benches);
