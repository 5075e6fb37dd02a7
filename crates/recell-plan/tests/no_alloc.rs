//! A random list-scheduling run allocates nothing once its buffers exist.

use recell_plan::bundled::bolt;
use recell_plan::random::{RandomScheduler, run_rng};
use recell_plan::sgs::Builder;

#[global_allocator]
static GLOBAL: recell_testkit::CountingAllocator = recell_testkit::CountingAllocator;

#[test]
fn random_runs_and_decodes_do_not_allocate() {
    let inst = bolt();
    let mut sched = RandomScheduler::new(&inst);
    let mut rngs: Vec<_> = (0..100).map(|k| run_rng(5, k)).collect();
    // Warm-up: zone interval lists reach their size.
    for k in 0..100 {
        sched.run(&inst, &mut run_rng(5, 1000 + k));
    }
    let (order, assignment) = sched.builder().genome(inst.tasks.len());
    let mut builder = Builder::new(&inst);
    builder.decode(&inst, &order, &assignment);
    let before = recell_testkit::allocations();
    let mut total = 0.0;
    for rng in rngs.iter_mut() {
        total += sched.run(&inst, rng);
        total += builder.decode(&inst, &order, &assignment);
    }
    let after = recell_testkit::allocations();
    assert!(total > 0.0);
    assert_eq!(after - before, 0, "allocations in the hot loop");
}
