//! The ROS 2 messages recell exchanges and records, as serde types whose
//! field order is the CDR wire layout of the `.msg` definitions (ROS 2
//! Jazzy, `ros2/common_interfaces`).
//!
//! A leaf crate: the DDS bridge (`recell-ros`, with the `dds` feature, which
//! makes every type a `ros2_client::Message`) and the recorder (`recell-io`)
//! share these types, so what is published is what is recorded. Each type
//! names itself through [`RosMessage`].
#![warn(missing_docs)]

use serde::de::{SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

pub mod definitions;
pub mod drivers;
pub use definitions::MsgDefinition;
pub use drivers::{IdsList, RobotMode, SafetyMode};

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// The time `t_s` seconds after the clock's zero, to the nanosecond
    /// (clamped to the message's range).
    pub fn from_secs(t_s: f64) -> Self {
        let t = if t_s.is_finite() { t_s.clamp(i32::MIN as f64, i32::MAX as f64) } else { 0.0 };
        let sec = t.floor();
        let mut nanosec = ((t - sec) * 1e9).round();
        let mut sec = sec as i64;
        if nanosec >= 1e9 {
            nanosec -= 1e9;
            sec += 1;
        }
        Self { sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32, nanosec: nanosec as u32 }
    }

    /// Seconds after the clock's zero.
    pub fn as_secs(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

/// `rosgraph_msgs/Clock`: the simulated time on `/clock` (`use_sim_time`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Clock {
    /// The time.
    pub clock: Time,
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    /// Time of the data.
    pub stamp: Time,
    /// Frame of the data.
    pub frame_id: String,
}

/// `geometry_msgs/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// Heading (rotation about z) of the pose, rad.
    pub fn yaw(&self) -> f64 {
        let q = &self.orientation;
        (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        let (p, q) = (&self.position, &self.orientation);
        [p.x, p.y, p.z, q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite())
    }
}

/// The 6×6 row-major covariance of a pose (`float64[36]`, a fixed array:
/// no length on the wire).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Self([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut t = serializer.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64 values")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Covariance, A::Error> {
                let mut out = [0.0; 36];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq.next_element()?.ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(out))
            }
        }
        deserializer.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// Pose.
    pub pose: Pose,
    /// Covariance.
    pub covariance: Covariance,
}

/// `geometry_msgs/PoseWithCovarianceStamped`: the base pose (TIAGo's
/// `/robot_pose`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    /// Header.
    pub header: Header,
    /// Pose and covariance.
    pub pose: PoseWithCovariance,
}

/// `geometry_msgs/PoseArray`: the operator skeleton, one pose per joint.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseArray {
    /// Header (frame of the joints).
    pub header: Header,
    /// Joint poses.
    pub poses: Vec<Pose>,
}

/// `sensor_msgs/JointState`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    /// Header.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, rad or m.
    pub position: Vec<f64>,
    /// Velocities.
    pub velocity: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
}

/// `geometry_msgs/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Twist`: the base velocity command on `/cmd_vel`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity, m/s (x forward).
    pub linear: Vector3,
    /// Angular velocity, rad/s (z up).
    pub angular: Vector3,
}

/// `std_msgs/MultiArrayDimension`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label.
    pub label: String,
    /// Size of the dimension.
    pub size: u32,
    /// Stride.
    pub stride: u32,
}

/// `std_msgs/MultiArrayLayout`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// Dimensions.
    pub dim: Vec<MultiArrayDimension>,
    /// Padding elements at the front.
    pub data_offset: u32,
}

/// `std_msgs/Float64MultiArray`: arm joint velocities for a ros2_control
/// velocity controller (`…/commands`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// Layout (recell sends an empty one: a plain vector).
    pub layout: MultiArrayLayout,
    /// Values, rad/s.
    pub data: Vec<f64>,
}

/// `sensor_msgs/Image`: a camera frame (the marker camera's, for the arm's
/// localisation on the pack).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Image {
    /// Header (capture time, camera frame).
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`mono8`, `rgb8`, `bgr8`, `rgba8`, `bgra8` are read).
    pub encoding: String,
    /// Byte order of multi-byte pixels (unused for 8-bit encodings).
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// Pixels, `step` bytes a row.
    pub data: Vec<u8>,
}

impl Image {
    /// Bytes per pixel of the 8-bit encodings recell reads.
    fn channels(&self) -> Option<usize> {
        match self.encoding.as_str() {
            "mono8" | "8UC1" => Some(1),
            "rgb8" | "bgr8" => Some(3),
            "rgba8" | "bgra8" => Some(4),
            _ => None,
        }
    }

