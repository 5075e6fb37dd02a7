//! RNEA against hand-derived two-link dynamics, energy conservation of a free
//! swing, the static base wrench, and no allocation in the hot path.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};
use recell_kin::rnea::{
    ArmInertials, BaseMotion, LinkInertia, RneaData, STANDARD_GRAVITY, forward_dynamics, kinetic_energy,
    potential_energy, rnea,
};
use recell_kin::{Chain, DhConvention, JointLimits, ur5e};

#[global_allocator]
static GLOBAL: recell_testkit::CountingAllocator = recell_testkit::CountingAllocator;

const L1: f64 = 0.7;
const L2: f64 = 0.5;
const LC1: f64 = 0.3;
const LC2: f64 = 0.2;
const M1: f64 = 3.0;
const M2: f64 = 2.0;
const I1: f64 = 0.12;
const I2: f64 = 0.05;

/// A planar two-link arm in the vertical x–z plane: standard DH rows with
/// α = 0, the base rotated +90° about x so both joint axes point along −y and
/// positive angles lift the links (height = l sin q).
fn two_link() -> (Chain, ArmInertials) {
    let limits = [JointLimits { lower: -10.0, upper: 10.0, velocity: 10.0 }; 2];
    let mut chain =
        Chain::from_dh("two-link", DhConvention::Standard, &[(L1, 0.0, 0.0), (L2, 0.0, 0.0)], &limits).unwrap();
    chain.base_from_root = IsometryMatrix3::from_parts(
        Translation3::identity(),
        Rotation3::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2),
    );
    // Links along their DH x axis, frame i at the distal end; inertia about
    // the joint axis (frame z) only.
    let link = |m: f64, l: f64, lc: f64, i: f64| LinkInertia {
        mass: m,
        com_in_link: Vector3::new(lc - l, 0.0, 0.0),
        inertia_at_com_in_link: Matrix3::new(i, 0.0, 0.0, 0.0, i, 0.0, 0.0, 0.0, i),
    };
    let inertials = ArmInertials {
        robot: "two-link".into(),
        source: "test".into(),
        links: vec![link(M1, L1, LC1, I1), link(M2, L2, LC2, I2)],
    };
    (chain, inertials)
}

/// The textbook two-link equations (Spong, Hutchinson, Vidyasagar §7.4).
fn hand_torques(q: [f64; 2], qd: [f64; 2], qdd: [f64; 2], g: f64) -> [f64; 2] {
    let (c2, s2) = (q[1].cos(), q[1].sin());
    let d11 = M1 * LC1 * LC1 + M2 * (L1 * L1 + LC2 * LC2 + 2.0 * L1 * LC2 * c2) + I1 + I2;
    let d12 = M2 * (LC2 * LC2 + L1 * LC2 * c2) + I2;
    let d22 = M2 * LC2 * LC2 + I2;
    let h = -M2 * L1 * LC2 * s2;
    let g1 = (M1 * LC1 + M2 * L1) * g * q[0].cos() + M2 * LC2 * g * (q[0] + q[1]).cos();
    let g2 = M2 * LC2 * g * (q[0] + q[1]).cos();
    [
        d11 * qdd[0] + d12 * qdd[1] + h * qd[1] * qd[1] + 2.0 * h * qd[0] * qd[1] + g1,
        d12 * qdd[0] + d22 * qdd[1] - h * qd[0] * qd[0] + g2,
    ]
}

#[test]
fn two_link_matches_hand_derivation() {
    let (chain, inertials) = two_link();
    let mut data = RneaData::new(&chain);
    let cases = [
        ([0.0, 0.0], [0.0, 0.0], [0.0, 0.0]),
        ([0.3, -0.7], [1.2, -0.4], [0.5, 2.0]),
        ([-1.1, 2.2], [-2.0, 3.0], [-1.5, 0.3]),
        ([2.5, 0.4], [0.0, 1.0], [0.0, 0.0]),
    ];
    for (q, qd, qdd) in cases {
        rnea(&chain, &inertials, &mut data, &q, &qd, &qdd, &BaseMotion::default()).unwrap();
        let expected = hand_torques(q, qd, qdd, STANDARD_GRAVITY);
        for (j, want) in expected.iter().enumerate() {
            assert!(
                (data.tau[j] - want).abs() < 1e-9,
                "q {q:?} qd {qd:?} qdd {qdd:?}: joint {} rnea {} hand {want}",
                j + 1,
                data.tau[j]
            );
        }
    }
}

#[test]
fn static_base_wrench_is_the_arm_weight() {
    let chain = ur5e();
    let arm = ArmInertials::ur5e();
    let mut data = RneaData::new(&chain);
    let q = [0.4, -1.2, 1.0, -0.5, 1.3, 0.2];
    rnea(&chain, &arm, &mut data, &q, &[0.0; 6], &[0.0; 6], &BaseMotion::default()).unwrap();
    let w = data.wrench_on_base;
    let m = arm.total_mass();
    assert!((w.force - Vector3::new(0.0, 0.0, -m * STANDARD_GRAVITY)).norm() < 1e-9);
    // The weight acts at the arm's centre of mass: torque = com × (−m g).
    let expected = data.arm_com_in_base.cross(&w.force);
    assert!((w.torque - expected).norm() < 1e-9, "{:?} vs {:?}", w.torque, expected);
    // The first joint turns about the vertical: gravity gives it no torque.
    assert!(data.tau[0].abs() < 1e-9);
}

