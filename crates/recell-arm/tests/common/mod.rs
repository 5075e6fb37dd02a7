//! A safety tick's fixture shared by the allocation test and the benchmark.

use nalgebra::{Isometry3, Point3, Vector3, Vector6};
use recell_arm::{
    ArmCommand, ArmController, ArmInput, ControllerParams, Decision, SafetySupervisor, SphereModel, SupervisorParams,
};
use recell_core::distance_box::OrientedBox;
use recell_core::shapes::Capsule;
use recell_core::skeleton::{LIMB_COUNT, OperatorCapsules};
use recell_kin::{Robot, fr3};

/// Controller, supervisor, joints, target and an operator of 12 capsules.
pub struct Fixture {
    pub ctl: ArmController,
    pub sup: SafetySupervisor,
    pub q: Vec<f64>,
    pub operator: OperatorCapsules,
    /// Other people near the cell (none unless a test adds them).
    pub others: Vec<OperatorCapsules>,
    pub target: Isometry3<f64>,
}

/// The FR3 (q7 locked) at its ready pose with a table under the hand and an
/// operator standing 0.6 m in front, one arm reaching towards the hand.
pub fn fixture(log_capacity: usize) -> Fixture {
    let chain = fr3().lock(7, 0.0).unwrap();
    let spheres = SphereModel::fr3_default(&fr3()).unwrap();
    let table = OrientedBox::from_corners(Point3::new(0.3, -0.6, -0.9), Point3::new(1.1, 0.6, 0.0));
    let ctl =
        ArmController::new(chain, spheres, ControllerParams::default(), Isometry3::identity(), Some(table)).unwrap();
    let sup = SafetySupervisor::new(SupervisorParams { log_capacity, ..SupervisorParams::default() }).unwrap();
    let q = Robot::Fr3.home()[..6].to_vec();
    let mut operator = OperatorCapsules::none(0.0);
    let base = Point3::new(0.95, 0.0, 0.0);
    let limbs: [(Vector3<f64>, Vector3<f64>, f64); LIMB_COUNT] = [
        (Vector3::new(0.0, 0.0, 0.52), Vector3::new(0.0, 0.0, 0.68), 0.11),
        (Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.45), 0.17),
        (Vector3::new(0.0, -0.19, 0.42), Vector3::new(-0.2, -0.15, 0.3), 0.06),
        (Vector3::new(-0.2, -0.15, 0.3), Vector3::new(-0.4, -0.1, 0.3), 0.05),
        (Vector3::new(-0.4, -0.1, 0.3), Vector3::new(-0.5, -0.08, 0.3), 0.05),
        (Vector3::new(0.0, 0.19, 0.42), Vector3::new(0.0, 0.19, 0.12), 0.06),
        (Vector3::new(0.0, 0.19, 0.12), Vector3::new(0.0, 0.19, -0.14), 0.05),
        (Vector3::new(0.0, 0.19, -0.14), Vector3::new(0.0, 0.19, -0.29), 0.05),
        (Vector3::new(0.0, -0.1, -0.05), Vector3::new(0.0, -0.1, -0.5), 0.08),
        (Vector3::new(0.0, -0.1, -0.5), Vector3::new(0.0, -0.1, -0.92), 0.06),
        (Vector3::new(0.0, 0.1, -0.05), Vector3::new(0.0, 0.1, -0.5), 0.08),
        (Vector3::new(0.0, 0.1, -0.5), Vector3::new(0.0, 0.1, -0.92), 0.06),
    ];
    for (k, (a, b, r)) in limbs.iter().enumerate() {
        operator.capsules[k] = Capsule::new(base + a, base + b, *r);
        operator.valid[k] = true;
    }
    let mut f = Fixture { ctl, sup, q, operator, others: Vec::new(), target: Isometry3::identity() };
    f.ctl.sense(&f.q, &f.operator).unwrap();
    f.target = f.ctl.data().base_from_tcp();
    f.target.translation.vector += Vector3::new(0.1, -0.1, -0.1);
    f
}

/// One full safety tick at time `now_s`: FK of the 15 spheres, distances to
/// the 12 capsules and the table, the control law with 6 partial Jacobians
/// and damped solves, then the supervisor's SSM check.
pub fn safety_tick(f: &mut Fixture, now_s: f64) -> (ArmCommand, Decision) {
    let input = ArmInput {
        q: &f.q,
        target_in_base: f.target,
        feedforward_in_base: Vector6::zeros(),
        operator: &f.operator,
        others: &f.others,
    };
    let mut cmd = f.ctl.step(&input, 1e-3).unwrap();
    let d = f.sup.check_arm_people(&f.ctl, &f.operator, &f.others, now_s, &f.q, &mut cmd);
    (cmd, d)
}
