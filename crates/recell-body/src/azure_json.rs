//! The JSON that the Azure Kinect Body Tracking SDK's offline processor
//! (`offline_processor <input.mkv> <output.json>`, Azure-Kinect-Samples)
//! writes:
//!
//! ```text
//! { "k4abt_sdk_version": "1.1.2", "source_file": "...", "start_offset_usec": 0,
//!   "joint_names": [32 names], "bone_list": [[parent, child], ...],
//!   "frames": [ { "frame_id": 0, "timestamp_usec": 2366, "num_bodies": 2,
//!                 "bodies": [ { "body_id": 1,
//!                               "joint_positions": [[x, y, z] × 32],      (mm, depth camera frame)
//!                               "joint_orientations": [[w, x, y, z] × 32],
//!                               "joint_confidence": [level × 32] } ] } ] }   (optional)
//! ```
//!
//! Only `frames`, and in each frame `timestamp_usec` and `bodies`, and in
//! each body `body_id` and `joint_positions` are required. `frame_id` and
//! `num_bodies`, when present, must agree with the file (frame ids
//! increase; a gap is a dropped frame and is kept as a gap in time).
//! Positions are millimetres and become metres. The offline processor does
//! not write confidence levels; variants of it do, as `joint_confidence`
//! or `confidence_level` (`k4abt_joint_confidence_level_t`, 0–3). Without
//! them every joint counts as tracked.
//!
//! The 32 joints map onto recell's 25 Kinect V2 joints by
//! [`recell_core::skeleton::AZURE_TO_KINECT_V2`]: `PELVIS` → `SpineBase`,
//! `SPINE_NAVEL` → `SpineMid`, the midpoint of the clavicles →
//! `SpineShoulder`, the limbs, `NECK`, `HEAD`, hand tips and thumbs one to
//! one; `SPINE_CHEST`, the nose, eyes and ears are dropped.
//!
//! Times are `timestamp_usec / 10⁶` s, the device clock. Every error names
//! the JSON path (`frames[3].bodies[1].joint_positions[7][2]`) and, for a
//! syntax error, the line and column.

use nalgebra::Point3;
use recell_core::limits::POSITION_M;
use recell_core::skeleton::{AZURE_JOINT_COUNT, from_azure_kinect};
use serde_json::Value;

use crate::{BodyError, BodyRecording, TrackedBody};

/// A located error.
fn at(source_name: &str, path: &str, reason: impl Into<String>) -> BodyError {
    BodyError::Json { source_name: source_name.to_string(), path: path.to_string(), reason: reason.into() }
}

/// A required member of an object.
fn member<'a>(source_name: &str, object: &'a Value, path: &str, key: &str) -> Result<&'a Value, BodyError> {
    object.get(key).ok_or_else(|| at(source_name, path, format!("missing `{key}`")))
}

/// A non-negative integer.
fn integer(source_name: &str, v: &Value, path: &str) -> Result<u64, BodyError> {
    v.as_u64().ok_or_else(|| at(source_name, path, format!("`{v}` is not a non-negative integer")))
}

/// An array of exactly `n` items.
fn array_of<'a>(source_name: &str, v: &'a Value, path: &str, n: usize) -> Result<&'a [Value], BodyError> {
    let items = v.as_array().ok_or_else(|| at(source_name, path, "not an array"))?;
    if items.len() != n {
        return Err(at(source_name, path, format!("{} items, {n} expected", items.len())));
    }
    Ok(items)
}

