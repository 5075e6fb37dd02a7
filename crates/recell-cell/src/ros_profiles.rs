//! The `[ros]` section's profiles for the base pose and the operator's
//! body tracker (the arm's and the base command's are in [`crate::cell`]).

use serde::{Deserialize, Serialize};

/// Where the base pose comes from (`[ros] pose`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PoseDriver {
    /// `geometry_msgs/PoseWithCovarianceStamped` on `/robot_pose`, as TIAGo
    /// publishes it, at a steady rate.
    #[default]
    Recell,
    /// Nav2's AMCL: `geometry_msgs/PoseWithCovarianceStamped` on
    /// `/amcl_pose` (reliable, transient local), published only when the
    /// filter updates. A pose older than `max_input_age_s` still holds
    /// while the base has not been commanded to move since it arrived.
    Amcl,
    /// `tf2_msgs/TFMessage` on `/tf` and `/tf_static`: the chain
    /// `pose_frames` (`map` → `odom` → `base_link`) composed from the
    /// latest transforms; the pose is as old as the last link's transform.
    Tf,
}

/// Where the operator's skeleton comes from (`[ros] skeleton`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SkeletonDriver {
    /// `geometry_msgs/PoseArray` on `/skeleton`: one pose per Kinect V2
    /// joint, the frame naming the camera (`kinect_<i>`) or the world.
    #[default]
    Recell,
    /// The Azure Kinect ROS driver's `/body_tracking_data`
    /// (`visualization_msgs/MarkerArray`, one sphere per joint of each body,
    /// id = body id × 100 + joint index, in `depth_camera_link`).
    AzureKinect,
    /// ROS4HRI (REP 155) body trackers (`hri_fullbody`, `hri_body_detect`):
    /// the ids on `/humans/bodies/tracked` (`hri_msgs/IdsList`) and each
    /// body's frames on `/tf` and `/tf_static` (`body_<id>` in the camera's
    /// frame, the links of `human_description`'s URDF below it).
    Ros4hri,
}

/// How the marker camera's images travel (`[ros] camera_transport`), as
/// image_transport names its transports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CameraTransport {
    /// `sensor_msgs/Image` on `camera_topic`.
    #[default]
    Raw,
    /// `sensor_msgs/CompressedImage` (JPEG or PNG) on `<camera_topic>/compressed`.
    Compressed,
}

/// `["map", "odom", "base_link"]`: the default `pose_frames`.
pub fn default_pose_frames() -> Vec<String> {
    ["map", "odom", "base_link"].map(String::from).to_vec()
}

/// `["depth_camera_link"]`: the default `body_frames`.
pub fn default_body_frames() -> Vec<String> {
    vec!["depth_camera_link".into()]
}
