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
//! - `pose = "recell"`: `/robot_pose`; `pose = "amcl"`: Nav2 AMCL's
//!   `/amcl_pose` (latched, on change: [`crate::pose_source::StandingRule`]);
//!   `pose = "tf"`: the chain `pose_frames` on `/tf` and `/tf_static`
//!   ([`crate::pose_source::TfChain`]).
//! - `skeleton = "recell"`: `geometry_msgs/PoseArray` on `/skeleton`;
//!   `skeleton = "azure-kinect"`: the Azure Kinect ROS driver's
//!   `/body_tracking_data` markers ([`crate::body_tracking`]);
//!   `skeleton = "ros4hri"`: REP 155's `/humans/bodies/tracked` and the
//!   bodies' frames on `/tf` ([`crate::ros4hri`]).

use recell_cell::cell::{ArmDriver, BaseDriver, PoseDriver, RosSection, SkeletonDriver};
use recell_cell::ros_profiles::{default_body_frames, default_pose_frames};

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
    apply_pose(config, ros)?;
    apply_skeleton(config, ros)?;
    config.arm_joint_names = joint_names(ros.arm, arm_model, &ros.joint_prefix)?;
    config.cmd_vel_stamped = ros.base == BaseDriver::Nav2Jazzy;
    config.base_frame = ros.base_frame.clone();
    Ok(())
}

/// A `[ros]` field that does not fit the profiles chosen.
fn refuse(field: &'static str, message: String) -> DriverError {
    DriverError::Config { field, message }
}

/// The base pose's topics of the `pose` profile.
fn apply_pose(config: &mut BridgeConfig, ros: &RosSection) -> Result<(), DriverError> {
    let t = &mut config.topics;
    match ros.pose {
        PoseDriver::Recell => {
            if ros.pose_frames != default_pose_frames() {
                return Err(refuse("ros.pose_frames", "is read only with pose = \"amcl\" or \"tf\"".into()));
            }
            t.robot_pose = "/robot_pose".into();
        }
        PoseDriver::Amcl => {
            let Some(map) = ros.pose_frames.first().filter(|f| !f.is_empty()) else {
                return Err(refuse("ros.pose_frames", "pose = \"amcl\" needs the map frame first".into()));
            };
            t.robot_pose = "/amcl_pose".into();
            config.pose_latched = true;
            config.pose_frame = map.trim_start_matches('/').to_string();
        }
        PoseDriver::Tf => {
            if !ros.pose_topic.is_empty() {
                let why = "pose = \"tf\" reads /tf and /tf_static; pose_topic is for \"recell\" and \"amcl\"";
                return Err(refuse("ros.pose_topic", why.into()));
            }
            crate::pose_source::TfChain::new(&ros.pose_frames).map_err(|e| refuse("ros.pose_frames", e))?;
            t.robot_pose = String::new();
            t.tf = "/tf".into();
            t.tf_static = "/tf_static".into();
            config.pose_frames = ros.pose_frames.clone();
        }
    }
    if !ros.pose_topic.is_empty() {
        config.topics.robot_pose = ros.pose_topic.clone();
    }
    Ok(())
}