    /// Why the image cannot be read (unknown encoding, sizes that do not
    /// add up), or None.
    pub fn problem(&self) -> Option<String> {
        let Some(c) = self.channels() else {
            return Some(format!("encoding '{}' is not one of mono8, rgb8, bgr8, rgba8, bgra8", self.encoding));
        };
        let (w, h, step) = (self.width as usize, self.height as usize, self.step as usize);
        if w == 0 || h == 0 {
            return Some(format!("empty image ({w} x {h})"));
        }
        if step < w * c {
            return Some(format!("step {step} is below width {w} x {c} bytes"));
        }
        match step.checked_mul(h) {
            Some(n) if n <= self.data.len() => None,
            _ => Some(format!("{} bytes of data for {h} rows of {step}", self.data.len())),
        }
    }

    /// The grey levels, row-major and tightly packed (`width × height`
    /// bytes), from any of the readable encodings (ITU-R BT.601 luma for
    /// colour); None when [`Self::problem`] finds one.
    pub fn to_gray(&self) -> Option<Vec<u8>> {
        if self.problem().is_some() {
            return None;
        }
        let c = self.channels()?;
        let (w, h, step) = (self.width as usize, self.height as usize, self.step as usize);
        let (r, b) = if self.encoding.starts_with("bgr") { (2, 0) } else { (0, 2) };
        let mut gray = Vec::with_capacity(w * h);
        for row in self.data.chunks(step).take(h) {
            let row = &row[..w * c];
            if c == 1 {
                gray.extend_from_slice(row);
            } else {
                gray.extend(row.chunks_exact(c).map(|p| {
                    let y = 0.299 * f64::from(p[r]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[b]);
                    y.round().min(255.0) as u8
                }));
            }
        }
        Some(gray)
    }
}

/// `std_msgs/String`: the operator interface's messages (the task shown to
/// the operator, the task the operator reports done).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StringMessage {
    /// The text.
    pub data: String,
}

/// `builtin_interfaces/Duration`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

/// `geometry_msgs/TwistStamped`: the base velocity command as Nav2 on Jazzy
/// sends it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistStamped {
    /// Header.
    pub header: Header,
    /// The velocity.
    pub twist: Twist,
}

/// `geometry_msgs/Transform`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Transform {
    /// Translation, m.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/TransformStamped`: `header.frame_id` from
/// `child_frame_id`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Header (the parent frame).
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// Parent from child.
    pub transform: Transform,
}

/// `tf2_msgs/TFMessage`: what `/tf` and `/tf_static` carry.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TFMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

/// `std_msgs/ColorRGBA`, each channel in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ColorRGBA {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Opacity.
    pub a: f32,
}

/// `sensor_msgs/CompressedImage`: a JPEG or PNG camera frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Header (capture time, camera frame).
    pub header: Header,
    /// The encoding: `jpeg`, `png`, or image_transport's longer forms such
    /// as `rgb8; jpeg compressed bgr8`.
    pub format: String,
    /// The compressed bytes.
    pub data: Vec<u8>,
}

/// `sensor_msgs/RegionOfInterest`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RegionOfInterest {
    /// Leftmost column, px.
    pub x_offset: u32,
    /// Top row, px.
    pub y_offset: u32,
    /// Rows, px (0: the full image).
    pub height: u32,
    /// Columns, px (0: the full image).
    pub width: u32,
    /// Whether the region is to be rectified.
    pub do_rectify: bool,
}

/// `sensor_msgs/CameraInfo`: a camera's intrinsics (`k`, row-major 3×3),
/// distortion (`d`, `plumb_bob`: k1 k2 p1 p2 k3) and projection.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CameraInfo {
    /// Header (camera frame).
    pub header: Header,
    /// Rows, px.
    pub height: u32,
    /// Columns, px.
    pub width: u32,
    /// The distortion model's name (`plumb_bob`, `rational_polynomial`, …).
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsic matrix, row-major.
    pub k: [f64; 9],
    /// Rectification rotation, row-major.
    pub r: [f64; 9],
    /// Projection matrix, row-major 3×4.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

/// `visualization_msgs/UVCoordinate`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct UVCoordinate {
    /// u in [0, 1].
    pub u: f32,
    /// v in [0, 1].
    pub v: f32,
}

/// `visualization_msgs/MeshFile`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MeshFile {
    /// The mesh's file name.
    pub filename: String,
    /// The file's bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/Marker`: one shape for RViz or Foxglove, and one
