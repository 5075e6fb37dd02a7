//! The base supervisor's guard allocates nothing per tick (counting
//! allocator), on the fast path, through the supervisor, and on stale data;
//! nor do the sensor updates of a tick.

use nalgebra::Point2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use recell_arm::SupervisorParams;
use recell_nav::{PersonEstimate, PlanarTwist, Pose2};
use recell_sim::safety::BaseGuard;
use recell_sim::sensor::{Sensor, SensorSpec};

#[global_allocator]
static GLOBAL: recell_testkit::CountingAllocator = recell_testkit::CountingAllocator;

#[test]
fn guard_ticks_allocate_nothing() {
    // A clone too: its supervisor's decision log keeps the full capacity.
    let mut fast = BaseGuard::new(SupervisorParams::default(), 0.32, vec![0.36, 0.3], "test").unwrap();
    let mut full = fast.clone();
    full.consult_every_tick = true;
    let before = recell_testkit::allocations();
    for k in 0..3000 {
        let t = k as f64 / 60.0;
        let sample = (t * 30.0).floor() / 30.0;
        let walker = PersonEstimate { position: Point2::new(5.0 - 0.7 * sample, 0.1), sampled_at_s: sample };
        let stander = PersonEstimate { position: Point2::new(1.0, -2.0), sampled_at_s: sample };
        let people = if k % 200 == 199 { [None, Some(stander)] } else { [Some(walker), Some(stander)] };
        let pose = Pose2::new(0.001 * k as f64, 0.0, 0.01 * (k % 50) as f64);
        let cmd = PlanarTwist { v_m_s: 0.3, omega_rad_s: 0.2 };
        std::hint::black_box(fast.guard(t + 0.06, Some(&pose), &people, cmd));
        std::hint::black_box(full.guard(t + 0.06, Some(&pose), &people, cmd));
    }
    assert_eq!(recell_testkit::allocations() - before, 0);
    assert!(full.supervisor().protective_stops() > 0 && fast.fast_passes() > 0);
}

#[test]
fn sensor_updates_allocate_nothing() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut pose = Sensor::<Pose2>::new(SensorSpec::slam_pose()).unwrap();
    let mut person = Sensor::<Point2<f64>>::new(SensorSpec::kinect_skeleton()).unwrap();
    let before = recell_testkit::allocations();
    let mut delivered = 0;
    for k in 0..3000 {
        let t = k as f64 / 60.0;
        person.update(t, &Point2::new(5.0 - 0.01 * k as f64, 0.0), &mut rng);
        pose.update(t, &Pose2::new(0.001 * k as f64, 0.0, 0.1), &mut rng);
        delivered += usize::from(person.latest(t).is_some() && pose.latest(t).is_some());
    }
    assert_eq!(recell_testkit::allocations() - before, 0);
    assert!(delivered > 2900, "{delivered}");
}