#[test]
fn moving_base_wrench_balances_link_momentum() {
    // Newton for the whole arm: force of base on arm = Σ m_i a_ci − Σ m_i g.
    // Checked against finite differences of the centre of mass.
    let chain = ur5e();
    let arm = ArmInertials::ur5e();
    let mut data = RneaData::new(&chain);
    let q0 = [0.1, -1.0, 1.2, -0.3, 0.9, 0.0];
    let qd = [0.8, -0.5, 0.6, 1.0, -0.7, 0.4];
    let qdd = [0.3, 0.2, -0.4, 0.5, 0.1, -0.2];
    let at = |t: f64| -> [f64; 6] { std::array::from_fn(|i| q0[i] + qd[i] * t + 0.5 * qdd[i] * t * t) };
    let com = |data: &mut RneaData, t: f64| {
        rnea(&chain, &arm, data, &at(t), &[0.0; 6], &[0.0; 6], &BaseMotion::no_gravity()).unwrap();
        data.arm_com_in_base
    };
    let h = 1e-4;
    let acc = (com(&mut data, h) - 2.0 * com(&mut data, 0.0) + com(&mut data, -h)) / (h * h);
    rnea(&chain, &arm, &mut data, &q0, &qd, &qdd, &BaseMotion::default()).unwrap();
    let m = arm.total_mass();
    let expected = -(m * acc - m * Vector3::new(0.0, 0.0, -STANDARD_GRAVITY));
    assert!((data.wrench_on_base.force - expected).norm() < 1e-4, "{:?} vs {expected:?}", data.wrench_on_base.force);
}

#[test]
fn free_swing_conserves_energy() {
    let chain = ur5e();
    let arm = ArmInertials::ur5e();
    let mut data = RneaData::new(&chain);
    let g = Vector3::new(0.0, 0.0, -STANDARD_GRAVITY);
    let base = BaseMotion::default();
    let mut q = [0.0, -0.3, 0.5, -1.0, 0.7, 0.0];
    let mut qd = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0];
    let energy = |data: &mut RneaData, q: &[f64; 6], qd: &[f64; 6]| {
        kinetic_energy(&chain, &arm, data, q, qd).unwrap() + potential_energy(&chain, &arm, data, q, &g).unwrap()
    };
    let e0 = energy(&mut data, &q, &qd);
    let accel = |data: &mut RneaData, q: &[f64; 6], qd: &[f64; 6]| {
        let mut out = [0.0; 6];
        forward_dynamics(&chain, &arm, data, q, qd, &[0.0; 6], &base, &mut out).unwrap();
        out
    };
    // RK4, 1 ms, 1 s of free fall and swing.
    let dt = 1e-3;
    let mut max_drift: f64 = 0.0;
    for _ in 0..1000 {
        let k1v = accel(&mut data, &q, &qd);
        let k1q = qd;
        let q2: [f64; 6] = std::array::from_fn(|i| q[i] + 0.5 * dt * k1q[i]);
        let qd2: [f64; 6] = std::array::from_fn(|i| qd[i] + 0.5 * dt * k1v[i]);
        let k2v = accel(&mut data, &q2, &qd2);
        let q3: [f64; 6] = std::array::from_fn(|i| q[i] + 0.5 * dt * qd2[i]);
        let qd3: [f64; 6] = std::array::from_fn(|i| qd[i] + 0.5 * dt * k2v[i]);
        let k3v = accel(&mut data, &q3, &qd3);
        let q4: [f64; 6] = std::array::from_fn(|i| q[i] + dt * qd3[i]);
        let qd4: [f64; 6] = std::array::from_fn(|i| qd[i] + dt * k3v[i]);
        let k4v = accel(&mut data, &q4, &qd4);
        for i in 0..6 {
            q[i] += dt / 6.0 * (k1q[i] + 2.0 * qd2[i] + 2.0 * qd3[i] + qd4[i]);
            qd[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
        max_drift = max_drift.max((energy(&mut data, &q, &qd) - e0).abs());
    }
    // The arm has really moved (fallen), and energy is conserved to 1e-6 J.
    let ke = kinetic_energy(&chain, &arm, &mut data, &q, &qd).unwrap();
    assert!(ke > 1.0, "kinetic energy after the swing {ke}");
    assert!(max_drift < 1e-6, "energy drift {max_drift} J");
}

#[test]
fn rnea_allocates_nothing() {
    let chain = ur5e();
    let arm = ArmInertials::ur5e();
    let mut data = RneaData::new(&chain);
    let q = [0.1, -1.0, 1.2, -0.3, 0.9, 0.0];
    let qd = [0.8, -0.5, 0.6, 1.0, -0.7, 0.4];
    let qdd = [0.3, 0.2, -0.4, 0.5, 0.1, -0.2];
    let base = BaseMotion::default();
    rnea(&chain, &arm, &mut data, &q, &qd, &qdd, &base).unwrap();
    let before = recell_testkit::allocations();
    for _ in 0..100 {
        rnea(&chain, &arm, &mut data, &q, &qd, &qdd, &base).unwrap();
    }
    let mut out = [0.0; 6];
    forward_dynamics(&chain, &arm, &mut data, &q, &qd, &[0.0; 6], &base, &mut out).unwrap();
    assert_eq!(recell_testkit::allocations(), before);
}

#[test]
fn wrong_lengths_are_errors() {
    let chain = ur5e();
    let arm = ArmInertials::ur5e();
    let mut data = RneaData::new(&chain);
    let q = [0.0; 6];
    assert!(rnea(&chain, &arm, &mut data, &q, &[0.0; 5], &[0.0; 6], &BaseMotion::default()).is_err());
    assert!(rnea(&chain, &arm, &mut data, &q, &[0.0; 6], &[f64::NAN; 6], &BaseMotion::default()).is_err());
    let (two, _) = two_link();
    assert!(
        rnea(&two, &arm, &mut RneaData::new(&two), &[0.0; 2], &[0.0; 2], &[0.0; 2], &BaseMotion::default()).is_err()
    );
}