/// joint of a body in the Azure Kinect driver's `/body_tracking_data`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Marker {
    /// Header (frame and time of the shape).
    pub header: Header,
    /// Namespace: with `id`, the shape's name.
    pub ns: String,
    /// Id within the namespace.
    pub id: i32,
    /// Shape: one of the `Marker::*` type constants.
    #[serde(rename = "type")]
    pub kind: i32,
    /// [`Marker::ADD`], [`Marker::DELETE`] or [`Marker::DELETEALL`].
    pub action: i32,
    /// Pose in the header's frame.
    pub pose: Pose,
    /// Size, m (for a sphere: the diameters).
    pub scale: Vector3,
    /// Colour.
    pub color: ColorRGBA,
    /// How long the shape stays (zero: until replaced).
    pub lifetime: Duration,
    /// Whether the shape moves with its frame.
    pub frame_locked: bool,
    /// Points of lines, lists and points markers.
    pub points: Vec<Point>,
    /// Per-point colours (none, or one per point).
    pub colors: Vec<ColorRGBA>,
    /// Texture resource URI.
    pub texture_resource: String,
    /// Embedded texture.
    pub texture: CompressedImage,
    /// Texture coordinates per vertex.
    pub uv_coordinates: Vec<UVCoordinate>,
    /// Text of text markers.
    pub text: String,
    /// Mesh resource URI.
    pub mesh_resource: String,
    /// Embedded mesh.
    pub mesh_file: MeshFile,
    /// Whether an embedded mesh keeps its materials.
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    /// An arrow.
    pub const ARROW: i32 = 0;
    /// A box.
    pub const CUBE: i32 = 1;
    /// A sphere (or ellipsoid).
    pub const SPHERE: i32 = 2;
    /// A cylinder along z.
    pub const CYLINDER: i32 = 3;
    /// A polyline through `points`.
    pub const LINE_STRIP: i32 = 4;
    /// Line segments, two `points` each.
    pub const LINE_LIST: i32 = 5;
    /// Spheres at `points`.
    pub const SPHERE_LIST: i32 = 7;
    /// Text facing the viewer.
    pub const TEXT_VIEW_FACING: i32 = 9;
    /// Add or replace the shape.
    pub const ADD: i32 = 0;
    /// Delete the shape.
    pub const DELETE: i32 = 2;
    /// Delete every shape (of the namespace, when one is given).
    pub const DELETEALL: i32 = 3;
}

/// `visualization_msgs/MarkerArray`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MarkerArray {
    /// The markers.
    pub markers: Vec<Marker>,
}

/// `diagnostic_msgs/KeyValue`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct KeyValue {
    /// Name of the value.
    pub key: String,
    /// The value, as text.
    pub value: String,
}

/// `diagnostic_msgs/DiagnosticStatus`: one component's state.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// [`DiagnosticStatus::OK`], `WARN`, `ERROR` or `STALE`.
    pub level: u8,
    /// The component's name.
    pub name: String,
    /// Its state in words.
    pub message: String,
    /// The hardware it runs on.
    pub hardware_id: String,
    /// Values that describe the state.
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// Working normally.
    pub const OK: u8 = 0;
    /// Working, with a warning.
    pub const WARN: u8 = 1;
    /// Not working.
    pub const ERROR: u8 = 2;
    /// No recent information.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/DiagnosticArray`: what `/diagnostics` carries.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Header.
    pub header: Header,
    /// One status per component.
    pub status: Vec<DiagnosticStatus>,
}

/// A ROS 2 message type: its package and name, as ROS writes them
/// (`geometry_msgs/msg/Twist`).
pub trait RosMessage {
    /// The package (`geometry_msgs`).
    const PACKAGE: &'static str;
    /// The type's name within the package (`Twist`).
    const NAME: &'static str;

    /// `package/msg/Name`, the form `ros2 topic` and rosbag2 use.
    fn type_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }
}

macro_rules! ros_message {
    ($($t:ty => $package:literal / $name:literal),* $(,)?) => {
        $(
            impl RosMessage for $t {
                const PACKAGE: &'static str = $package;
                const NAME: &'static str = $name;
            }
            #[cfg(feature = "dds")]
            impl ros2_client::Message for $t {}
        )*
    };
}

