//! The ROS 2 messages recell exchanges, as serde types whose field order is
//! the CDR wire layout of the `.msg` definitions (ROS 2 Humble–Jazzy).

use serde::de::{SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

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

macro_rules! impl_message {
    ($($t:ty),*) => { $(impl ros2_client::Message for $t {})* };
}
impl_message!(PoseWithCovarianceStamped, PoseArray, JointState, Twist, Float64MultiArray, Image, StringMessage, Clock);

#[cfg(test)]
mod tests {
    use super::*;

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
