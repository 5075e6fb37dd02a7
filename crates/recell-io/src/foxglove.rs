//! The Foxglove message schemas recell records, as serde types (JSON
//! encoding), with the JSON Schemas that name them in an MCAP file.
//!
//! Field names and meanings follow Foxglove's published schemas
//! (`foxglove.SceneUpdate`, `foxglove.FrameTransforms`, `foxglove.PoseInFrame`,
//! …), so Foxglove and other MCAP viewers recognise the channels by schema
//! name. The JSON Schemas below are written for recell and describe only the
//! fields recell writes.

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// A time since the epoch (or since the start of a simulation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Timestamp {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds within the second.
    pub nsec: u32,
}

impl Timestamp {
    /// A timestamp from seconds (negative or non-finite values clamp to 0).
    pub fn from_secs(t: f64) -> Self {
        let t = if t.is_finite() { t.max(0.0) } else { 0.0 };
        let sec = t.floor();
        Self { sec: sec as u32, nsec: ((t - sec) * 1e9).round().min(999_999_999.0) as u32 }
    }

    /// Nanoseconds since the epoch.
    pub fn nanos(&self) -> u64 {
        self.sec as u64 * 1_000_000_000 + self.nsec as u64
    }
}

/// Foxglove's `Vector3` (metres, or a size) and `Quaternion` have the
/// fields of `geometry_msgs`' ones, so the recordings' JSON and CDR messages
/// share these types.
pub use recell_msgs::{Quaternion, Vector3};

/// A position and orientation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Pose {
    /// Position.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

/// An RGBA colour, components in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Color {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha.
    pub a: f64,
}

/// A sphere or ellipsoid; `size` is the diameter along each axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpherePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Diameters.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// A cylinder or cone along its local z axis, centred on `pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CylinderPrimitive {
    /// Centre and orientation (z along the axis).
    pub pose: Pose,
    /// Bounding-box size (x, y diameters, z length).
    pub size: Vector3,
    /// Ratio of the bottom diameter to size.x.
    pub bottom_scale: f64,
    /// Ratio of the top diameter to size.x.
    pub top_scale: f64,
    /// Colour.
    pub color: Color,
}

/// A box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CubePrimitive {
    /// Centre and orientation.
    pub pose: Pose,
    /// Edge lengths.
    pub size: Vector3,
    /// Colour.
    pub color: Color,
}

/// A polyline (`type` 0: line strip, 1: loop, 2: segment list).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinePrimitive {
    /// Line type, Foxglove's `LineType` enum value.
    #[serde(rename = "type")]
    pub line_type: u8,
    /// Origin of the points.
    pub pose: Pose,
    /// Thickness in metres (or pixels when scale-invariant).
    pub thickness: f64,
    /// Thickness in pixels, independent of zoom.
    pub scale_invariant: bool,
    /// Vertices.
    pub points: Vec<Vector3>,
    /// Colour of the whole line.
    pub color: Color,
    /// Per-vertex colours (empty: use `color`).
    pub colors: Vec<Color>,
    /// Vertex indices (empty: in order).
    pub indices: Vec<u32>,
}

/// A text label in the scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TextPrimitive {
    /// Position of the text.
    pub pose: Pose,
    /// Always face the camera.
    pub billboard: bool,
    /// Font size.
    pub font_size: f64,
    /// Font size in pixels, independent of zoom.
    pub scale_invariant: bool,
    /// Colour.
    pub color: Color,
    /// The text.
    pub text: String,
}

/// A duration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Duration {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nsec: u32,
}

/// One entity of a 3-D scene, made of primitives in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SceneEntity {
    /// Time of the entity.
    pub timestamp: Timestamp,
    /// Frame of its primitives.
    pub frame_id: String,
    /// Id: replaces an earlier entity with the same id on the channel.
    pub id: String,
    /// Zero: stays until replaced.
    pub lifetime: Duration,
    /// Follow `frame_id` as it moves.
    pub frame_locked: bool,
    /// Key–value pairs for inspection.
    pub metadata: Vec<KeyValuePair>,
    /// Arrows (unused by recell, kept for the schema).
    pub arrows: Vec<Value>,
    /// Boxes.
    pub cubes: Vec<CubePrimitive>,
    /// Spheres.
    pub spheres: Vec<SpherePrimitive>,
    /// Cylinders and cones.
    pub cylinders: Vec<CylinderPrimitive>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Triangle lists (unused by recell).
    pub triangles: Vec<Value>,
    /// Texts.
    pub texts: Vec<TextPrimitive>,
    /// Models (unused by recell).
    pub models: Vec<Value>,
}

/// A key–value pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// Entities to delete from a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneEntityDeletion {
    /// Time of the deletion.
    pub timestamp: Timestamp,
    /// 0: the entity with `id`; 1: all entities.
    #[serde(rename = "type")]
    pub deletion_type: u8,
    /// Id to delete.
    pub id: String,
}

/// An update of a 3-D scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SceneUpdate {
    /// Deletions first.
    pub deletions: Vec<SceneEntityDeletion>,
    /// Entities to add or replace.
    pub entities: Vec<SceneEntity>,
}