/// The skeleton's topics of the `skeleton` profile.
fn apply_skeleton(config: &mut BridgeConfig, ros: &RosSection) -> Result<(), DriverError> {
    let t = &mut config.topics;
    match ros.skeleton {
        SkeletonDriver::Recell => {
            if ros.body_frames != default_body_frames() {
                let why = "is read only with skeleton = \"azure-kinect\" or \"ros4hri\"";
                return Err(refuse("ros.body_frames", why.into()));
            }
            t.skeleton = if ros.skeleton_topic.is_empty() { "/skeleton".into() } else { ros.skeleton_topic.clone() };
        }
        SkeletonDriver::AzureKinect => {
            if ros.body_frames.is_empty() || ros.body_frames.iter().any(|f| f.trim_start_matches('/').is_empty()) {
                return Err(refuse("ros.body_frames", "names each camera's frame: none may be empty".into()));
            }
            t.skeleton = String::new();
            t.body_tracking =
                if ros.skeleton_topic.is_empty() { "/body_tracking_data".into() } else { ros.skeleton_topic.clone() };
            config.body_frames = ros.body_frames.clone();
        }
        SkeletonDriver::Ros4hri => {
            if ros.body_frames.is_empty() || ros.body_frames.iter().any(|f| f.trim_start_matches('/').is_empty()) {
                return Err(refuse("ros.body_frames", "names each camera's frame: none may be empty".into()));
            }
            t.skeleton = String::new();
            t.hri_tracked = if ros.skeleton_topic.is_empty() {
                "/humans/bodies/tracked".into()
            } else {
                ros.skeleton_topic.clone()
            };
            // The bodies' frames: body_<id> from the tracker, the links from
            // each body's robot_state_publisher.
            t.tf = "/tf".into();
            t.tf_static = "/tf_static".into();
            config.body_frames = ros.body_frames.clone();
        }
    }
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

    #[test]
    fn pose_and_skeleton_profiles_set_their_topics() {
        let mut ros =
            RosSection { pose: PoseDriver::Amcl, skeleton: SkeletonDriver::AzureKinect, ..Default::default() };
        let mut c = BridgeConfig::default();
        apply(&mut c, &ros, "fr3").unwrap();
        assert_eq!(c.topics.robot_pose, "/amcl_pose");
        assert!(c.pose_latched && c.pose_frame == "map");
        assert!(c.topics.tf.is_empty() && c.topics.skeleton.is_empty());
        assert_eq!(c.topics.body_tracking, "/body_tracking_data");
        assert_eq!(c.body_frames, ["depth_camera_link"]);
        ros.pose = PoseDriver::Tf;
        ros.pose_frames = vec!["map".into(), "odom".into(), "base_footprint".into()];
        ros.skeleton_topic = "/k4a/body_tracking_data".into();
        let mut c = BridgeConfig::default();
        apply(&mut c, &ros, "fr3").unwrap();
        assert!(c.topics.robot_pose.is_empty());
        assert_eq!((c.topics.tf.as_str(), c.topics.tf_static.as_str()), ("/tf", "/tf_static"));
        assert_eq!(c.pose_frames[2], "base_footprint");
        assert_eq!(c.topics.body_tracking, "/k4a/body_tracking_data");
        // The defaults: recell's own topics.
        let mut c = BridgeConfig::default();
        apply(&mut c, &RosSection::default(), "fr3").unwrap();
        assert_eq!((c.topics.robot_pose.as_str(), c.topics.skeleton.as_str()), ("/robot_pose", "/skeleton"));
        assert!(c.topics.tf.is_empty() && c.topics.body_tracking.is_empty() && !c.pose_latched);
    }

    #[test]
    fn the_ros4hri_profile_reads_the_tracked_ids_and_tf() {
        let frames = vec!["camera_color_optical_frame".to_string()];
        let ros = RosSection { skeleton: SkeletonDriver::Ros4hri, body_frames: frames.clone(), ..Default::default() };
        let mut c = BridgeConfig::default();
        apply(&mut c, &ros, "fr3").unwrap();
        assert_eq!(c.topics.hri_tracked, "/humans/bodies/tracked");
        assert_eq!((c.topics.tf.as_str(), c.topics.tf_static.as_str()), ("/tf", "/tf_static"));
        assert!(c.topics.skeleton.is_empty() && c.topics.body_tracking.is_empty());
        // The base pose still from /robot_pose: no chain to compose.
        assert_eq!((c.topics.robot_pose.as_str(), c.pose_frames.len()), ("/robot_pose", 0));
        assert_eq!(c.body_frames, frames);
        let e = apply(&mut c, &RosSection { body_frames: vec!["/".into()], ..ros }, "fr3").unwrap_err().to_string();
        assert!(e.starts_with("ros.body_frames"), "{e}");
    }

    #[test]
    fn inconsistent_pose_and_skeleton_fields_are_refused_by_name() {
        let refused = |ros: RosSection| apply(&mut BridgeConfig::default(), &ros, "fr3").unwrap_err().to_string();
        let tf = RosSection { pose: PoseDriver::Tf, ..Default::default() };
        let e = refused(RosSection { pose_topic: "/odom_pose".into(), ..tf.clone() });
        assert!(e.starts_with("ros.pose_topic"), "{e}");
        let e = refused(RosSection { pose_frames: vec!["map".into()], ..tf.clone() });
        assert!(e.starts_with("ros.pose_frames") && e.contains("two frames"), "{e}");
        let e = refused(RosSection { pose_frames: vec!["map".into(), "base_link".into()], ..Default::default() });
        assert!(e.starts_with("ros.pose_frames") && e.contains("amcl"), "{e}");
        let e = refused(RosSection { pose: PoseDriver::Amcl, pose_frames: vec![], ..Default::default() });
        assert!(e.starts_with("ros.pose_frames"), "{e}");
        let azure = RosSection { skeleton: SkeletonDriver::AzureKinect, ..Default::default() };
        let e = refused(RosSection { body_frames: vec![String::new()], ..azure });
        assert!(e.starts_with("ros.body_frames"), "{e}");
        let e = refused(RosSection { body_frames: vec!["k4a_depth".into()], ..Default::default() });
        assert!(e.starts_with("ros.body_frames") && e.contains("azure-kinect"), "{e}");
    }
}
