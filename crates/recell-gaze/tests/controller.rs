//! The gaze-following controller on the simulated UR5: stops within 40 mm,
//! goes home when the gaze leaves the workspace, stops on stale data, and
//! never exceeds 0.35 m/s or a joint limit (property test over random gaze
//! streams).

use nalgebra::Point3;
use proptest::prelude::*;
use recell_gaze::controller::{DOF, ur5_home_q};
use recell_gaze::{FollowerConfig, GazeFollower, GazeInput, Mode, SimUr5};
use recell_kin::{Chain, ChainData, Jacobian, forward_kinematics, tcp_jacobian};

const DT: f64 = 1.0 / 125.0;

fn ur5_rg2() -> Chain {
    recell_kin::ur5().with_tool(recell_kin::catalog::rg2_tool())
}

fn tcp_of(chain: &Chain, q: &[f64; DOF]) -> Point3<f64> {
    let mut data = ChainData::new(chain);
    forward_kinematics(chain, &mut data, q).unwrap();
    Point3::from(data.base_from_tcp_matrix().translation.vector)
}

#[test]
fn stops_within_40_mm_of_a_fixed_gaze_point() {
    let chain = ur5_rg2();
    let mut follower = GazeFollower::new(chain.clone(), FollowerConfig::default()).unwrap();
    let mut arm = SimUr5::new(&chain, ur5_home_q());
    let target = Point3::new(-0.65, -0.2, follower.work_z());
    let mut held_at = None;
    for k in 0..(10.0 / DT) as usize {
        let out = follower.step(arm.q(), GazeInput::Point(target), DT);
        arm.step(&out.qdot, DT);
        if out.mode == Mode::Holding && held_at.is_none() {
            held_at = Some(k);
        }
    }
    assert!(held_at.is_some(), "never reached the stop volume");
    let tcp = tcp_of(&chain, arm.q());
    let d = (tcp - target).norm();
    assert!(d <= 0.04 && d > 0.03, "stopped {d} m from the target");
    assert_eq!(follower.mode(), Mode::Holding);
    // At rest: the last command is (numerically) zero.
    let out = follower.step(arm.q(), GazeInput::Point(target), DT);
    assert!(out.tcp_speed_m_s < 1e-6, "{}", out.tcp_speed_m_s);
    // The TCP kept the work height.
    assert!((tcp.z - follower.work_z()).abs() < 2e-3, "{}", tcp.z);
}

#[test]
fn a_gaze_point_beyond_reach_is_followed_to_the_reach_at_the_work_height() {
    // Inside the 1 m workspace sphere but 0.90 m from the shoulder
    // horizontally: without the reach limit the TCP rose by 0.3–0.45 m
    // there (docs/gaze.md, "Fixations reached").
    let chain = ur5_rg2();
    let mut follower = GazeFollower::new(chain.clone(), FollowerConfig::default()).unwrap();
    let mut arm = SimUr5::new(&chain, ur5_home_q());
    let s = follower.shoulder();
    for angle_deg in [165.0_f64, 195.0, 210.0] {
        let a = angle_deg.to_radians();
        let target = Point3::new(s.x + 0.9 * a.cos(), s.y + 0.9 * a.sin(), follower.work_z());
        assert!(follower.in_workspace(&target));
        let reachable = follower.within_reach(&target);
        assert!(((reachable.x - s.x).hypot(reachable.y - s.y) - 0.80).abs() < 1e-9);
        let mut worst_z = 0.0_f64;
        for _ in 0..(6.0 / DT) as usize {
            let out = follower.step(arm.q(), GazeInput::Point(target), DT);
            arm.step(&out.qdot, DT);
            worst_z = worst_z.max((out.tcp.z - follower.work_z()).abs());
        }
        let tcp = tcp_of(&chain, arm.q());
        assert_eq!(follower.mode(), Mode::Holding, "{angle_deg}°");
        assert!((tcp - reachable).norm() <= 0.04, "{angle_deg}°: {} m from the reach point", (tcp - reachable).norm());
        eprintln!("{angle_deg}°: work height kept within {worst_z:.4} m");
        assert!(worst_z < 0.025, "{angle_deg}°: the work height was lost by {worst_z} m");
    }
}