/// The pose of a child frame in a parent frame (`parent_from_child`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTransform {
    /// Time of the transform.
    pub timestamp: Timestamp,
    /// Parent frame.
    pub parent_frame_id: String,
    /// Child frame.
    pub child_frame_id: String,
    /// Child origin in the parent frame.
    pub translation: Vector3,
    /// Child orientation in the parent frame.
    pub rotation: Quaternion,
}

/// Several frame transforms at once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct FrameTransforms {
    /// The transforms.
    pub transforms: Vec<FrameTransform>,
}

/// A pose in a named frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseInFrame {
    /// Time of the pose.
    pub timestamp: Timestamp,
    /// Frame the pose is given in.
    pub frame_id: String,
    /// The pose.
    pub pose: Pose,
}

/// A recorded Foxglove message type: its schema name and JSON Schema.
pub trait FoxgloveSchema: Serialize {
    /// The schema name viewers recognise, e.g. `foxglove.SceneUpdate`.
    const NAME: &'static str;
    /// The JSON Schema of the message.
    fn json_schema() -> Value;
}

fn num() -> Value {
    json!({"type": "number"})
}

fn vec3() -> Value {
    json!({"type": "object", "properties": {"x": num(), "y": num(), "z": num()}})
}

fn quat() -> Value {
    json!({"type": "object", "properties": {"x": num(), "y": num(), "z": num(), "w": num()}})
}

fn time() -> Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}}})
}

fn pose() -> Value {
    json!({"type": "object", "properties": {"position": vec3(), "orientation": quat()}})
}

fn color() -> Value {
    json!({"type": "object", "properties": {"r": num(), "g": num(), "b": num(), "a": num()}})
}

fn array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

fn object(title: &str, properties: Value) -> Value {
    json!({"title": title, "type": "object", "properties": properties})
}

fn scene_entity() -> Value {
    let sphere = json!({"type": "object", "properties": {"pose": pose(), "size": vec3(), "color": color()}});
    let cylinder = json!({"type": "object", "properties": {
        "pose": pose(), "size": vec3(), "bottom_scale": num(), "top_scale": num(), "color": color()}});
    let line = json!({"type": "object", "properties": {
        "type": {"type": "integer"}, "pose": pose(), "thickness": num(), "scale_invariant": {"type": "boolean"},
        "points": array(vec3()), "color": color(), "colors": array(color()), "indices": array(json!({"type": "integer"}))}});
    let text = json!({"type": "object", "properties": {
        "pose": pose(), "billboard": {"type": "boolean"}, "font_size": num(), "scale_invariant": {"type": "boolean"},
        "color": color(), "text": {"type": "string"}}});
    json!({"type": "object", "properties": {
        "timestamp": time(), "frame_id": {"type": "string"}, "id": {"type": "string"},
        "lifetime": time(), "frame_locked": {"type": "boolean"},
        "metadata": array(json!({"type": "object", "properties": {"key": {"type": "string"}, "value": {"type": "string"}}})),
        "arrows": array(json!({"type": "object"})), "cubes": array(sphere.clone()), "spheres": array(sphere),
        "cylinders": array(cylinder), "lines": array(line), "triangles": array(json!({"type": "object"})),
        "texts": array(text), "models": array(json!({"type": "object"}))}})
}

impl FoxgloveSchema for SceneUpdate {
    const NAME: &'static str = "foxglove.SceneUpdate";
    fn json_schema() -> Value {
        object(
            "foxglove.SceneUpdate",
            json!({
                "deletions": array(json!({"type": "object", "properties": {
                    "timestamp": time(), "type": {"type": "integer"}, "id": {"type": "string"}}})),
                "entities": array(scene_entity()),
            }),
        )
    }
}

impl FoxgloveSchema for FrameTransforms {
    const NAME: &'static str = "foxglove.FrameTransforms";
    fn json_schema() -> Value {
        object(
            "foxglove.FrameTransforms",
            json!({"transforms": array(json!({"type": "object", "properties": {
                "timestamp": time(), "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
                "translation": vec3(), "rotation": quat()}}))}),
        )
    }
}

impl FoxgloveSchema for PoseInFrame {
    const NAME: &'static str = "foxglove.PoseInFrame";
    fn json_schema() -> Value {
        object("foxglove.PoseInFrame", json!({"timestamp": time(), "frame_id": {"type": "string"}, "pose": pose()}))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamp_from_seconds() {
        let t = Timestamp::from_secs(12.25);
        assert_eq!((t.sec, t.nsec), (12, 250_000_000));
        assert_eq!(t.nanos(), 12_250_000_000);
        assert_eq!(Timestamp::from_secs(-1.0), Timestamp::default());
        assert_eq!(Timestamp::from_secs(f64::NAN), Timestamp::default());
    }

    #[test]
    fn messages_serialise_with_foxglove_field_names() {
        let line = LinePrimitive {
            line_type: 0,
            pose: Pose::default(),
            thickness: 0.01,
            scale_invariant: false,
            points: vec![],
            color: Color { r: 1.0, g: 0.0, b: 0.0, a: 1.0 },
            colors: vec![],
            indices: vec![],
        };
        let v = serde_json::to_value(&line).unwrap();
        assert_eq!(v["type"], 0);
        assert!(v.get("line_type").is_none());
        let schema = SceneUpdate::json_schema();
        assert_eq!(schema["title"], "foxglove.SceneUpdate");
        assert!(schema["properties"]["entities"]["items"]["properties"]["spheres"].is_object());
    }
}
