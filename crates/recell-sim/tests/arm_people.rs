//! Several people in the arm's distances: a second person walking into the
//! arm while the operator stands still is protected like the operator.

use recell_sim::arm::operator::{ReachMotion, WalkMotion};
use recell_sim::arm::scenario::OperatorSpec;
use recell_sim::arm::{ArmScenario, ContactKind, PersonSpec, run};

/// `franka-sim-b` with the operator standing still at the workstation and
/// a colleague walking from the side into the arm's working space.
fn walk_in(range_m: f64) -> ArmScenario {
    let mut s = ArmScenario::bundled("franka-sim-b").unwrap();
    let OperatorSpec::Reach(reach) = s.operator else { panic!("franka-sim-b has a reach") };
    s.operator = OperatorSpec::Reach(ReachMotion { start_s: 1e3, ..reach });
    s.others = vec![PersonSpec::Walk(WalkMotion {
        from_m: [0.45, -2.0, 1.0],
        to_m: [0.45, -0.05, 1.0],
        start_s: 2.0,
        speed_m_s: 1.2,
    })];
    s.others_range_m = range_m;
    s.max_time_s = 12.0;
    s
}

#[test]
fn a_second_person_walking_into_the_arm_makes_it_repel() {
    let protected = run(&walk_in(3.0), 1, None).unwrap().metrics;
    let ignored = run(&walk_in(1e-3), 1, None).unwrap().metrics;
    // Out of range, the arm does not react to the colleague at all.
    assert!(ignored.max_repulsion_m_s < 1e-3, "{}", ignored.max_repulsion_m_s);
    assert_eq!(ignored.protective_stops, 0);
    assert!(ignored.max_deviation_m < 1e-3, "{}", ignored.max_deviation_m);
    // In range, the arm repels (at up to its 0.5 m/s) and leaves its path.
    assert!(protected.max_repulsion_m_s > 0.4, "{}", protected.max_repulsion_m_s);
    assert!(protected.max_deviation_m > 0.1, "{}", protected.max_deviation_m);
    // The operator, standing still, stays far; the colleague, who walks on
    // into the arm, is kept farther than without protection.
    assert!(protected.person_min_distance_m[0] > 0.3);
    assert!(protected.person_min_distance_m[1] > ignored.person_min_distance_m[1] + 0.03);
}

/// `franka-sim-b` with the operator's hand held on the tool's way down and
/// an arm that barely repels; with or without its supervisor.
fn hand_in_the_way(supervisor: bool) -> ArmScenario {
    let mut s = ArmScenario::bundled("franka-sim-b").unwrap();
    let OperatorSpec::Reach(reach) = s.operator else { panic!("franka-sim-b has a reach") };
    s.operator = OperatorSpec::Reach(ReachMotion { target_m: [0.5, 0.15, 1.12], hold_s: 20.0, ..reach });
    s.supervisor_enabled = supervisor;
    s.pause_task_when_repelled = false;
    s.control.repulsion.v_max_m_s = 0.001;
    s.max_time_s = 12.0;
    s
}

#[test]
fn contacts_are_classified_by_who_closed_the_gap() {
    // The blind arm drives its tool into the held hand.
    let blind = run(&hand_in_the_way(false), 1, None).unwrap().metrics;
    assert_eq!(blind.contacts.len(), 1, "{:?}", blind.contacts);
    let c = blind.contacts[0];
    assert_eq!(c.kind, ContactKind::RobotApproaching);
    assert_eq!(c.person, 0);
    assert!(c.robot_speed_towards_m_s > 0.02 && c.robot_speed_towards_m_s < 0.5, "{c:?}");
    assert!(c.min_distance_m < 0.0 && c.end_s > c.start_s);
    assert_eq!(blind.contacts_robot_approaching, 1);
    // Its supervisor stops it first.
    let supervised = run(&hand_in_the_way(true), 1, None).unwrap().metrics;
    assert!(supervised.contacts.is_empty(), "{:?}", supervised.contacts);
    // The colleague who walks on into the retreating arm closed the gap.
    let walked = run(&walk_in(3.0), 1, None).unwrap().metrics;
    assert!(!walked.contacts.is_empty());
    for c in &walked.contacts {
        assert_eq!((c.kind, c.person), (ContactKind::PersonMovingIn, 1), "{c:?}");
        assert!(c.robot_speed_towards_m_s <= 0.005, "{c:?}");
    }
}
