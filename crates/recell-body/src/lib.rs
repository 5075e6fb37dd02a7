//! Body-tracker recordings, read into recell's per-body skeleton frames.
//!
//! - [`read_ntu`]: NTU RGB+D `.skeleton` files (below).
//! - [`kinect_csv`]: Kinect V2 CSV exports, with or without timestamps,
//!   whose columns a small mapping file names.
//! - [`azure_json`]: the Azure Kinect Body Tracking SDK's offline
//!   processor JSON (32 joints, mapped onto the 25).
//! - [`guard`]: the implausible-jump rule and the bone envelope that keep
//!   a recorded body's capsules safe.
//!
//! [`read_ntu`] reads the NTU RGB+D `.skeleton` text format (Shahroudy et
//! al., CVPR 2016; the layout of the dataset's `read_skeleton_file.m`): a
//! Kinect V2 recording with several bodies per frame. The layout, one item
//! per line:
//!
//! ```text
//! <frames>
//! per frame:  <bodies>
//!   per body: <bodyID> <clippedEdges> <handLeftConfidence> <handLeftState>
//!             <handRightConfidence> <handRightState> <isRestricted> <leanX> <leanY> <trackingState>
//!             <joints = 25>
//!             per joint: <x> <y> <z> <depthX> <depthY> <colorX> <colorY>
//!                        <orientationW> <orientationX> <orientationY> <orientationZ> <trackingState>
//! ```
//!
//! Positions are metres in the camera frame; joints are in Kinect V2
//! `JointType` order, as [`recell_core::skeleton::JointId`]. The format
//! carries no timestamps: frames are taken at the nominal 30 Hz of the
//! Kinect V2 ([`NTU_FRAME_RATE_HZ`]), or at a rate given. Every error names
//! the 1-based line and what was expected there.

pub mod azure_json;
pub mod guard;
pub mod kinect_csv;

use nalgebra::Point3;
use recell_core::limits::POSITION_M;
use recell_core::skeleton::{JOINT_COUNT, SkeletonFrame, TrackingState};
use thiserror::Error;

/// The Kinect V2's nominal frame rate, Hz (NTU files have no timestamps).
pub const NTU_FRAME_RATE_HZ: f64 = 30.0;

/// Values on a body's header line.
const BODY_FIELDS: usize = 10;
/// Values on a joint's line.
const JOINT_FIELDS: usize = 12;

/// What can be wrong with a recording.
#[derive(Debug, Error, PartialEq)]
pub enum BodyError {
    /// A line does not hold what the format puts there.
    #[error("{source_name}: line {line}: {reason}")]
    Malformed {
        /// File name.
        source_name: String,
        /// 1-based line.
        line: usize,
        /// What was expected.
        reason: String,
    },
    /// A JSON document does not hold what the format puts there.
    #[error("{source_name}: {path}: {reason}")]
    Json {
        /// File name.
        source_name: String,
        /// JSON path of the value (or the line and column of a syntax error).
        path: String,
        /// What was expected.
        reason: String,
    },
    /// The rate given is not a positive number.
    #[error("frame rate {0} Hz must be positive and finite")]
    BadRate(f64),
    /// A column-mapping file is not valid.
    #[error("{source_name}: {reason}")]
    BadMapping {
        /// File name.
        source_name: String,
        /// What is wrong.
        reason: String,
    },
}

/// One body in one frame, with the tracker's id for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedBody {
    /// The tracker's body id (stable while the body stays tracked).
    pub body_id: u64,
    /// The frame index in the recording (0-based).
    pub frame_index: usize,
    /// Joints in the camera frame, time from the frame index and rate.
    pub skeleton: SkeletonFrame,
}

/// A whole recording.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyRecording {
    /// Frames in the file.
    pub frames: usize,
    /// Every body of every frame, in file order (frames in order, the
    /// bodies of a frame interleaved as the tracker wrote them).
    pub bodies: Vec<TrackedBody>,
}

impl BodyRecording {
    /// The distinct body ids, in order of first appearance.
    pub fn body_ids(&self) -> Vec<u64> {
        let mut ids = Vec::new();
        for b in &self.bodies {
            if !ids.contains(&b.body_id) {
                ids.push(b.body_id);
            }
        }
        ids
    }

    /// One body's frames in time order.
    pub fn track(&self, body_id: u64) -> Vec<&TrackedBody> {
        self.bodies.iter().filter(|b| b.body_id == body_id).collect()
    }
}

