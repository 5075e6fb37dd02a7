//! FK against the independent `k` crate, reading the same URDF files. Needs
//! the `k-peer` feature: `cargo test --release -p recell-kin --features k-peer
//! --test k_peer` (`.ci/run` runs it).

mod common;

use common::{data_file, random_q};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use recell_kin::{ChainData, Robot, forward_kinematics};

/// FK of the `k` crate (an independent implementation, reading the same
/// URDF files) agrees with ours to 1e-9.
#[test]
fn fk_matches_the_k_crate() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for (file, robot) in [("fr3.urdf", Robot::Fr3), ("ur5.urdf", Robot::Ur5), ("ur5e.urdf", Robot::Ur5e)] {
        let kchain = k::Chain::<f64>::from_urdf_file(data_file(file)).unwrap();
        let dh = robot.chain();
        for _ in 0..100 {
            let q = random_q(&dh, &mut rng);
            kchain.set_joint_positions_clamped(&q);
            kchain.update_transforms();
            let end = kchain.iter().last().unwrap().world_transform().unwrap();
            let kt = end.translation.vector;
            let kq = end.rotation;
            let theirs = Isometry3::from_parts(
                Translation3::new(kt.x, kt.y, kt.z),
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(kq.w, kq.i, kq.j, kq.k)),
            );
            let mut data = ChainData::new(&dh);
            forward_kinematics(&dh, &mut data, &q).unwrap();
            let ours = data.base_from_flange();
            assert!((ours.to_homogeneous() - theirs.to_homogeneous()).norm() < 1e-9, "{file}");
        }
    }
}
