//! Interface profiles: the topics, message types, QoS and joint names the
//! real robots' drivers speak, so that an integrator names a driver in the
//! cell file (`[ros] arm = "ur"`, `base = "nav2-jazzy"`) instead of writing
//! a relay node. Each profile's source is named in `docs/ros.md`.
//!
//! - `arm = "recell"`: `/arm_velocity_controller/commands`
//!   (`std_msgs/Float64MultiArray`), `/joint_states` in chain order.
//! - `arm = "ur"` (`ur_robot_driver`, `ur_robot_driver/config/ur_controllers.yaml`):
//!   `/forward_velocity_controller/commands` in the controller's joint order
//!   (`shoulder_pan_joint` … `wrist_3_joint`, with the driver's `tf_prefix`),
//!   `/joint_states` by name, and `/io_and_status_controller/robot_mode` and
//!   `/safety_mode` (`ur_dashboard_msgs/msg/RobotMode`, `SafetyMode`;
//!   published on change, transient local) that must say `RUNNING` and
//!   `NORMAL` (or `REDUCED`) for the arm to move.
//! - `arm = "franka"` (`franka_ros2`): a `velocity_controllers/JointGroupVelocityController`
//!   on `fr3_joint1` … `fr3_joint7`, named by `arm_controller`, and
//!   `/franka/joint_states` (the `joint_state_broadcaster`'s, before the
//!   30 Hz merge onto `/joint_states`) by name.
//! - `base = "twist"`: `geometry_msgs/Twist` on `/cmd_vel`;
//!   `base = "nav2-jazzy"`: `geometry_msgs/TwistStamped` on `/cmd_vel`.

use recell_cell::cell::{ArmDriver, BaseDriver, RosSection};

use crate::bridge::BridgeConfig;
use crate::cell_driver::DriverError;
use crate::msg::JointState;

/// `ur_robot_driver`'s status controller (`io_and_status_controller`, an
/// `ur_controllers/GPIOController`).
pub const UR_STATUS_CONTROLLER: &str = "io_and_status_controller";

/// The joint names of `arm_model` (the cell's `robot.arm`) as `driver`
/// names them, in the arm's chain order (which is also the order of the
/// drivers' forward controllers). Empty for recell's own profile
/// (positional).
pub fn joint_names(driver: ArmDriver, arm_model: &str, prefix: &str) -> Result<Vec<String>, DriverError> {
    let wrong = |wants: &str| DriverError::Config {
        field: "ros.arm",
        message: format!("the {driver:?} profile drives {wants}, but robot.arm is '{arm_model}'"),
    };
    match driver {
        ArmDriver::Recell => Ok(Vec::new()),
        ArmDriver::Ur => {
            if !arm_model.starts_with("ur") {
                return Err(wrong("a Universal Robots arm"));
            }
            let names = [
                "shoulder_pan_joint",
                "shoulder_lift_joint",
                "elbow_joint",
                "wrist_1_joint",
                "wrist_2_joint",
                "wrist_3_joint",
            ];
            Ok(names.iter().map(|n| format!("{prefix}{n}")).collect())
        }
        ArmDriver::Franka => {
            if arm_model != "fr3" {
                return Err(wrong("a Franka FR3"));
            }
            Ok((1..=7).map(|i| format!("{prefix}fr3_joint{i}")).collect())
        }
    }
}

/// Sets the topics and joint names of the `[ros]` section's profiles (and
/// its overrides) on `config`, for an arm of model `arm_model`.
pub fn apply(config: &mut BridgeConfig, ros: &RosSection, arm_model: &str) -> Result<(), DriverError> {
    let t = &mut config.topics;
    let controller = match (ros.arm_controller.as_str(), ros.arm) {
        ("", ArmDriver::Recell) => "arm_velocity_controller",
        ("", _) => "forward_velocity_controller",
        (named, _) => named,
    };
    t.arm_command = format!("/{controller}/commands");
    t.joint_states = match ros.arm {
        ArmDriver::Franka => "/franka/joint_states".into(),
        _ => "/joint_states".into(),
    };
    if ros.arm == ArmDriver::Ur {
        t.robot_mode = format!("/{UR_STATUS_CONTROLLER}/robot_mode");
        t.safety_mode = format!("/{UR_STATUS_CONTROLLER}/safety_mode");
    }
    for (topic, chosen) in [
        (&mut t.joint_states, &ros.joint_states_topic),
        (&mut t.arm_command, &ros.arm_command_topic),
        (&mut t.cmd_vel, &ros.cmd_vel_topic),
    ] {
        if !chosen.is_empty() {
            *topic = chosen.clone();
        }
    }
    config.arm_joint_names = joint_names(ros.arm, arm_model, &ros.joint_prefix)?;
    config.cmd_vel_stamped = ros.base == BaseDriver::Nav2Jazzy;
    config.base_frame = ros.base_frame.clone();
    Ok(())
}

