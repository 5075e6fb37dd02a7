//! The `.msg` definitions of the messages recell exchanges, and the
//! `ros2msg` text that names a type with every type it uses, as rosbag2
//! writes it into an MCAP schema.
//!
//! Source: the `.msg` files of `ros2/common_interfaces` (Jazzy:
//! `std_msgs`, `geometry_msgs`, `sensor_msgs`, `diagnostic_msgs`,
//! `visualization_msgs`), `ros2/geometry2` (`tf2_msgs`) and
//! `ros2/rcl_interfaces` (`builtin_interfaces`, `rosgraph_msgs`): the
//! fields, constants and defaults as written there, without their comments.

/// One `.msg` definition: the type, its text, and the types its fields use.
#[derive(Debug)]
pub struct MsgDefinition {
    /// The package (`geometry_msgs`).
    pub package: &'static str,
    /// The type's name within the package (`Pose`).
    pub name: &'static str,
    /// The `.msg` text: one field or constant a line.
    pub text: &'static str,
    /// The message types the fields use (not the primitive types).
    pub uses: &'static [&'static MsgDefinition],
}

/// The line rosbag2 puts between two definitions: 80 `=`.
const DELIMITER: &str = "================================================================================";

impl MsgDefinition {
    /// `package/msg/Name`.
    pub fn type_name(&self) -> String {
        format!("{}/msg/{}", self.package, self.name)
    }

    /// The complete definition in rosbag2's `ros2msg` form: this type's text,
    /// then for each type it uses (depth first, each once) a line of 80 `=`,
    /// `MSG: package/msg/Name` and that type's text.
    pub fn ros2msg(&self) -> String {
        let mut out = self.text.to_string();
        let mut seen: Vec<*const MsgDefinition> = vec![self as *const _];
        self.append_uses(&mut out, &mut seen);
        out
    }

    fn append_uses(&self, out: &mut String, seen: &mut Vec<*const MsgDefinition>) {
        for dep in self.uses {
            let key = *dep as *const MsgDefinition;
            if seen.contains(&key) {
                continue;
            }
            seen.push(key);
            if !out.ends_with('\n') {
                out.push('\n');
            }
            out.push_str(DELIMITER);
            out.push('\n');
            out.push_str("MSG: ");
            out.push_str(&dep.type_name());
            out.push('\n');
            out.push_str(dep.text);
            dep.append_uses(out, seen);
        }
    }
}

macro_rules! definition {
    ($id:ident, $package:literal / $name:literal, [$($use:ident),*], $text:literal) => {
        #[doc = concat!("`", $package, "/msg/", $name, "`.")]
        pub static $id: MsgDefinition =
            MsgDefinition { package: $package, name: $name, text: $text, uses: &[$(&$use),*] };
    };
}

