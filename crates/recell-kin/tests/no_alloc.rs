//! After construction, FK, Jacobians and the damped solve allocate nothing.

use nalgebra::{Point3, Vector6};
use recell_kin::{
    ChainData, DampingSchedule, Jacobian, ResolvedRateIk, Robot, dls_solve, forward_kinematics, point_jacobian,
    tcp_jacobian,
};

#[global_allocator]
static GLOBAL: recell_testkit::CountingAllocator = recell_testkit::CountingAllocator;

#[test]
fn hot_path_allocates_nothing() {
    for robot in Robot::ALL {
        let chain = robot.chain();
        let reduced = if robot == Robot::Fr3 { chain.lock(7, 0.0).unwrap() } else { chain.clone() };
        let mut data = ChainData::new(&reduced);
        let mut jac = Jacobian::zeros();
        let mut q = robot.home();
        q.truncate(reduced.dof());
        let mut qdot = vec![0.0; reduced.dof()];
        let ik = ResolvedRateIk::default();
        forward_kinematics(&reduced, &mut data, &q).unwrap();
        let target = data.base_from_tcp();
        let before = recell_testkit::allocations();
        for i in 0..1000 {
            q[0] += 1e-4 * i as f64;
            forward_kinematics(&reduced, &mut data, &q).unwrap();
            tcp_jacobian(&reduced, &data, &mut jac).unwrap();
            point_jacobian(&reduced, &data, 3, &Point3::new(0.1, 0.0, 0.3), &mut jac).unwrap();
            dls_solve(&jac, reduced.dof(), &Vector6::repeat(0.1), DampingSchedule::default(), &mut qdot);
            ik.velocity(&reduced, &data, &mut jac, &target, &Vector6::zeros(), &mut qdot).unwrap();
        }
        let after = recell_testkit::allocations();
        assert_eq!(after - before, 0, "{} allocated", robot.name());
    }
}
