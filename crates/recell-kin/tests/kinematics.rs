//! Kinematics checks: Jacobians against finite differences, URDF against DH,
//! IK convergence and failure (FK against the independent `k` crate is in
//! `k_peer.rs`).

mod common;

use common::{data_file, random_q};
use nalgebra::{Isometry3, Point3, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use recell_core::frames::rotation_error;
use recell_kin::urdf::chain_from_urdf_file;
use recell_kin::{Chain, ChainData, Jacobian, ResolvedRateIk, Robot, forward_kinematics, point_jacobian, tcp_jacobian};

fn tcp(chain: &Chain, q: &[f64]) -> Isometry3<f64> {
    let mut data = ChainData::new(chain);
    forward_kinematics(chain, &mut data, q).unwrap();
    data.base_from_tcp()
}

/// Central differences of the TCP pose: linear velocity and the rotation
/// vector of the relative rotation, per joint.
fn check_jacobian(chain: &Chain, rng: &mut ChaCha8Rng) {
    let h = 1e-6;
    for _ in 0..50 {
        let q = random_q(chain, rng);
        let mut data = ChainData::new(chain);
        forward_kinematics(chain, &mut data, &q).unwrap();
        let mut jac = Jacobian::zeros();
        tcp_jacobian(chain, &data, &mut jac).unwrap();
        for c in 0..chain.dof() {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[c] += h;
            qm[c] -= h;
            let (tp, tm) = (tcp(chain, &qp), tcp(chain, &qm));
            let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            let w = rotation_error(&tp.rotation, &tm.rotation) / (2.0 * h);
            let col = jac.column(c);
            let numeric = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
            assert!((col - numeric).norm() < 1e-7, "{} column {c}: analytic {col} numeric {numeric}", chain.name);
        }
        for c in chain.dof()..recell_kin::MAX_DOF {
            assert_eq!(jac.column(c).norm(), 0.0);
        }
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for robot in Robot::ALL {
        check_jacobian(&robot.chain(), &mut rng);
    }
    check_jacobian(&recell_kin::fr3().lock(7, 0.0).unwrap(), &mut rng);
    check_jacobian(&recell_kin::fr3().lock(3, 0.3).unwrap(), &mut rng);
    let urdf = chain_from_urdf_file(&data_file("fr3.urdf"), None, None).unwrap();
    check_jacobian(&urdf, &mut rng);
}

#[test]
fn point_jacobian_at_a_point_fixed_to_a_link() {
    let chain = recell_kin::fr3();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let point_in_link4 = Point3::new(0.05, -0.02, 0.1);
    for _ in 0..20 {
        let q = random_q(&chain, &mut rng);
        let mut data = ChainData::new(&chain);
        forward_kinematics(&chain, &mut data, &q).unwrap();
        let p = data.point_in_base(4, &point_in_link4);
        let mut jac = Jacobian::zeros();
        point_jacobian(&chain, &data, 4, &p, &mut jac).unwrap();
        for c in 0..7 {
            let mut qp = q.clone();
            qp[c] += 1e-6;
            let mut dp = ChainData::new(&chain);
            forward_kinematics(&chain, &mut dp, &qp).unwrap();
            let v = (dp.point_in_base(4, &point_in_link4) - p) / 1e-6;
            assert!((jac.fixed_view::<3, 1>(0, c) - v).norm() < 1e-5);
            if c >= 4 {
                assert_eq!(jac.column(c).norm(), 0.0, "joints after link 4 do not move it");
            }
        }
    }
}

#[test]
fn locked_chain_equals_full_chain_with_that_value() {
    let full = recell_kin::fr3();
    let reduced = full.lock(3, 0.25).unwrap();
    assert_eq!(reduced.dof(), 6);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..20 {
        let q6 = random_q(&reduced, &mut rng);
        let mut q7 = q6.clone();
        q7.insert(2, 0.25);
        let a = tcp(&reduced, &q6);
        let b = tcp(&full, &q7);
        assert!((a.to_homogeneous() - b.to_homogeneous()).norm() < 1e-12);
    }
    assert!(full.lock(8, 0.0).is_err());
    assert!(full.lock(4, 0.0).is_err(), "0 is outside joint 4's limits");
    assert!(reduced.lock(3, 0.0).is_err(), "already locked");
}

#[test]
fn urdf_and_dh_give_the_same_fk() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for (file, robot) in [("fr3.urdf", Robot::Fr3), ("ur5.urdf", Robot::Ur5), ("ur5e.urdf", Robot::Ur5e)] {
        let urdf = chain_from_urdf_file(&data_file(file), None, None).unwrap();
        let dh = robot.chain();
        assert_eq!(urdf.dof(), dh.dof());
        for _ in 0..100 {
            let q = random_q(&dh, &mut rng);
            let a = tcp(&urdf, &q);
            // The URDF ends at the flange; the DH chain may carry a tool.
            let mut data = ChainData::new(&dh);
            forward_kinematics(&dh, &mut data, &q).unwrap();
            let b = data.base_from_flange();
            assert!((a.to_homogeneous() - b.to_homogeneous()).norm() < 1e-9, "{file}");
        }
    }
}

#[test]
fn ik_converges_to_reachable_pose_and_fails_on_unreachable() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let ik = ResolvedRateIk::default();
    for robot in Robot::ALL {
        let chain = robot.chain();
        let home = robot.home();
        let mut converged = 0;
        for _ in 0..20 {
            // A reachable target: FK of a configuration near home.
            let q_goal: Vec<f64> = home.iter().map(|q| q + rng.random_range(-0.4..0.4)).collect();
            let mut q_goal = q_goal;
            chain.clamp_q(&mut q_goal);
            let target = tcp(&chain, &q_goal);
            let sol = ik.solve(&chain, &home, &target).unwrap();
            if sol.converged {
                converged += 1;
                let reached = tcp(&chain, &sol.q);
                assert!((reached.translation.vector - target.translation.vector).norm() < 1e-5);
                assert!(reached.rotation.angle_to(&target.rotation) < 1e-5);
            }
        }
        assert!(converged >= 18, "{}: only {converged}/20 converged", robot.name());
        // 3 m away is beyond every arm's reach.
        let far = Isometry3::translation(3.0, 0.0, 0.5);
        let sol = ik.solve(&chain, &home, &far).unwrap();
        assert!(!sol.converged);
        assert!(sol.position_error > 1.5);
        assert!(sol.q.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn velocity_step_respects_limits() {
    let chain = recell_kin::fr3();
    let ik = ResolvedRateIk::default();
    let mut data = ChainData::new(&chain);
    let home = Robot::Fr3.home();
    forward_kinematics(&chain, &mut data, &home).unwrap();
    let mut jac = Jacobian::zeros();
    let mut qdot = [0.0; 7];
    // A far target asks for huge speeds: they must be scaled to the limits.
    let target = Isometry3::translation(0.9, 0.5, 0.2) * data.base_from_tcp();
    ik.velocity(&chain, &data, &mut jac, &target, &Vector6::zeros(), &mut qdot).unwrap();
    for (v, l) in qdot.iter().zip(chain.free_limits()) {
        assert!(v.abs() <= l.velocity + 1e-12);
    }
    assert!(qdot.iter().any(|v| v.abs() > 0.1));
}

#[test]
fn bad_joint_vectors_are_rejected() {
    let chain = recell_kin::ur5();
    let mut data = ChainData::new(&chain);
    assert!(forward_kinematics(&chain, &mut data, &[0.0; 5]).is_err());
    assert!(forward_kinematics(&chain, &mut data, &[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0]).is_err());
    assert!(chain.check_q(&[7.0, 0.0, 0.0, 0.0, 0.0, 0.0], true).is_err());
    assert!(chain.check_q(&[7.0, 0.0, 0.0, 0.0, 0.0, 0.0], false).is_ok());
    let _ = Vector3::<f64>::zeros();
}
