//! How to run the arm's safety-aware controller: an FR3 (joint 7 locked)
//! reaching for a point while an operator stands in front of it, one 1 kHz
//! tick after another, each command checked by the SSM supervisor.
//!
//! `cargo run --release -p recell-arm --example arm_tick`

use nalgebra::{Isometry3, Point3, Vector3, Vector6};
use recell_arm::{ArmController, ArmInput, ControllerParams, SafetySupervisor, SphereModel, SupervisorParams};
use recell_core::shapes::Capsule;
use recell_core::skeleton::OperatorCapsules;
use recell_kin::{Robot, fr3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The arm: the FR3 chain with q7 locked, its 15 collision spheres
    // (Table 5.8), default gains, the arm base at the world origin, no table.
    let chain = fr3().lock(7, 0.0)?;
    let spheres = SphereModel::fr3_default(&fr3())?;
    let mut controller = ArmController::new(chain, spheres, ControllerParams::default(), Isometry3::identity(), None)?;
    let mut supervisor = SafetySupervisor::new(SupervisorParams::default())?;

    // The operator: two capsules (torso, and a forearm reaching towards the
    // robot) 0.7 m in front of the base; the other limbs are not tracked.
    let mut operator = OperatorCapsules::none(0.0);
    operator.capsules[1] = Capsule::new(Point3::new(0.9, 0.0, 0.0), Point3::new(0.9, 0.0, 0.5), 0.17);
    operator.capsules[4] = Capsule::new(Point3::new(0.75, -0.2, 0.35), Point3::new(0.55, -0.2, 0.35), 0.05);
    operator.valid[1] = true;
    operator.valid[4] = true;

    // The task: 15 cm ahead of where the hand is at the ready pose.
    let mut q = Robot::Fr3.home()[..6].to_vec();
    controller.sense(&q, &operator)?;
    let mut target_in_base = controller.data().base_from_tcp();
    target_in_base.translation.vector += Vector3::new(0.15, -0.05, -0.05);

    let dt_s = 1e-3;
    for tick in 0..2000 {
        let now_s = tick as f64 * dt_s;
        operator.time_s = now_s; // a fresh skeleton every tick in this example
        let input =
            ArmInput { q: &q, target_in_base, feedforward_in_base: Vector6::zeros(), operator: &operator, others: &[] };
        let mut command = controller.step(&input, dt_s)?;
        let decision = supervisor.check_arm_people(&controller, &operator, &[], now_s, &q, &mut command);
        // Integrate the commanded joint velocities (a real arm would move).
        for (qi, dq) in q.iter_mut().zip(command.qdot()) {
            *qi += dq * dt_s;
        }
        if tick % 250 == 0 {
            let hand = controller.data().base_from_tcp().translation.vector;
            let nearest = recell_arm::distances::overall(controller.operator_minima());
            println!(
                "t {now_s:.3} s: hand {:.3} m from the target, operator {:.3} m from the arm, supervisor {:?}",
                (hand - target_in_base.translation.vector).norm(),
                nearest.distance_m,
                decision.verdict,
            );
        }
    }
    Ok(())
}
