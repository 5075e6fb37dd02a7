//! A simulation step (RK4, four model evaluations with the arm's load)
//! allocates nothing. Alone in its binary so no other test allocates meanwhile.

use recell_dyn::sim::{Inputs, Simulator, VelocitySeries};
use recell_dyn::{BaseModel, BaseParams};

#[global_allocator]
static GLOBAL: recell_testkit::CountingAllocator = recell_testkit::CountingAllocator;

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
    let before = recell_testkit::allocations();
    for _ in 0..1000 {
        sim.step(&inputs, 1e-3);
    }
    assert_eq!(recell_testkit::allocations(), before);
}
