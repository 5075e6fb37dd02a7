//! Planning benchmarks: random list schedules per second on one core (the
//! dissertation's method), one decode of a fixed genome, the optimiser's
//! default budget on the Bolt instance, and random runs on a 1000-task pack.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use recell_plan::bundled::bolt;
use recell_plan::generate::{SyntheticSpec, synthetic};
use recell_plan::random::{RandomScheduler, run_rng};
use recell_plan::sgs::Builder;
use recell_plan::{Instance, OptimizeOptions, optimize};

fn bench(c: &mut Criterion) {
    let inst = bolt();
    let mut g = c.benchmark_group("bolt");
    g.throughput(Throughput::Elements(1));
    let mut sched = RandomScheduler::new(&inst);
    let mut run = 0u64;
    g.bench_function("random_schedule_one_core", |b| {
        b.iter(|| {
            run += 1;
            black_box(sched.run(&inst, &mut run_rng(1, run)))
        })
    });
    sched.run(&inst, &mut run_rng(1, 0));
    let (order, assignment) = sched.builder().genome(inst.tasks.len());
    let mut builder = Builder::new(&inst);
    g.bench_function("decode_genome", |b| b.iter(|| black_box(builder.decode(&inst, &order, &assignment))));
    g.sample_size(10);
    let opts = OptimizeOptions { time_limit: None, ..OptimizeOptions::default() };
    g.bench_function("optimize_default_budget", |b| b.iter(|| black_box(optimize(&inst, &opts).best.makespan_s)));
    g.finish();

    let (t, cell) = synthetic(&SyntheticSpec::new(1000, 3, 4, 7));
    let big = Instance::new(&t, &cell).unwrap();
    let mut g = c.benchmark_group("synthetic_1000_tasks_3h_4r");
    g.throughput(Throughput::Elements(1));
    let mut sched = RandomScheduler::new(&big);
    g.bench_function("random_schedule_one_core", |b| {
        b.iter(|| {
            run += 1;
            black_box(sched.run(&big, &mut run_rng(1, run)))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