/// Lines of the file with their 1-based numbers, blank lines skipped.
struct Lines<'a> {
    inner: std::iter::Enumerate<std::str::Lines<'a>>,
    source_name: &'a str,
    last: usize,
}

impl<'a> Lines<'a> {
    fn error(&self, line: usize, reason: impl Into<String>) -> BodyError {
        BodyError::Malformed { source_name: self.source_name.to_string(), line, reason: reason.into() }
    }

    /// The next non-blank line, or an error saying what was expected.
    fn next(&mut self, expected: &str) -> Result<(usize, &'a str), BodyError> {
        for (i, text) in self.inner.by_ref() {
            self.last = i + 1;
            if !text.trim().is_empty() {
                return Ok((i + 1, text.trim()));
            }
        }
        Err(self.error(self.last + 1, format!("the file ends where {expected} was expected")))
    }

    /// A line holding one count.
    fn count(&mut self, what: &str) -> Result<(usize, usize), BodyError> {
        let (line, text) = self.next(what)?;
        let n = text.parse::<usize>().map_err(|_| self.error(line, format!("`{text}` is not {what}")))?;
        Ok((line, n))
    }

    /// A line of exactly `n` whitespace-separated numbers.
    fn numbers<const N: usize>(&mut self, what: &str) -> Result<(usize, [f64; N]), BodyError> {
        let (line, text) = self.next(what)?;
        let mut out = [0.0; N];
        let mut k = 0;
        for field in text.split_whitespace() {
            if k == N {
                return Err(self.error(line, format!("{what}: more than {N} values")));
            }
            out[k] =
                field.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                    self.error(line, format!("{what}: value {} `{field}` is not a finite number", k + 1))
                })?;
            k += 1;
        }
        if k != N {
            return Err(self.error(line, format!("{what}: {k} values, {N} expected")));
        }
        Ok((line, out))
    }
}

/// Reads an NTU RGB+D `.skeleton` file's text. `source_name` is used in
/// errors; frames are `1 / rate_hz` apart. Camera index 0.
pub fn read_ntu(text: &str, source_name: &str, rate_hz: f64) -> Result<BodyRecording, BodyError> {
    if !(rate_hz > 0.0 && rate_hz.is_finite()) {
        return Err(BodyError::BadRate(rate_hz));
    }
    let mut lines = Lines { inner: text.lines().enumerate(), source_name, last: 0 };
    let (_, frames) = lines.count("the frame count")?;
    let mut bodies = Vec::new();
    for frame_index in 0..frames {
        let time_s = frame_index as f64 / rate_hz;
        let (_, body_count) = lines.count(&format!("the body count of frame {}", frame_index + 1))?;
        for _ in 0..body_count {
            let (line, text) = lines.next("a body header")?;
            let fields: Vec<&str> = text.split_whitespace().collect();
            if fields.len() != BODY_FIELDS {
                return Err(lines.error(line, format!("body header: {} values, {BODY_FIELDS} expected", fields.len())));
            }
            let body_id = fields[0]
                .parse::<u64>()
                .map_err(|_| lines.error(line, format!("body id `{}` is not a non-negative integer", fields[0])))?;
            let (line, joints) = lines.count("the joint count")?;
            if joints != JOINT_COUNT {
                return Err(lines.error(line, format!("{joints} joints, the Kinect V2 has {JOINT_COUNT}")));
            }
            let mut skeleton = SkeletonFrame::empty(time_s, 0);
            for j in 0..JOINT_COUNT {
                let (line, v) = lines.numbers::<JOINT_FIELDS>(&format!("joint {j}"))?;
                let code = v[JOINT_FIELDS - 1];
                let state = (code.fract() == 0.0 && (0.0..=2.0).contains(&code))
                    .then(|| TrackingState::from_code(code as u8))
                    .flatten()
                    .ok_or_else(|| lines.error(line, format!("joint {j}: tracking state {code} is not 0, 1 or 2")))?;
                for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
                    POSITION_M
                        .check(&format!("joint {j} {axis}"), v[k])
                        .map_err(|e| lines.error(line, e.to_string()))?;
                }
                skeleton.joints[j] = Point3::new(v[0], v[1], v[2]);
                skeleton.states[j] = state;
            }
            bodies.push(TrackedBody { body_id, frame_index, skeleton });
        }
    }
    if let Some((i, extra)) = lines.inner.find(|(_, t)| !t.trim().is_empty()) {
        return Err(lines.error(i + 1, format!("`{}` after the last of {frames} frames", extra.trim())));
    }
    Ok(BodyRecording { frames, bodies })
}