/// Reorders `message` into the arm's joint order `names` (its positions and,
/// when given, velocities and efforts), from the driver's `name[]`, which
/// may list the joints in any order and others besides (a gripper's).
/// Refuses a message that misses one of the arm's joints, lists one twice,
/// or whose arrays do not match its names.
pub fn joints_by_name(names: &[String], message: &mut JointState) -> Result<(), String> {
    let n = message.name.len();
    if message.position.len() != n {
        return Err(format!("{} names but {} positions", n, message.position.len()));
    }
    for (what, len) in [("velocities", message.velocity.len()), ("efforts", message.effort.len())] {
        if len != 0 && len != n {
            return Err(format!("{n} names but {len} {what}"));
        }
    }
    let mut order = Vec::with_capacity(names.len());
    for joint in names {
        let mut found = message.name.iter().enumerate().filter(|(_, m)| *m == joint).map(|(i, _)| i);
        match (found.next(), found.next()) {
            (Some(i), None) => order.push(i),
            (None, _) => return Err(format!("joint '{joint}' missing (has {:?})", message.name)),
            (Some(_), Some(_)) => return Err(format!("joint '{joint}' listed twice")),
        }
    }
    let pick = |values: &[f64]| -> Vec<f64> {
        if values.is_empty() { Vec::new() } else { order.iter().map(|&i| values[i]).collect() }
    };
    message.position = pick(&message.position);
    message.velocity = pick(&message.velocity);
    message.effort = pick(&message.effort);
    message.name = names.to_vec();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(names: &[&str], position: &[f64]) -> JointState {
        JointState {
            name: names.iter().map(|s| s.to_string()).collect(),
            position: position.to_vec(),
            ..JointState::default()
        }
    }

    #[test]
    fn joints_are_taken_by_name_in_any_order() {
        let names = joint_names(ArmDriver::Ur, "ur5e", "").unwrap();
        assert_eq!(names.len(), 6);
        let shuffled = ["wrist_3_joint", "finger", "elbow_joint", "shoulder_pan_joint", "wrist_1_joint"];
        let mut m = state(
            &[&shuffled[..], &["shoulder_lift_joint", "wrist_2_joint"]].concat(),
            &[6.0, 99.0, 3.0, 1.0, 4.0, 2.0, 5.0],
        );
        joints_by_name(&names, &mut m).unwrap();
        assert_eq!(m.position, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(m.name, names);
        assert!(m.velocity.is_empty());
    }

    #[test]
    fn a_missing_or_repeated_joint_or_short_array_is_refused() {
        let names = joint_names(ArmDriver::Franka, "fr3", "").unwrap();
        assert_eq!(names[6], "fr3_joint7");
        let six: Vec<String> = names[..6].to_vec();
        let refs: Vec<&str> = six.iter().map(String::as_str).collect();
        let e = joints_by_name(&names, &mut state(&refs, &[0.0; 6])).unwrap_err();
        assert!(e.contains("fr3_joint7") && e.contains("missing"), "{e}");
        let mut twice: Vec<&str> = names.iter().map(String::as_str).collect();
        twice.push("fr3_joint2");
        let e = joints_by_name(&names, &mut state(&twice, &[0.0; 8])).unwrap_err();
        assert!(e.contains("twice"), "{e}");
        let all: Vec<&str> = names.iter().map(String::as_str).collect();
        let e = joints_by_name(&names, &mut state(&all, &[0.0; 6])).unwrap_err();
        assert!(e.contains("7 names but 6 positions"), "{e}");
    }

    #[test]
    fn a_profile_for_another_arm_is_refused() {
        let e = joint_names(ArmDriver::Ur, "fr3", "").unwrap_err().to_string();
        assert!(e.contains("ros.arm") && e.contains("fr3"), "{e}");
        assert_eq!(joint_names(ArmDriver::Ur, "ur5", "left_").unwrap()[0], "left_shoulder_pan_joint");
    }

    #[test]
    fn profiles_set_the_drivers_topics() {
        let mut ros = RosSection { arm: ArmDriver::Ur, base: BaseDriver::Nav2Jazzy, ..RosSection::default() };
        let mut c = BridgeConfig::default();
        apply(&mut c, &ros, "ur5e").unwrap();
        assert_eq!(c.topics.arm_command, "/forward_velocity_controller/commands");
        assert_eq!(c.topics.safety_mode, "/io_and_status_controller/safety_mode");
        assert_eq!(c.topics.robot_mode, "/io_and_status_controller/robot_mode");
        assert!(c.cmd_vel_stamped);
        ros.arm = ArmDriver::Franka;
        ros.arm_controller = "fr3_velocity_controller".into();
        let mut c = BridgeConfig::default();
        apply(&mut c, &ros, "fr3").unwrap();
        assert_eq!(c.topics.arm_command, "/fr3_velocity_controller/commands");
        assert_eq!(c.topics.joint_states, "/franka/joint_states");
        assert!(c.topics.safety_mode.is_empty());
        ros.joint_states_topic = "/joint_states".into();
        apply(&mut c, &ros, "fr3").unwrap();
        assert_eq!(c.topics.joint_states, "/joint_states");
    }
}