ros_message!(
    Clock => "rosgraph_msgs" / "Clock",
    PoseWithCovarianceStamped => "geometry_msgs" / "PoseWithCovarianceStamped",
    PoseArray => "geometry_msgs" / "PoseArray",
    Twist => "geometry_msgs" / "Twist",
    TwistStamped => "geometry_msgs" / "TwistStamped",
    TransformStamped => "geometry_msgs" / "TransformStamped",
    JointState => "sensor_msgs" / "JointState",
    Image => "sensor_msgs" / "Image",
    CompressedImage => "sensor_msgs" / "CompressedImage",
    CameraInfo => "sensor_msgs" / "CameraInfo",
    Float64MultiArray => "std_msgs" / "Float64MultiArray",
    StringMessage => "std_msgs" / "String",
    TFMessage => "tf2_msgs" / "TFMessage",
    Marker => "visualization_msgs" / "Marker",
    MarkerArray => "visualization_msgs" / "MarkerArray",
    DiagnosticArray => "diagnostic_msgs" / "DiagnosticArray",
);

/// A message type with its `.msg` definition: what a recorder writes as
/// the channel's `ros2msg` schema ([`MsgDefinition::ros2msg`]).
pub trait RosDefinition: RosMessage {
    /// The type's definition, with the types it uses.
    const DEFINITION: &'static MsgDefinition;
}

macro_rules! ros_definition {
    ($($t:ty => $def:ident),* $(,)?) => {
        $(
            impl RosDefinition for $t {
                const DEFINITION: &'static MsgDefinition = &definitions::$def;
            }
        )*
    };
}