/// Reads the offline processor's JSON text. `source_name` is used in
/// errors. Camera index 0.
pub fn read_azure_json(text: &str, source_name: &str) -> Result<BodyRecording, BodyError> {
    let root: Value = serde_json::from_str(text)
        .map_err(|e| at(source_name, &format!("line {}, column {}", e.line(), e.column()), format!("not JSON: {e}")))?;
    if !root.is_object() {
        return Err(at(source_name, "$", "the document is not an object"));
    }
    let frames = member(source_name, &root, "$", "frames")?
        .as_array()
        .ok_or_else(|| at(source_name, "frames", "not an array"))?;
    let mut bodies = Vec::new();
    let mut last: Option<(f64, Option<u64>)> = None;
    for (f, frame) in frames.iter().enumerate() {
        let fpath = format!("frames[{f}]");
        if !frame.is_object() {
            return Err(at(source_name, &fpath, "not an object"));
        }
        let stamp_path = format!("{fpath}.timestamp_usec");
        let stamp = member(source_name, frame, &fpath, "timestamp_usec")?;
        let time_s = stamp
            .as_f64()
            .filter(|t| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| at(source_name, &stamp_path, format!("`{stamp}` is not a non-negative number")))?
            * 1e-6;
        let frame_id =
            frame.get("frame_id").map(|v| integer(source_name, v, &format!("{fpath}.frame_id"))).transpose()?;
        if let Some((t0, id0)) = last {
            if time_s < t0 {
                return Err(at(source_name, &stamp_path, format!("{time_s} s is before the previous frame's {t0} s")));
            }
            if let (Some(id), Some(id0)) = (frame_id, id0)
                && id <= id0
            {
                return Err(at(
                    source_name,
                    &format!("{fpath}.frame_id"),
                    format!("{id} does not follow the previous frame's {id0}"),
                ));
            }
        }
        last = Some((time_s, frame_id));
        let list = member(source_name, frame, &fpath, "bodies")?
            .as_array()
            .ok_or_else(|| at(source_name, &format!("{fpath}.bodies"), "not an array"))?;
        if let Some(n) = frame.get("num_bodies") {
            let n = integer(source_name, n, &format!("{fpath}.num_bodies"))?;
            if n != list.len() as u64 {
                return Err(at(
                    source_name,
                    &format!("{fpath}.num_bodies"),
                    format!("{n}, but `bodies` holds {}", list.len()),
                ));
            }
        }
        for (b, body) in list.iter().enumerate() {
            let bpath = format!("{fpath}.bodies[{b}]");
            if !body.is_object() {
                return Err(at(source_name, &bpath, "not an object"));
            }
            let body_id =
                integer(source_name, member(source_name, body, &bpath, "body_id")?, &format!("{bpath}.body_id"))?;
            if bodies[bodies.len().saturating_sub(b)..].iter().any(|x: &TrackedBody| x.body_id == body_id) {
                return Err(at(source_name, &format!("{bpath}.body_id"), format!("body {body_id} twice in one frame")));
            }
            let ppath = format!("{bpath}.joint_positions");
            let positions = array_of(
                source_name,
                member(source_name, body, &bpath, "joint_positions")?,
                &ppath,
                AZURE_JOINT_COUNT,
            )?;
            let mut joints_m = [Point3::origin(); AZURE_JOINT_COUNT];
            for (j, p) in positions.iter().enumerate() {
                let jpath = format!("{ppath}[{j}]");
                let xyz = array_of(source_name, p, &jpath, 3)?;
                for (k, v) in xyz.iter().enumerate() {
                    let kpath = format!("{jpath}[{k}]");
                    let mm = v
                        .as_f64()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| at(source_name, &kpath, format!("`{v}` is not a finite number")))?;
                    joints_m[j][k] = POSITION_M
                        .check("the position in metres", mm * 1e-3)
                        .map_err(|e| at(source_name, &kpath, e.to_string()))?;
                }
            }
            let mut confidence = [2u8; AZURE_JOINT_COUNT];
            let key = ["joint_confidence", "confidence_level"].into_iter().find(|k| body.get(*k).is_some());
            if let Some(key) = key {
                let cpath = format!("{bpath}.{key}");
                let levels = array_of(source_name, &body[key], &cpath, AZURE_JOINT_COUNT)?;
                for (j, v) in levels.iter().enumerate() {
                    confidence[j] =
                        v.as_u64().filter(|l| *l <= 3).ok_or_else(|| {
                            at(source_name, &format!("{cpath}[{j}]"), format!("`{v}` is not a level 0–3"))
                        })? as u8;
                }
            }
            let skeleton = from_azure_kinect(time_s, 0, &joints_m, &confidence);
            bodies.push(TrackedBody { body_id, frame_index: f, skeleton });
        }
    }
    Ok(BodyRecording { frames: frames.len(), bodies })
}
