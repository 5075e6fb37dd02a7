//! A simulation step (RK4, four model evaluations with the arm's load)
//! allocates nothing. Alone in its binary so no other test allocates meanwhile.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use recell_dyn::sim::{Inputs, Simulator, VelocitySeries};
use recell_dyn::{BaseModel, BaseParams};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Counts only on the test's own thread (the harness may allocate on its own).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.try_with(Cell::get).unwrap_or(false) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_step_allocates_nothing() {
    let m = BaseModel::new(BaseParams::bundled("mir250").unwrap()).unwrap();
    let t = vec![0.0, 1.0, 3.0, 4.0];
    let inputs = Inputs {
        velocity: VelocitySeries::new(t, vec![0.0, 1.0, 1.0, 0.0], vec![0.0, 0.3, 0.3, 0.0]).unwrap(),
        arm: None,
    };
    let mut sim = Simulator::new(m.clone(), m.initial_state(0.0, 0.0, 0.0), 0.0);
    sim.step(&inputs, 1e-3);
    let before = ALLOCS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    for _ in 0..1000 {
        sim.step(&inputs, 1e-3);
    }
    COUNTING.with(|c| c.set(false));
    assert_eq!(ALLOCS.load(Ordering::SeqCst), before);
}
