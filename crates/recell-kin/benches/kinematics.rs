//! FK, FK + TCP Jacobian and one damped least-squares solve on the FR3 and
//! the UR5, for recell-kin and, in the same run, the `k` crate on the same
//! chains (read from the same URDF files).

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector6;
use recell_kin::{ChainData, DampingSchedule, Jacobian, Robot, dls_solve, forward_kinematics, tcp_jacobian};

fn urdf(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data").join(name)
}

fn bench_robot(c: &mut Criterion, robot: Robot, file: &str) {
    let chain = robot.chain();
    let mut data = ChainData::new(&chain);
    let mut jac = Jacobian::zeros();
    let q = robot.home();
    let twist = Vector6::new(0.1, -0.05, 0.02, 0.0, 0.1, 0.0);
    let mut qdot = vec![0.0; chain.dof()];
    let name = robot.name();

    c.bench_function(&format!("{name}/fk/recell"), |b| {
        b.iter(|| {
            forward_kinematics(&chain, &mut data, black_box(&q)).unwrap();
            black_box(data.base_from_tcp_matrix());
        })
    });
    c.bench_function(&format!("{name}/fk+jacobian/recell"), |b| {
        b.iter(|| {
            forward_kinematics(&chain, &mut data, black_box(&q)).unwrap();
            tcp_jacobian(&chain, &data, &mut jac).unwrap();
            black_box(&jac);
        })
    });
    c.bench_function(&format!("{name}/fk+jacobian+dls/recell"), |b| {
        b.iter(|| {
            forward_kinematics(&chain, &mut data, black_box(&q)).unwrap();
            tcp_jacobian(&chain, &data, &mut jac).unwrap();
            dls_solve(&jac, chain.dof(), black_box(&twist), DampingSchedule::default(), &mut qdot);
            black_box(&qdot);
        })
    });

    let kchain = k::Chain::<f64>::from_urdf_file(urdf(file)).unwrap();
    let serial = k::SerialChain::new_unchecked(kchain);
    c.bench_function(&format!("{name}/fk/k"), |b| {
        b.iter(|| {
            serial.set_joint_positions_unchecked(black_box(&q));
            black_box(serial.end_transform());
        })
    });
    c.bench_function(&format!("{name}/fk+jacobian/k"), |b| {
        b.iter(|| {
            serial.set_joint_positions_unchecked(black_box(&q));
            serial.update_transforms();
            black_box(k::jacobian(&serial));
        })
    });
    c.bench_function(&format!("{name}/fk+jacobian+dls/k"), |b| {
        let ktwist = k::nalgebra::Vector6::new(0.1, -0.05, 0.02, 0.0, 0.1, 0.0);
        b.iter(|| {
            serial.set_joint_positions_unchecked(black_box(&q));
            serial.update_transforms();
            let j = k::jacobian(&serial);
            // What a user of k writes: the same damped least squares on its
            // dynamically sized Jacobian.
            let jjt = &j * j.transpose() + k::nalgebra::Matrix6::identity() * 1e-4;
            let x = jjt.cholesky().unwrap().solve(&ktwist);
            black_box(j.transpose() * x);
        })
    });
}

fn benches(c: &mut Criterion) {
    bench_robot(c, Robot::Fr3, "fr3.urdf");
    bench_robot(c, Robot::Ur5, "ur5.urdf");
}

criterion_group!(kinematics, benches);
criterion_main!(kinematics);
