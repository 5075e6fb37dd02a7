//! The arm's side of the robot agent: its model and the start of a task cycle.

use recell_arm::{ArmController, SphereModel, TaskCycle, TaskCycleParams};
use recell_kin::{Chain, forward_kinematics};
use recell_nav::Pose2;

use super::RobotAgent;
use crate::cell::{Cell, world_from_base};
use crate::error::{SetupError, TaskStartError};

/// The arm the robot controls: its chain with the cell's locked joint held,
/// and its collision spheres (the bundled set, or the cell's file as read
/// when the cell was loaded).
pub fn arm_model(cell: &Cell) -> Result<(Chain, SphereModel), SetupError> {
    let f = &cell.file;
    let robot: recell_kin::Robot = f.robot.arm.parse().map_err(|e| SetupError::field("robot.arm", e))?;
    let full = robot.chain();
    let chain = if f.robot.lock_joint > 0 {
        full.lock(f.robot.lock_joint, f.robot.lock_value_rad).map_err(|e| SetupError::field("robot.lock_joint", e))?
    } else {
        full.clone()
    };
    let spheres = match &cell.spheres_toml {
        None => SphereModel::bundled(robot, &full),
        Some(text) => SphereModel::from_toml(text, &full),
    }
    .map_err(|e| SetupError::field("robot.spheres", e))?;
    Ok((chain, spheres))
}

impl RobotAgent {
    pub(super) fn start_arm(&mut self, task: usize, pose: &Pose2, q: &[f64]) -> Result<(), TaskStartError> {
        let arm_error = |e: &dyn std::fmt::Display| TaskStartError::Arm(e.to_string());
        let loc = self.state.localisation.ok_or(TaskStartError::NotLocalised)?;
        let target = self.config.targets_in_pack[self.config.task_zone[task]].ok_or(TaskStartError::NoTarget)?;
        let arm_from_base = self.config.base_from_arm.inverse();
        let mut above = arm_from_base * loc.base_from_pack * target;
        above.z += self.config.task.hover_m;
        self.state.drive_fk_q = None;
        forward_kinematics(&self.config.chain, &mut self.state.data, q).map_err(|e| arm_error(&e))?;
        let home = self.state.data.base_from_tcp();
        let t = &self.config.task;
        let work_s = (self.config.task_duration_s[task] - t.approach_s - t.lift_s - t.return_s).max(1.0);
        let params = TaskCycleParams {
            above_bolt_m: [above.x, above.y, above.z],
            approach_s: t.approach_s,
            wait_s: work_s,
            lift_m: t.lift_m,
            lift_s: t.lift_s,
            return_s: t.return_s,
            position_tolerance_m: 0.01,
            lift_stall_s: Some(t.lift_stall_s),
            approach_stall_s: Some(t.approach_stall_s),
        };
        let cycle = TaskCycle::new(params, home).map_err(|e| arm_error(&e))?;
        let world_from_arm = world_from_base(pose) * self.config.base_from_arm;
        let ctl = ArmController::new(
            self.config.chain.clone(),
            self.config.spheres.clone(),
            self.config.control,
            world_from_arm,
            None,
        )
        .map_err(|e| arm_error(&e))?;
        self.state.arm = Some((ctl, cycle));
        Ok(())
    }
}
