//! One full safety tick of the arm: FK of the FR3's 15 spheres, distances to
//! 12 operator capsules and the table, 6 partial Jacobians with damped
//! solves, the control law, and the supervisor's SSM check. The budget is
//! 10 µs, against the 1 ms period of a 1 kHz arm controller.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

#[path = "../tests/common/mod.rs"]
#[allow(dead_code)]
mod common;

fn bench(c: &mut Criterion) {
    let mut f = common::fixture(4096);
    let mut g = c.benchmark_group("arm");
    let mut now = 0.0;
    g.bench_function("safety_tick (controller + supervisor)", |b| {
        b.iter(|| {
            now += 1e-3;
            f.operator.time_s = now;
            black_box(common::safety_tick(&mut f, now))
        })
    });
    // The parts, for comparison.
    let mut f = common::fixture(4096);
    g.bench_function("sense only (FK, 15 spheres x 12 capsules + table)", |b| {
        b.iter(|| {
            f.ctl.sense(black_box(&f.q), &f.operator).unwrap();
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
