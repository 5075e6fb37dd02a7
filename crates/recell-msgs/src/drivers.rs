//! Messages of the robots' own ROS 2 drivers that recell reads, beyond
//! `common_interfaces`.

use serde::{Deserialize, Serialize};

use crate::{Header, RosMessage};

/// `ur_dashboard_msgs/msg/RobotMode` (`ur_dashboard_msgs/msg/RobotMode.msg`,
/// UniversalRobots/Universal_Robots_ROS2_Driver): the arm's robot mode, as
/// `ur_robot_driver`'s `io_and_status_controller` publishes it on
/// `~/robot_mode` (transient local, on change).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RobotMode {
    /// One of the constants below.
    pub mode: i8,
}

impl RobotMode {
    /// The mode in which the arm executes commands.
    pub const RUNNING: i8 = 7;

    /// The constant's name, for log lines and stop reasons.
    pub fn name(&self) -> &'static str {
        match self.mode {
            -1 => "NO_CONTROLLER",
            0 => "DISCONNECTED",
            1 => "CONFIRM_SAFETY",
            2 => "BOOTING",
            3 => "POWER_OFF",
            4 => "POWER_ON",
            5 => "IDLE",
            6 => "BACKDRIVE",
            7 => "RUNNING",
            8 => "UPDATING_FIRMWARE",
            _ => "unknown",
        }
    }
}

/// `ur_dashboard_msgs/msg/SafetyMode` (`ur_dashboard_msgs/msg/SafetyMode.msg`,
/// UniversalRobots/Universal_Robots_ROS_Driver, the same in the ROS 2
/// driver): the arm's safety mode, published by `io_and_status_controller` on
/// `~/safety_mode` (transient local, on change).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SafetyMode {
    /// One of the constants below.
    pub mode: u8,
}

impl SafetyMode {
    /// No safety function active.
    pub const NORMAL: u8 = 1;
    /// The reduced-speed safety limits are active (the arm still runs).
    pub const REDUCED: u8 = 2;

    /// The constant's name, for log lines and stop reasons.
    pub fn name(&self) -> &'static str {
        match self.mode {
            1 => "NORMAL",
            2 => "REDUCED",
            3 => "PROTECTIVE_STOP",
            4 => "RECOVERY",
            5 => "SAFEGUARD_STOP",
            6 => "SYSTEM_EMERGENCY_STOP",
            7 => "ROBOT_EMERGENCY_STOP",
            8 => "VIOLATION",
            9 => "FAULT",
            10 => "VALIDATE_JOINT_ID",
            11 => "UNDEFINED_SAFETY_MODE",
            12 => "AUTOMATIC_MODE_SAFEGUARD_STOP",
            13 => "SYSTEM_THREE_POSITION_ENABLING_STOP",
            _ => "unknown",
        }
    }
}

impl RosMessage for RobotMode {
    const PACKAGE: &'static str = "ur_dashboard_msgs";
    const NAME: &'static str = "RobotMode";
}

impl RosMessage for SafetyMode {
    const PACKAGE: &'static str = "ur_dashboard_msgs";
    const NAME: &'static str = "SafetyMode";
}

/// `hri_msgs/msg/IdsList` (`msg/IdsList.msg`, ros4hri/hri_msgs): the ids
/// of the faces, bodies, voices or persons tracked now, as REP 155's
/// trackers publish them on `/humans/<kind>/tracked`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IdsList {
    /// Header (the time of the detection).
    pub header: Header,
    /// The ids.
    pub ids: Vec<String>,
}

impl RosMessage for IdsList {
    const PACKAGE: &'static str = "hri_msgs";
    const NAME: &'static str = "IdsList";
}

#[cfg(feature = "dds")]
impl ros2_client::Message for IdsList {}
#[cfg(feature = "dds")]
impl ros2_client::Message for RobotMode {}
#[cfg(feature = "dds")]
impl ros2_client::Message for SafetyMode {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_have_the_drivers_wire_layout() {
        // One byte each in CDR (after the 4-byte encapsulation header).
        let bytes = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&RobotMode { mode: -1 }).unwrap();
        assert_eq!(bytes, [0xff]);
        let bytes = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&SafetyMode { mode: 3 }).unwrap();
        assert_eq!(bytes, [3]);
        assert_eq!(SafetyMode { mode: 3 }.name(), "PROTECTIVE_STOP");
        assert_eq!(RobotMode::type_name(), "ur_dashboard_msgs/msg/RobotMode");
    }

    #[test]
    fn an_ids_list_has_the_hri_msgs_wire_layout() {
        let list = IdsList { header: Header::default(), ids: vec!["ab".into()] };
        let bytes = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&list).unwrap();
        // stamp (8), an empty frame_id (length 1 and its NUL, padded to 4),
        // then one string: count 1, length 3, "ab" and its NUL.
        let expected: [u8; 24] = [0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 3, 0, 0, 0];
        assert_eq!(&bytes[..24], &expected);
        assert_eq!(&bytes[24..], b"ab\0");
        assert_eq!(IdsList::type_name(), "hri_msgs/msg/IdsList");
    }
}
