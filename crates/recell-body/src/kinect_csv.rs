//! Kinect V2 CSV exports, described by a column-mapping file.
//!
//! Tools that export Kinect V2 bodies to CSV name their columns in many
//! ways. A small TOML file ([`CsvMapping`]) says where things are:
//!
//! ```toml
//! time = "Time"              # optional: without it, frames are 1/rate_hz apart
//! time_scale_s = 0.001       # seconds per unit of the time column (ms here)
//! rate_hz = 30.0             # the nominal rate when there is no time column
//! body = "BodyId"            # optional: several people, one row per body and frame
//! x = "{joint}_X"            # column templates; {joint} is the Kinect V2 name
//! y = "{joint}_Y"            #   (SpineBase, …, ThumbRight) or its rename below
//! z = "{joint}_Z"
//! state = "{joint}_State"    # optional: 0, 1, 2 or NotTracked, Inferred, Tracked
//! position_scale_m = 1.0     # metres per unit of the positions
//! [names]                    # optional renames of joints in the templates
//! SpineBase = "SPINE_BASE"
//! ```
//!
//! Rows that share a time are one frame; two bodies interleaved under one
//! timestamp stay two bodies, told apart by the body column. Without a
//! time column, a frame ends when a body id already seen in it comes again
//! (or at every row when there is no body column either), and frame `k` is
//! at `k / rate_hz`. A joint whose three cells are empty is `NotTracked`;
//! without a state column, the others are `Tracked`. Times must not
//! decrease. Every error names the line and the column.

use std::collections::BTreeMap;

use nalgebra::Point3;
use recell_core::limits::{POSITION_M, RATE_HZ, Range, show};
use recell_core::skeleton::{JOINT_COUNT, JointId, SkeletonFrame, TrackingState};
use serde::Deserialize;

use crate::{BodyError, BodyRecording, NTU_FRAME_RATE_HZ, TrackedBody};

/// Where a CSV export keeps each quantity (see the module documentation).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CsvMapping {
    /// Time column, if any.
    pub time: Option<String>,
    /// Seconds per unit of the time column.
    #[serde(default = "one")]
    pub time_scale_s: f64,
    /// Frame rate when there is no time column, Hz.
    #[serde(default = "nominal_rate")]
    pub rate_hz: f64,
    /// Body id column, if any.
    pub body: Option<String>,
    /// Template of the x column (`{joint}` is replaced by the joint's name).
    pub x: String,
    /// Template of the y column.
    pub y: String,
    /// Template of the z column.
    pub z: String,
    /// Template of the tracking state column, if any.
    pub state: Option<String>,
    /// Metres per unit of the positions.
    #[serde(default = "one")]
    pub position_scale_m: f64,
    /// Joint names used in the templates instead of the Kinect V2 ones.
    #[serde(default)]
    pub names: BTreeMap<String, String>,
}

/// Scales of the time and position columns (units per second, per metre).
const SCALE: Range = Range::above(0.0, 1e6, "");

fn one() -> f64 {
    1.0
}

fn nominal_rate() -> f64 {
    NTU_FRAME_RATE_HZ
}

impl CsvMapping {
    /// Parses and checks a mapping file's text.
    pub fn parse(text: &str, source_name: &str) -> Result<Self, BodyError> {
        let bad = |reason: String| BodyError::BadMapping { source_name: source_name.to_string(), reason };
        let m: Self = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        for (field, template) in
            [("x", &m.x), ("y", &m.y), ("z", &m.z)].into_iter().chain(m.state.iter().map(|s| ("state", s)))
        {
            if !template.contains("{joint}") {
                return Err(bad(format!("`{field}` = \"{template}\" has no {{joint}}")));
            }
        }
        for (field, v, range) in [
            ("time_scale_s", m.time_scale_s, SCALE),
            ("rate_hz", m.rate_hz, RATE_HZ),
            ("position_scale_m", m.position_scale_m, SCALE),
        ] {
            range.check(&format!("`{field}`"), v).map_err(|e| bad(e.to_string()))?;
        }
        let known: Vec<&str> = JointId::ALL.iter().map(|j| j.name()).collect();
        if let Some(unknown) = m.names.keys().find(|k| !known.contains(&k.as_str())) {
            return Err(bad(format!("[names]: `{unknown}` is not a Kinect V2 joint")));
        }
        Ok(m)
    }

    fn column(&self, template: &str, joint: JointId) -> String {
        let name = self.names.get(joint.name()).map_or(joint.name(), String::as_str);
        template.replace("{joint}", name)
    }
}

/// Column indices of one joint.
struct JointColumns {
    xyz: [usize; 3],
    state: Option<usize>,
}