ros_definition!(
    Clock => CLOCK,
    PoseWithCovarianceStamped => POSE_WITH_COVARIANCE_STAMPED,
    PoseArray => POSE_ARRAY,
    Twist => TWIST,
    TwistStamped => TWIST_STAMPED,
    TransformStamped => TRANSFORM_STAMPED,
    JointState => JOINT_STATE,
    Image => IMAGE,
    CompressedImage => COMPRESSED_IMAGE,
    CameraInfo => CAMERA_INFO,
    Float64MultiArray => FLOAT64_MULTI_ARRAY,
    StringMessage => STRING,
    TFMessage => TF_MESSAGE,
    Marker => MARKER,
    MarkerArray => MARKER_ARRAY,
    DiagnosticArray => DIAGNOSTIC_ARRAY,
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_definition_names_the_type_it_belongs_to() {
        fn same<T: RosDefinition>() {
            assert_eq!(T::DEFINITION.type_name(), T::type_name());
        }
        same::<Clock>();
        same::<PoseWithCovarianceStamped>();
        same::<PoseArray>();
        same::<Twist>();
        same::<TwistStamped>();
        same::<TransformStamped>();
        same::<JointState>();
        same::<Image>();
        same::<CompressedImage>();
        same::<CameraInfo>();
        same::<Float64MultiArray>();
        same::<StringMessage>();
        same::<TFMessage>();
        same::<Marker>();
        same::<MarkerArray>();
        same::<DiagnosticArray>();
    }

    #[test]
    fn yaw_of_a_quaternion() {
        let half = 0.6_f64 / 2.0;
        let p = Pose {
            position: Point::default(),
            orientation: Quaternion { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() },
        };
        assert!((p.yaw() - 0.6).abs() < 1e-12);
        assert!(p.is_finite());
    }

    #[test]
    fn images_of_every_readable_encoding_become_the_same_grey_levels() {
        let grey = [10u8, 200, 30, 40, 250, 60];
        let mono = Image {
            height: 2,
            width: 3,
            encoding: "mono8".into(),
            step: 4,
            data: vec![10, 200, 30, 0, 40, 250, 60, 0],
            ..Default::default()
        };
        assert_eq!(mono.to_gray().unwrap(), grey);
        let rgb: Vec<u8> = grey.iter().flat_map(|&g| [g, g, g]).collect();
        let rgb = Image { height: 2, width: 3, encoding: "rgb8".into(), step: 9, data: rgb, ..Default::default() };
        assert_eq!(rgb.to_gray().unwrap(), grey);
        // Pure red is darker than pure green in luma; bgr8 swaps the channels.
        let red = Image {
            height: 1,
            width: 1,
            encoding: "rgb8".into(),
            step: 3,
            data: vec![255, 0, 0],
            ..Default::default()
        };
        let blue = Image { encoding: "bgr8".into(), ..red.clone() };
        assert_eq!(red.to_gray().unwrap(), [76]);
        assert_eq!(blue.to_gray().unwrap(), [29]);
    }

    #[test]
    fn unreadable_images_say_why() {
        let ok =
            Image { height: 2, width: 2, encoding: "mono8".into(), step: 2, data: vec![0; 4], ..Default::default() };
        assert!(ok.problem().is_none());
        let short = Image { data: vec![0; 3], ..ok.clone() };
        assert!(short.problem().unwrap().contains("3 bytes"), "{:?}", short.problem());
        assert!(short.to_gray().is_none());
        let narrow = Image { step: 1, ..ok.clone() };
        assert!(narrow.problem().unwrap().contains("step 1"));
        let depth = Image { encoding: "16UC1".into(), ..ok.clone() };
        assert!(depth.problem().unwrap().contains("16UC1"));
        let empty = Image { width: 0, ..ok };
        assert!(empty.problem().unwrap().contains("empty"));
    }

    #[test]
    fn times_round_trip_to_the_nanosecond() {
        for t in [0.0, 0.01, 1.5, 477.123456789, 3374.99, -2.25] {
            let back = Time::from_secs(t).as_secs();
            assert!((back - t).abs() <= 0.6e-9, "{t} -> {back}");
        }
        assert_eq!(Time::from_secs(1.9999999999), Time { sec: 2, nanosec: 0 });
        assert_eq!(Time::from_secs(f64::NAN), Time::default());
    }

    fn cdr<T: Serialize>(value: &T) -> Vec<u8> {
        cdr_encoding::to_vec::<T, byteorder::LittleEndian>(value).unwrap()
    }

    fn from_cdr<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> T {
        cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(bytes).unwrap().0
    }

    #[test]
    fn fixed_arrays_have_no_length_on_the_wire() {
        // Header 13 bytes, two u32 to 24, an empty string to 29, an empty
        // sequence (aligned to 4) to 36, then k, r, p (aligned to 8):
        // 40 + 8 × 30 = 280, two u32 to 288, the region of interest to 305.
        let info = CameraInfo::default();
        assert_eq!(cdr(&info).len(), 305);
        let mut full = info.clone();
        full.k = [600.0, 0.0, 320.0, 0.0, 600.0, 240.0, 0.0, 0.0, 1.0];
        full.d = vec![0.1, -0.2, 0.0, 0.0, 0.05];
        full.distortion_model = "plumb_bob".into();
        assert_eq!(from_cdr::<CameraInfo>(&cdr(&full)), full);
    }

    #[test]
    fn markers_and_transforms_round_trip() {
        let header = Header { stamp: Time { sec: 3, nanosec: 7 }, frame_id: "world".into() };
        let marker = Marker {
            header: header.clone(),
            ns: "robot spheres".into(),
            id: 4,
            kind: Marker::SPHERE,
            scale: Vector3 { x: 0.2, y: 0.2, z: 0.2 },
            color: ColorRGBA { r: 1.0, g: 0.5, b: 0.0, a: 0.8 },
            points: vec![Point { x: 1.0, y: 2.0, z: 3.0 }],
            text: "stop".into(),
            ..Default::default()
        };
        let array = MarkerArray { markers: vec![marker.clone(), Marker { id: 5, ..marker }] };
        assert_eq!(from_cdr::<MarkerArray>(&cdr(&array)), array);
        let tf = TFMessage {
            transforms: vec![TransformStamped {
                header,
                child_frame_id: "base_link".into(),
                transform: Transform {
                    translation: Vector3 { x: 1.0, y: -2.0, z: 0.0 },
                    rotation: Quaternion::default(),
                },
            }],
        };
        assert_eq!(from_cdr::<TFMessage>(&cdr(&tf)), tf);
        // The `type` field keeps its ROS name in self-describing formats.
        assert!(serde_json::to_string(&array.markers[0]).unwrap().contains("\"type\":2"));
    }

    #[test]
    fn types_name_themselves_as_ros_does() {
        assert_eq!(TFMessage::type_name(), "tf2_msgs/msg/TFMessage");
        assert_eq!(StringMessage::type_name(), "std_msgs/msg/String");
        assert_eq!(DiagnosticArray::type_name(), "diagnostic_msgs/msg/DiagnosticArray");
    }

    #[test]
    fn covariance_is_a_fixed_array_of_36() {
        let mut c = Covariance::default();
        c.0[35] = 2.5;
        let v = serde_json::to_value(c).unwrap();
        assert_eq!(v.as_array().unwrap().len(), 36);
        let back: Covariance = serde_json::from_value(v).unwrap();
        assert_eq!(back, c);
        assert!(serde_json::from_str::<Covariance>("[1.0, 2.0]").is_err());
    }
}
