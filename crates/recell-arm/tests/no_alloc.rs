//! After construction a full safety tick (controller and supervisor)
//! allocates nothing, including when new skeletons arrive and the
//! supervisor's log wraps around.

mod common;

#[global_allocator]
static GLOBAL: recell_testkit::CountingAllocator = recell_testkit::CountingAllocator;

#[test]
fn safety_tick_allocates_nothing() {
    let mut f = common::fixture(64);
    let before = recell_testkit::allocations();
    let mut moved = 0.0;
    for k in 0..2000 {
        let now = k as f64 * 1e-3;
        // A new skeleton every 33 ticks, the arm approaching.
        if k % 33 == 0 {
            f.operator.time_s = now;
            for c in f.operator.capsules.iter_mut().skip(2).take(3) {
                c.a.x -= 0.002;
                c.b.x -= 0.002;
            }
        }
        let (cmd, _) = common::safety_tick(&mut f, now);
        for (q, v) in f.q.iter_mut().zip(cmd.qdot()) {
            *q += v * 1e-3;
            moved += v.abs();
        }
    }
    let after = recell_testkit::allocations();
    assert_eq!(after - before, 0, "the safety tick allocated");
    assert!(moved > 0.0);
    assert_eq!(f.sup.decisions().count(), 64);
    // The log keeps the newest decisions in order.
    let times: Vec<f64> = f.sup.decisions().map(|d| d.time_s).collect();
    assert!(times.windows(2).all(|w| w[0] < w[1]));
    assert!((times[63] - 1.999).abs() < 1e-9);
}

#[test]
fn a_tick_with_other_people_allocates_nothing() {
    let mut f = common::fixture(64);
    // Two more people: one behind the operator, one beside the arm.
    for shift in [nalgebra::Vector3::new(0.5, 0.0, 0.0), nalgebra::Vector3::new(-0.4, 0.6, 0.0)] {
        let mut p = f.operator;
        for c in p.capsules.iter_mut() {
            c.a += shift;
            c.b += shift;
        }
        f.others.push(p);
    }
    let before = recell_testkit::allocations();
    for k in 0..2000 {
        let now = k as f64 * 1e-3;
        if k % 33 == 0 {
            f.operator.time_s = now;
            for p in f.others.iter_mut() {
                p.time_s = now;
                for c in p.capsules.iter_mut() {
                    c.a.y -= 0.002;
                    c.b.y -= 0.002;
                }
            }
        }
        let (cmd, _) = common::safety_tick(&mut f, now);
        for (q, v) in f.q.iter_mut().zip(cmd.qdot()) {
            *q += v * 1e-3;
        }
    }
    assert_eq!(recell_testkit::allocations() - before, 0, "the safety tick allocated");
    // The person beside the arm is the nearest for some group.
    assert!(f.ctl.operator_minima().iter().any(|m| m.valid && m.body == 2), "{:?}", f.ctl.operator_minima());
}