#[test]
fn goes_home_when_the_gaze_leaves_the_workspace() {
    let chain = ur5_rg2();
    let mut follower = GazeFollower::new(chain.clone(), FollowerConfig::default()).unwrap();
    let mut arm = SimUr5::new(&chain, ur5_home_q());
    let inside = Point3::new(-0.7, 0.25, follower.work_z());
    for _ in 0..(4.0 / DT) as usize {
        let out = follower.step(arm.q(), GazeInput::Point(inside), DT);
        arm.step(&out.qdot, DT);
    }
    let away_from_home = arm.q().iter().zip(ur5_home_q()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(away_from_home > 0.2, "{away_from_home}");
    // The operator looks at a point 1.6 m away: outside the 1 m sphere.
    let outside = Point3::new(-1.6, 0.0, follower.work_z());
    assert!(!follower.in_workspace(&outside));
    let mut saw_homing = false;
    for _ in 0..(8.0 / DT) as usize {
        let out = follower.step(arm.q(), GazeInput::Point(outside), DT);
        saw_homing |= out.mode == Mode::Homing;
        arm.step(&out.qdot, DT);
    }
    assert!(saw_homing);
    assert_eq!(follower.mode(), Mode::Waiting);
    for (a, b) in arm.q().iter().zip(ur5_home_q()) {
        assert!((a - b).abs() <= 0.01, "{:?}", arm.q());
    }
    // Looking off the plane also sends it home, and from home it waits.
    let out = follower.step(arm.q(), GazeInput::Away, DT);
    assert_eq!(out.mode, Mode::Waiting);
}

#[test]
fn stale_gaze_stops_the_arm() {
    let chain = ur5_rg2();
    let config = FollowerConfig::default();
    let mut follower = GazeFollower::new(chain.clone(), config).unwrap();
    let mut arm = SimUr5::new(&chain, ur5_home_q());
    let target = Point3::new(-0.75, -0.25, follower.work_z());
    let mut speed = 0.0;
    for _ in 0..(0.8 / DT) as usize {
        let out = follower.step(arm.q(), GazeInput::Point(target), DT);
        arm.step(&out.qdot, DT);
        speed = out.tcp_speed_m_s;
    }
    assert!(speed > 0.2, "{speed}");
    let mut ticks = 0;
    loop {
        let out = follower.step(arm.q(), GazeInput::Stale, DT);
        arm.step(&out.qdot, DT);
        assert_eq!(out.mode, Mode::Stopped);
        ticks += 1;
        if out.qdot.iter().all(|v| *v == 0.0) {
            break;
        }
        assert!(ticks < 125, "still moving after 1 s of stale data");
    }
    // A non-finite joint reading stops it too.
    let mut q = *arm.q();
    q[2] = f64::NAN;
    let out = follower.step(&q, GazeInput::Point(target), DT);
    assert_eq!(out.qdot, [0.0; DOF]);
}

#[test]
fn bad_configurations_are_rejected() {
    let chain = ur5_rg2();
    let bad_speed = FollowerConfig { max_tcp_speed_m_s: 0.0, ..FollowerConfig::default() };
    assert!(GazeFollower::new(chain.clone(), bad_speed).is_err());
    let mut q_max = [f64::INFINITY; DOF];
    q_max[0] = -3.5; // home q1 = −π is above it
    assert!(GazeFollower::new(chain.clone(), FollowerConfig { q_max, ..FollowerConfig::default() }).is_err());
    let fr3 = recell_kin::fr3();
    assert!(GazeFollower::new(fr3, FollowerConfig::default()).is_err());
}

#[derive(Debug, Clone)]
enum Event {
    Point(f64, f64, f64),
    Away,
    Stale,
}

fn event() -> impl Strategy<Value = Event> {
    prop_oneof![
        6 => (-1.6f64..0.4, -1.0f64..1.0, 0.0f64..0.6).prop_map(|(x, y, z)| Event::Point(x, y, z)),
        1 => Just(Event::Away),
        1 => Just(Event::Stale),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, .. ProptestConfig::default() })]

    /// Random gaze streams: points inside and outside the workspace held for
    /// random times, looks away, stale gaps. Soft joint limits close to home
    /// make the limits bind.
    #[test]
    fn never_exceeds_the_speed_cap_or_a_joint_limit(
        events in prop::collection::vec((event(), 5usize..200), 1..25),
        half_range in 0.3f64..1.2,
    ) {
        let chain = ur5_rg2();
        let home = ur5_home_q();
        let config = FollowerConfig {
            q_min: home.map(|h| h - half_range),
            q_max: home.map(|h| h + half_range),
            ..FollowerConfig::default()
        };
        let mut follower = GazeFollower::new(chain.clone(), config).unwrap();
        let (low, high) = follower.joint_limits();
        let mut arm = SimUr5::new(&chain, home);
        let mut data = ChainData::new(&chain);
        let mut jac = Jacobian::zeros();
        let mut previous = tcp_of(&chain, arm.q());
        for (event, ticks) in events {
            let input = match event {
                Event::Point(x, y, z) => GazeInput::Point(Point3::new(x, y, z)),
                Event::Away => GazeInput::Away,
                Event::Stale => GazeInput::Stale,
            };
            for _ in 0..ticks {
                let q_before = *arm.q();
                let out = follower.step(&q_before, input, DT);
                // The commanded TCP speed |J_v q̇| at the measured q.
                forward_kinematics(&chain, &mut data, &q_before).unwrap();
                tcp_jacobian(&chain, &data, &mut jac).unwrap();
                let mut v = nalgebra::Vector3::zeros();
                for (i, qd) in out.qdot.iter().enumerate() {
                    v += jac.fixed_view::<3, 1>(0, i) * *qd;
                }
                prop_assert!(v.norm() <= 0.35 * 0.99 + 1e-9, "commanded {} m/s", v.norm());
                arm.step(&out.qdot, DT);
                let tcp = tcp_of(&chain, arm.q());
                let actual = (tcp - previous).norm() / DT;
                prop_assert!(actual <= 0.35, "moved at {actual} m/s");
                previous = tcp;
                for i in 0..DOF {
                    prop_assert!(arm.q()[i] >= low[i] - 1e-12 && arm.q()[i] <= high[i] + 1e-12,
                        "joint {} at {} outside [{}, {}]", i + 1, arm.q()[i], low[i], high[i]);
                }
            }
        }
        prop_assert_eq!(arm.limit_hits(), 0);
    }
}