definition!(TIME, "builtin_interfaces" / "Time", [], "int32 sec\nuint32 nanosec\n");
definition!(DURATION, "builtin_interfaces" / "Duration", [], "int32 sec\nuint32 nanosec\n");
definition!(CLOCK, "rosgraph_msgs" / "Clock", [TIME], "builtin_interfaces/Time clock\n");
definition!(HEADER, "std_msgs" / "Header", [TIME], "builtin_interfaces/Time stamp\nstring frame_id\n");
definition!(STRING, "std_msgs" / "String", [], "string data\n");
definition!(COLOR_RGBA, "std_msgs" / "ColorRGBA", [], "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n");
definition!(
    MULTI_ARRAY_DIMENSION,
    "std_msgs" / "MultiArrayDimension",
    [],
    "string label\nuint32 size\nuint32 stride\n"
);
definition!(
    MULTI_ARRAY_LAYOUT,
    "std_msgs" / "MultiArrayLayout",
    [MULTI_ARRAY_DIMENSION],
    "MultiArrayDimension[] dim\nuint32 data_offset\n"
);
definition!(
    FLOAT64_MULTI_ARRAY,
    "std_msgs" / "Float64MultiArray",
    [MULTI_ARRAY_LAYOUT],
    "MultiArrayLayout layout\nfloat64[] data\n"
);
definition!(POINT, "geometry_msgs" / "Point", [], "float64 x\nfloat64 y\nfloat64 z\n");
definition!(VECTOR3, "geometry_msgs" / "Vector3", [], "float64 x\nfloat64 y\nfloat64 z\n");
definition!(QUATERNION, "geometry_msgs" / "Quaternion", [], "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n");
definition!(POSE, "geometry_msgs" / "Pose", [POINT, QUATERNION], "Point position\nQuaternion orientation\n");
definition!(
    POSE_WITH_COVARIANCE,
    "geometry_msgs" / "PoseWithCovariance",
    [POSE],
    "Pose pose\nfloat64[36] covariance\n"
);
definition!(
    POSE_WITH_COVARIANCE_STAMPED,
    "geometry_msgs" / "PoseWithCovarianceStamped",
    [HEADER, POSE_WITH_COVARIANCE],
    "std_msgs/Header header\nPoseWithCovariance pose\n"
);
definition!(POSE_ARRAY, "geometry_msgs" / "PoseArray", [HEADER, POSE], "std_msgs/Header header\nPose[] poses\n");
definition!(TWIST, "geometry_msgs" / "Twist", [VECTOR3], "Vector3 linear\nVector3 angular\n");
definition!(TWIST_STAMPED, "geometry_msgs" / "TwistStamped", [HEADER, TWIST], "std_msgs/Header header\nTwist twist\n");
definition!(
    TRANSFORM,
    "geometry_msgs" / "Transform",
    [VECTOR3, QUATERNION],
    "Vector3 translation\nQuaternion rotation\n"
);
definition!(
    TRANSFORM_STAMPED,
    "geometry_msgs" / "TransformStamped",
    [HEADER, TRANSFORM],
    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"
);
definition!(TF_MESSAGE, "tf2_msgs" / "TFMessage", [TRANSFORM_STAMPED], "geometry_msgs/TransformStamped[] transforms\n");
definition!(
    JOINT_STATE,
    "sensor_msgs" / "JointState",
    [HEADER],
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n"
);
definition!(
    IMAGE,
    "sensor_msgs" / "Image",
    [HEADER],
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n"
);
definition!(
    COMPRESSED_IMAGE,
    "sensor_msgs" / "CompressedImage",
    [HEADER],
    "std_msgs/Header header\nstring format\nuint8[] data\n"
);
definition!(
    REGION_OF_INTEREST,
    "sensor_msgs" / "RegionOfInterest",
    [],
    "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
);
definition!(
    CAMERA_INFO,
    "sensor_msgs" / "CameraInfo",
    [HEADER, REGION_OF_INTEREST],
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\n\
     float64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n"
);
definition!(UV_COORDINATE, "visualization_msgs" / "UVCoordinate", [], "float32 u\nfloat32 v\n");
definition!(MESH_FILE, "visualization_msgs" / "MeshFile", [], "string filename\nuint8[] data\n");
definition!(
    MARKER,
    "visualization_msgs" / "Marker",
    [HEADER, POSE, VECTOR3, COLOR_RGBA, DURATION, POINT, COMPRESSED_IMAGE, UV_COORDINATE, MESH_FILE],
    "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\n\
     int32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\n\
     int32 TRIANGLE_LIST=11\nint32 ARROW_STRIP=12\n\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n\n\
     std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\n\
     geometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\n\
     geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\n\
     sensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n\
     MeshFile mesh_file\nbool mesh_use_embedded_materials\n"
);
definition!(MARKER_ARRAY, "visualization_msgs" / "MarkerArray", [MARKER], "Marker[] markers\n");
definition!(KEY_VALUE, "diagnostic_msgs" / "KeyValue", [], "string key\nstring value\n");
definition!(
    DIAGNOSTIC_STATUS,
    "diagnostic_msgs" / "DiagnosticStatus",
    [KEY_VALUE],
    "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\n\nbyte level\nstring name\nstring message\n\
     string hardware_id\nKeyValue[] values\n"
);
definition!(
    DIAGNOSTIC_ARRAY,
    "diagnostic_msgs" / "DiagnosticArray",
    [HEADER, DIAGNOSTIC_STATUS],
    "std_msgs/Header header\nDiagnosticStatus[] status\n"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_complete_definition_names_each_dependency_once_after_its_delimiter() {
        let text = TF_MESSAGE.ros2msg();
        assert!(text.starts_with("geometry_msgs/TransformStamped[] transforms\n"));
        for dep in [
            "geometry_msgs/msg/TransformStamped",
            "std_msgs/msg/Header",
            "builtin_interfaces/msg/Time",
            "geometry_msgs/msg/Transform",
            "geometry_msgs/msg/Vector3",
            "geometry_msgs/msg/Quaternion",
        ] {
            let marker = format!("{DELIMITER}\nMSG: {dep}\n");
            assert_eq!(text.matches(&marker).count(), 1, "{dep} in\n{text}");
        }
        assert_eq!(text.matches("MSG: ").count(), 6);
        // Header is used by Marker and by CompressedImage: written once.
        assert_eq!(MARKER_ARRAY.ros2msg().matches("MSG: std_msgs/msg/Header\n").count(), 1);
        assert_eq!(STRING.ros2msg(), "string data\n");
    }
}
