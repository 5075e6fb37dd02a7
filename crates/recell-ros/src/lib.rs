//! ROS 2 on the wire without a ROS installation.
//!
//! recell joins a ROS 2 graph over DDS with RustDDS (through `ros2-client`):
//! it subscribes to the base pose (`geometry_msgs/PoseWithCovarianceStamped`
//! on `/robot_pose`, as TIAGo publishes it), the arm's joint states
//! (`sensor_msgs/JointState`) and the operator skeleton
//! (`geometry_msgs/PoseArray`: one pose per joint, in the Kinect V2 joint
//! order, orientation unused) and, with a camera topic, the marker camera's
//! images (`sensor_msgs/Image`), and publishes `/cmd_vel`
//! (`geometry_msgs/Twist`) and arm joint velocities
//! (`std_msgs/Float64MultiArray`, as a ros2_control velocity controller takes
//! them).
//!
//! Interface profiles ([`profile`]) speak the real drivers' topics and joint
//! names (Universal Robots, Franka, Nav2 on Jazzy), the base pose of AMCL or
//! tf ([`pose_source`]), the Azure Kinect body tracker ([`body_tracking`]),
//! ROS4HRI (REP 155) body trackers ([`ros4hri`]) and compressed camera images with `camera_info` ([`camera_in`]). Every DDS socket hears
//! only the configured interfaces, loopback unless told otherwise, and
//! optionally only listed peers ([`net`]). The bridge drops
//! oversized or malformed messages with a log line, and its control loop
//! sends zero velocities when an input is stale, when the controller asks
//! to stop, and on shutdown (SIGINT/SIGTERM).
#![warn(missing_docs)]

pub mod body_tracking;
pub mod bridge;
pub mod camera_in;
pub mod cell_driver;
pub mod net;
pub mod outputs;
pub mod pose_source;
pub mod profile;
pub mod ros4hri;
pub mod world_driver;

/// The message types, from the leaf crate the recorder shares.
pub use recell_msgs as msg;

pub use bridge::{
    BridgeConfig, BridgeError, Commands, Freshness, Inputs, LoopStats, RosBridge, Stamped, Topics, run_loop,
    stop_on_signals,
};