/// Reads a Kinect V2 CSV export described by `mapping`. `source_name` is
/// used in errors. Camera index 0.
pub fn read_csv(text: &str, source_name: &str, mapping: &CsvMapping) -> Result<BodyRecording, BodyError> {
    let error =
        |line: usize, reason: String| BodyError::Malformed { source_name: source_name.to_string(), line, reason };
    let mut reader = csv::ReaderBuilder::new().has_headers(true).trim(csv::Trim::All).from_reader(text.as_bytes());
    let header = reader.headers().map_err(|e| error(1, e.to_string()))?.clone();
    let find = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| error(1, format!("no column `{name}` in the header")))
    };
    let time = mapping.time.as_deref().map(find).transpose()?;
    let body = mapping.body.as_deref().map(find).transpose()?;
    let mut joints = Vec::with_capacity(JOINT_COUNT);
    for j in JointId::ALL {
        let xyz = [&mapping.x, &mapping.y, &mapping.z].map(|t| find(&mapping.column(t, j)));
        let [x, y, z] = xyz;
        let state = mapping.state.as_ref().map(|t| find(&mapping.column(t, j))).transpose()?;
        joints.push(JointColumns { xyz: [x?, y?, z?], state });
    }
    let mut bodies: Vec<TrackedBody> = Vec::new();
    let mut frame_time: Option<f64> = None;
    let mut ids_in_frame: Vec<u64> = Vec::new();
    let mut frames = 0usize;
    for (k, record) in reader.records().enumerate() {
        let line = k + 2;
        let record = record.map_err(|e| error(line, e.to_string()))?;
        let cell = |i: usize| record.get(i).unwrap_or("");
        let number =
            |i: usize| {
                cell(i).parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                    error(line, format!("column `{}`: `{}` is not a finite number", &header[i], cell(i)))
                })
            };
        let body_id = match body {
            Some(i) => cell(i)
                .parse::<u64>()
                .map_err(|_| error(line, format!("column `{}`: `{}` is not a body id", &header[i], cell(i))))?,
            None => 0,
        };
        // Which frame the row belongs to.
        let (starts_frame, t) = match time {
            Some(i) => {
                let t = number(i)? * mapping.time_scale_s;
                if !t.is_finite() {
                    return Err(error(line, format!("column `{}`: the time overflows: {} s", &header[i], show(t))));
                }
                match frame_time {
                    Some(prev) if t < prev => {
                        return Err(error(
                            line,
                            format!("column `{}`: time goes back ({t} s after {prev} s)", &header[i]),
                        ));
                    }
                    Some(prev) if t == prev && ids_in_frame.contains(&body_id) => {
                        return Err(error(line, format!("body {body_id} appears twice at {t} s")));
                    }
                    Some(prev) => (t != prev, t),
                    None => (true, t),
                }
            }
            None => (ids_in_frame.is_empty() || ids_in_frame.contains(&body_id), frames as f64 / mapping.rate_hz),
        };
        if starts_frame {
            frames += 1;
            ids_in_frame.clear();
            frame_time = Some(t);
        }
        let frame_index = frames - 1;
        ids_in_frame.push(body_id);
        let mut skeleton = SkeletonFrame::empty(frame_time.unwrap_or(0.0), 0);
        for (j, columns) in joints.iter().enumerate() {
            if columns.xyz.iter().all(|&i| cell(i).is_empty()) {
                continue;
            }
            let [x, y, z] = columns.xyz;
            let p = Point3::new(number(x)?, number(y)?, number(z)?) * mapping.position_scale_m;
            for (k, i) in columns.xyz.into_iter().enumerate() {
                POSITION_M
                    .check(&format!("column `{}` (scaled to metres)", &header[i]), p[k])
                    .map_err(|e| error(line, e.to_string()))?;
            }
            skeleton.joints[j] = p;
            skeleton.states[j] = match columns.state {
                None => TrackingState::Tracked,
                Some(i) => parse_state(cell(i)).ok_or_else(|| {
                    error(line, format!("column `{}`: `{}` is not a tracking state", &header[i], cell(i)))
                })?,
            };
        }
        bodies.push(TrackedBody { body_id, frame_index, skeleton });
    }
    Ok(BodyRecording { frames, bodies })
}

/// 0, 1, 2 or the SDK's names.
fn parse_state(text: &str) -> Option<TrackingState> {
    match text {
        "0" | "NotTracked" => Some(TrackingState::NotTracked),
        "1" | "Inferred" => Some(TrackingState::Inferred),
        "2" | "Tracked" => Some(TrackingState::Tracked),
        _ => None,
    }
}
