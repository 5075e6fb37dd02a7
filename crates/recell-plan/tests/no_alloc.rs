//! A random list-scheduling run allocates nothing once its buffers exist.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use recell_plan::bundled::bolt;
use recell_plan::random::{RandomScheduler, run_rng};
use recell_plan::sgs::Builder;

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut total = 0.0;
    for rng in rngs.iter_mut() {
        total += sched.run(&inst, rng);
        total += builder.decode(&inst, &order, &assignment);
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(total > 0.0);
    assert_eq!(after - before, 0, "allocations in the hot loop");
}
