//! OpenFace 2.0 FeatureExtraction CSV: header, rows and three sources.
//!
//! OpenFace writes one row per processed frame. Releases up to 2.0.x separate
//! the fields by `", "`, later ones by `","`; names and values are trimmed so
//! both read the same. Columns are found by name, so extra columns (eye and
//! face landmarks, shape parameters, action units) and other orders are
//! fine. The columns used:
//!
//! `frame, timestamp, confidence, success, gaze_0_x, gaze_0_y, gaze_0_z,
//! gaze_1_x, gaze_1_y, gaze_1_z, gaze_angle_x, gaze_angle_y` always (a file
//! without `-gaze` is refused); optional groups, used when present:
//! `face_id` (2.0.0 did not write it; FaceLandmarkVidMulti writes one row
//! per face and frame), `pose_Tx … pose_Rz` (`-pose`; the plane mapping
//! needs it, the angle mapping does not), `eye_lmk_X_0 … eye_lmk_Z_55` (the
//! eyes' centres) and `AU45_r`, `AU45_c` (`-aus`; blinks).
//!
//! Units as OpenFace writes them: timestamp in seconds, gaze vectors unit
//! length in the camera frame (x right, y down, z forward from the camera),
//! gaze angles and head rotation in radians, head position in millimetres.
//! [`GazeSample`] carries metres.
//!
//! Sources: [`read_all`] for a finished file or standard input (any
//! `BufRead`), and [`TailReader`] for a file OpenFace is still writing.

use std::fs::File;
use std::io::{BufRead, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use nalgebra::{Rotation3, Vector2, Vector3};
use serde::Serialize;

use crate::GazeError;

/// Columns every file must have, in the order of the parsed values.
const CORE: [&str; 12] = [
    "frame",
    "timestamp",
    "confidence",
    "success",
    "gaze_0_x",
    "gaze_0_y",
    "gaze_0_z",
    "gaze_1_x",
    "gaze_1_y",
    "gaze_1_z",
    "gaze_angle_x",
    "gaze_angle_y",
];
/// Head pose columns (`-pose`): all or none.
const POSE: [&str; 6] = ["pose_Tx", "pose_Ty", "pose_Tz", "pose_Rx", "pose_Ry", "pose_Rz"];
/// Eye landmarks per eye in OpenFace's 56-point eye model.
const EYE_LANDMARKS_PER_EYE: usize = 28;

/// Where one field of a row goes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    /// Not used.
    Unused,
    /// One of [`CORE`].
    Core(usize),
    /// One of [`POSE`].
    Pose(usize),
    /// `face_id`.
    FaceId,
    /// `AU45_r`, the blink (lid closure) intensity, 0–5.
    Au45Intensity,
    /// `AU45_c`, the blink classification, 0 or 1.
    Au45Presence,
    /// `eye_lmk_X_k`, `eye_lmk_Y_k`, `eye_lmk_Z_k` (mm): eye `k / 28`, axis.
    EyeLandmark { eye: usize, axis: usize },
}

/// Head pose as OpenFace writes it (`-pose`), in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HeadPose {
    /// Head position in the camera frame, m (`pose_T*` / 1000).
    pub position_in_camera_m: Vector3<f64>,
    /// Head rotation (`pose_Rx`, `pose_Ry`, `pose_Rz`), rad.
    pub rotation_rad: Vector3<f64>,
}

impl HeadPose {
    /// The head's orientation in the camera frame, OpenFace's convention
    /// `R = Rx(pose_Rx) · Ry(pose_Ry) · Rz(pose_Rz)`.
    pub fn camera_from_head(&self) -> Rotation3<f64> {
        let r = self.rotation_rad;
        Rotation3::from_axis_angle(&Vector3::x_axis(), r.x)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), r.y)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), r.z)
    }
}

/// One valid OpenFace row, in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GazeSample {
    /// Frame number (1-based as OpenFace counts).
    pub frame: u64,
    /// Face index (0 for FeatureExtraction's single face).
    pub face_id: u32,
    /// Time of the frame since the start of the video or stream, s.
    pub timestamp_s: f64,
    /// Landmark tracker confidence, 0–1.
    pub confidence: f64,
    /// Gaze direction of eye 0 (left in the image), unit, camera frame.
    pub gaze_0_in_camera: Vector3<f64>,
    /// Gaze direction of eye 1 (right in the image), unit, camera frame.
    pub gaze_1_in_camera: Vector3<f64>,
    /// `gaze_angle_x`, `gaze_angle_y`: both eyes' mean direction, rad
    /// (positive y looks down).
    pub gaze_angle_rad: Vector2<f64>,
    /// Head pose, when the file has the pose columns.
    pub head: Option<HeadPose>,
    /// Each eye's centre (mean of its 28 3D eye landmarks), camera frame, m,
    /// when the file has the 3D eye landmarks.
    pub eye_centres_in_camera_m: Option<[Vector3<f64>; 2]>,
    /// `AU45_r` (lid closure intensity, 0–5), when present.
    pub au45_intensity: Option<f64>,
    /// `AU45_c` (blink classified, 0/1), when present.
    pub au45_present: Option<f64>,
}

/// Why rows were skipped, counted by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SkipCounts {
    /// `success = 0`: the tracker lost the face (OpenFace then writes zeros
    /// or constant garbage; neither is used).
    pub failed_tracking: u64,
    /// Confidence under the threshold.
    pub low_confidence: u64,
    /// NaN or infinite values in a used column.
    pub non_finite: u64,
    /// Wrong number of fields or a used field that is not a number.
    pub malformed: u64,
    /// A face other than the one followed.
    pub other_face: u64,
    /// A last line without its newline (a write cut off), not used.
    pub partial_line: u64,
}

impl SkipCounts {
    /// All skipped rows.
    pub fn total(&self) -> u64 {
        self.failed_tracking
            + self.low_confidence
            + self.non_finite
            + self.malformed
            + self.other_face
            + self.partial_line
    }
}

/// Which face of a multi-face file (FaceLandmarkVidMulti) is followed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum FaceChoice {
    /// This `face_id` only.
    Id(u32),
    /// The face of the first row that passes the success and confidence
    /// gates (OpenFace writes a frame's faces in `face_id` order, so this is
    /// the lowest confidently tracked id of the first such frame), kept for
    /// the whole run.
    FirstTracked,
}

/// What the reader keeps and skips.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReaderConfig {
    /// Rows with a lower confidence are skipped (default 0.75: OpenFace's
    /// landmark detector reports 0.9 and more on a face it holds; a face it
    /// is losing, or stale rows after it lost one, come far lower).
    pub min_confidence: f64,
    /// The face followed.
    pub face: FaceChoice,
}

impl Default for ReaderConfig {
    fn default() -> Self {
        Self { min_confidence: 0.75, face: FaceChoice::FirstTracked }
    }
}

/// Which optional column groups a file has.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ColumnSet {
    /// `face_id` (FeatureExtraction since 2.0.1, FaceLandmarkVidMulti).
    pub face_id: bool,
    /// The six `pose_*` columns (`-pose`).
    pub pose: bool,
    /// All 56 3D eye landmarks (`-gaze` writes them).
    pub eye_landmarks_3d: bool,
    /// `AU45_r` (`-aus`).
    pub au45_intensity: bool,
    /// `AU45_c` (`-aus`).
    pub au45_presence: bool,
}

/// Where each used column is in a row, from the header.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    /// For each field index of a row, where it goes.
    slot_of_field: Vec<Slot>,
    field_count: usize,
    set: ColumnSet,
}

impl Columns {
    /// Reads a header line. `line` is the 1-based line number used in errors.
    /// Names are trimmed (OpenFace up to 2.0.x writes a space after each
    /// comma, so every name but the first starts with one).
    pub fn parse(header: &str, line: u64) -> Result<Self, GazeError> {
        let names: Vec<&str> = header.trim_end_matches(['\r', '\n']).split(',').map(str::trim).collect();
        let mut slot_of_field = vec![Slot::Unused; names.len()];
        for (slot, want) in CORE.iter().enumerate() {
            let field = names.iter().position(|n| n == want).ok_or(GazeError::MissingColumn { line, column: want })?;
            slot_of_field[field] = Slot::Core(slot);
        }
        let pose_fields: Vec<Option<usize>> = POSE.iter().map(|want| names.iter().position(|n| n == want)).collect();
        let pose = pose_fields.iter().any(Option::is_some);
        if pose {
            for (slot, field) in pose_fields.iter().enumerate() {
                let field = field.ok_or(GazeError::MissingColumn { line, column: POSE[slot] })?;
                slot_of_field[field] = Slot::Pose(slot);
            }
        }
        let mut set = ColumnSet { pose, ..ColumnSet::default() };
        let mut landmark_counts = [[0usize; 3]; 2];
        for (field, name) in names.iter().enumerate() {
            let slot = match *name {
                "face_id" => {
                    set.face_id = true;
                    Slot::FaceId
                }
                "AU45_r" => {
                    set.au45_intensity = true;
                    Slot::Au45Intensity
                }
                "AU45_c" => {
                    set.au45_presence = true;
                    Slot::Au45Presence
                }
                other => match eye_landmark(other) {
                    Some((eye, axis)) => {
                        landmark_counts[eye][axis] += 1;
                        Slot::EyeLandmark { eye, axis }
                    }
                    None => continue,
                },
            };
            slot_of_field[field] = slot;
        }
        set.eye_landmarks_3d = landmark_counts.iter().flatten().all(|&c| c == EYE_LANDMARKS_PER_EYE);
        if !set.eye_landmarks_3d {
            for slot in &mut slot_of_field {
                if matches!(slot, Slot::EyeLandmark { .. }) {
                    *slot = Slot::Unused;
                }
            }
        }
        Ok(Self { field_count: names.len(), slot_of_field, set })
    }

    /// Number of fields every row must have.
    pub fn field_count(&self) -> usize {
        self.field_count
    }

    /// The optional column groups present.
    pub fn column_set(&self) -> ColumnSet {
        self.set
    }

    /// Parses one data row. Allocation-free. A fixed `config.face` is
    /// applied here; [`FaceChoice::FirstTracked`] is applied by the sources.
    pub fn parse_row(&self, row: &str, config: &ReaderConfig) -> RowOutcome {
        let mut core = [f64::NAN; CORE.len()];
        let mut pose = [f64::NAN; POSE.len()];
        let mut landmark_sum = [[0.0f64; 3]; 2];
        let (mut face_id, mut au45_r, mut au45_c) = (0.0, None, None);
        let mut count = 0;
        for (field, text) in row.trim_end_matches(['\r', '\n']).split(',').enumerate() {
            count += 1;
            let Some(&slot) = self.slot_of_field.get(field) else { continue };
            if slot == Slot::Unused {
                continue;
            }
            // OpenFace writes `-nan`/`nan`/`inf` through iostreams; Rust
            // parses `nan`, `inf` and their signed forms.
            let Ok(v) = text.trim().parse::<f64>() else {
                return RowOutcome::Skipped(SkipReason::Malformed);
            };
            match slot {
                Slot::Unused => {}
                Slot::Core(i) => core[i] = v,
                Slot::Pose(i) => pose[i] = v,
                Slot::FaceId => face_id = v,
                Slot::Au45Intensity => au45_r = Some(v),
                Slot::Au45Presence => au45_c = Some(v),
                Slot::EyeLandmark { eye, axis } => landmark_sum[eye][axis] += v,
            }
        }
        if count != self.field_count {
            return RowOutcome::Skipped(SkipReason::Malformed);
        }
        // Order of checks: who the row belongs to, whether the tracker says
        // it holds a face, then how good it is.
        if !face_id.is_finite() || face_id < 0.0 || face_id.fract() != 0.0 {
            return RowOutcome::Skipped(SkipReason::Malformed);
        }
        if let FaceChoice::Id(id) = config.face
            && face_id as u32 != id
        {
            return RowOutcome::Skipped(SkipReason::OtherFace);
        }
        let [frame, timestamp, confidence, success, ..] = core;
        if success == 0.0 {
            return RowOutcome::Skipped(SkipReason::FailedTracking);
        }
        let landmarks_finite = landmark_sum.iter().flatten().all(|v| v.is_finite());
        let optional_finite = [au45_r, au45_c].iter().flatten().all(|v| v.is_finite());
        let pose_finite = !self.set.pose || pose.iter().all(|v| v.is_finite());
        if core.iter().any(|x| !x.is_finite()) || !pose_finite || !landmarks_finite || !optional_finite {
            return RowOutcome::Skipped(SkipReason::NonFinite);
        }
        if confidence < config.min_confidence {
            return RowOutcome::Skipped(SkipReason::LowConfidence);
        }
        if frame < 0.0 || frame.fract() != 0.0 {
            return RowOutcome::Skipped(SkipReason::Malformed);
        }
        let vec3 = |v: &[f64]| Vector3::new(v[0], v[1], v[2]);
        let head = self
            .set
            .pose
            .then(|| HeadPose { position_in_camera_m: vec3(&pose[0..3]) * 1e-3, rotation_rad: vec3(&pose[3..6]) });
        let eye_centres_in_camera_m = self
            .set
            .eye_landmarks_3d
            .then(|| landmark_sum.map(|s| Vector3::from(s) * (1e-3 / EYE_LANDMARKS_PER_EYE as f64)));
        RowOutcome::Sample(GazeSample {
            frame: frame as u64,
            face_id: face_id as u32,
            timestamp_s: timestamp,
            confidence,
            gaze_0_in_camera: vec3(&core[4..7]),
            gaze_1_in_camera: vec3(&core[7..10]),
            gaze_angle_rad: Vector2::new(core[10], core[11]),
            head,
            eye_centres_in_camera_m,
            au45_intensity: au45_r,
            au45_present: au45_c,
        })
    }
}

/// `eye_lmk_X_k` (3D, mm) → (eye, axis); 2D landmarks (`eye_lmk_x_k`) are
/// not used.
fn eye_landmark(name: &str) -> Option<(usize, usize)> {
    let rest = name.strip_prefix("eye_lmk_")?;
    let (axis, index) = rest.split_once('_')?;
    let axis = ["X", "Y", "Z"].iter().position(|a| *a == axis)?;
    let index: usize = index.parse().ok()?;
    (index < 2 * EYE_LANDMARKS_PER_EYE).then_some((index / EYE_LANDMARKS_PER_EYE, axis))
}

/// Why one row was skipped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SkipReason {
    /// `success = 0`.
    FailedTracking,
    /// Confidence under the threshold.
    LowConfidence,
    /// NaN or infinity in a used column.
    NonFinite,
    /// Wrong field count or a non-numeric used field.
    Malformed,
    /// Another face.
    OtherFace,
    /// A last line without its newline.
    PartialLine,
}

/// The result of parsing one row.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant, reason = "parse_row allocates nothing: the sample stays on the stack")]
pub enum RowOutcome {
    /// A valid sample.
    Sample(GazeSample),
    /// A skipped row and why.
    Skipped(SkipReason),
}

impl SkipCounts {
    /// Counts one skipped row.
    pub fn add(&mut self, reason: SkipReason) {
        match reason {
            SkipReason::FailedTracking => self.failed_tracking += 1,
            SkipReason::LowConfidence => self.low_confidence += 1,
            SkipReason::NonFinite => self.non_finite += 1,
            SkipReason::Malformed => self.malformed += 1,
            SkipReason::OtherFace => self.other_face += 1,
            SkipReason::PartialLine => self.partial_line += 1,
        }
    }
}

/// Everything read from a finished source.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadResult {
    /// The valid samples in file order.
    pub samples: Vec<GazeSample>,
    /// Data rows read (valid and skipped; blank lines not counted).
    pub rows_read: u64,
    /// Skipped rows by reason.
    pub skipped: SkipCounts,
    /// The optional columns of the (last) header.
    pub columns: ColumnSet,
    /// The face followed, once one passed the gates.
    pub followed_face: Option<u32>,
}

impl ReadResult {
    fn empty() -> Self {
        Self {
            samples: Vec::new(),
            rows_read: 0,
            skipped: SkipCounts::default(),
            columns: ColumnSet::default(),
            followed_face: None,
        }
    }
}

/// Reads a whole OpenFace CSV from a file or standard input. A header line
/// that appears again in the middle (OpenFace restarted into the same
/// stream) replaces the column map. A last line without its newline is a
/// write that was cut off: it is counted as `partial_line` and not used.
pub fn read_all(mut input: impl BufRead, source_name: &str, config: &ReaderConfig) -> Result<ReadResult, GazeError> {
    let io = |error| GazeError::Io { source_name: source_name.to_string(), error };
    let mut columns: Option<Columns> = None;
    let mut result = ReadResult::empty();
    let mut line = String::new();
    let mut number = 0u64;
    loop {
        line.clear();
        if input.read_line(&mut line).map_err(io)? == 0 {
            break;
        }
        number += 1;
        if !line.ends_with('\n') && columns.is_some() && !line.trim().is_empty() && !is_header(line.trim()) {
            result.rows_read += 1;
            result.skipped.add(SkipReason::PartialLine);
            break;
        }
        feed_line(&line, number, &mut columns, config, &mut result)?;
    }
    if columns.is_none() {
        return Err(GazeError::NoHeader);
    }
    Ok(result)
}

/// Handles one complete line: header, blank or data row.
fn feed_line(
    line: &str,
    number: u64,
    columns: &mut Option<Columns>,
    config: &ReaderConfig,
    result: &mut ReadResult,
) -> Result<(), GazeError> {
    let trimmed = line.trim();
    if trimmed.is_empty() {
        return Ok(());
    }
    if is_header(trimmed) {
        let parsed = Columns::parse(trimmed, number)?;
        result.columns = parsed.column_set();
        *columns = Some(parsed);
        return Ok(());
    }
    let Some(cols) = columns else {
        // Data before any header cannot be interpreted.
        return Columns::parse(trimmed, number).map(|_| ());
    };
    result.rows_read += 1;
    match cols.parse_row(trimmed, config) {
        RowOutcome::Sample(s) => match result.followed_face {
            Some(face) if face != s.face_id => result.skipped.add(SkipReason::OtherFace),
            _ => {
                result.followed_face = Some(s.face_id);
                result.samples.push(s);
            }
        },
        RowOutcome::Skipped(reason) => result.skipped.add(reason),
    }
    Ok(())
}

/// A header starts with a column name, a data row with a number.
fn is_header(line: &str) -> bool {
    line.split(',').next().map(str::trim).is_some_and(|f| f.starts_with(|c: char| c.is_ascii_alphabetic()))
}

/// Follows a CSV file that OpenFace is still writing (the dissertation's
/// real-time "dual loop": wait for the file, then read rows as they come).
///
/// Each [`poll`](TailReader::poll) reads what was appended since the last
/// call and returns the complete lines' samples; a partial last line waits
/// for its end, however long the writer takes (OpenFace's live rate is
/// irregular). If the file shrinks or is replaced (OpenFace restarted), the
/// reader starts again from its beginning and expects a new header.
#[derive(Debug)]
pub struct TailReader {
    path: PathBuf,
    config: ReaderConfig,
    file: Option<File>,
    identity: Option<(u64, u64)>,
    offset: u64,
    pending: Vec<u8>,
    columns: Option<Columns>,
    lines: u64,
    result: ReadResult,
    restarts: u64,
    chunk: Vec<u8>,
}

impl TailReader {
    /// A reader for `path`, which need not exist yet.
    pub fn new(path: impl AsRef<Path>, config: ReaderConfig) -> Self {
        Self {
            path: path.as_ref().to_path_buf(),
            config,
            file: None,
            identity: None,
            offset: 0,
            pending: Vec::new(),
            columns: None,
            lines: 0,
            result: ReadResult::empty(),
            restarts: 0,
            chunk: vec![0; 1 << 16],
        }
    }

    /// Whether the file has been found and opened.
    pub fn is_open(&self) -> bool {
        self.file.is_some()
    }

    /// Whether a header has been read.
    pub fn has_header(&self) -> bool {
        self.columns.is_some()
    }

    /// The optional columns of the header read, if any.
    pub fn column_set(&self) -> Option<ColumnSet> {
        self.columns.as_ref().map(Columns::column_set)
    }

    /// Data rows read so far (valid and skipped).
    pub fn rows_read(&self) -> u64 {
        self.result.rows_read
    }

    /// Skipped rows so far.
    pub fn skipped(&self) -> SkipCounts {
        self.result.skipped
    }

    /// Bytes of a line still waiting for its newline.
    pub fn pending_bytes(&self) -> usize {
        self.pending.len()
    }

    /// How many times the file was truncated or replaced.
    pub fn restarts(&self) -> u64 {
        self.restarts
    }

    /// Reads what is new and appends the valid samples to `out`; returns how
    /// many were appended. A missing file is not an error (not written yet).
    pub fn poll(&mut self, out: &mut Vec<GazeSample>) -> Result<usize, GazeError> {
        let name = self.path.display().to_string();
        let io = |error| GazeError::Io { source_name: name.clone(), error };
        let meta = match std::fs::metadata(&self.path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                if self.file.take().is_some() {
                    self.restart();
                }
                return Ok(0);
            }
            Err(e) => return Err(io(e)),
        };
        let identity = file_identity(&meta);
        if self.file.is_some() && (meta.len() < self.offset || identity != self.identity) {
            self.file = None;
            self.restart();
        }
        if self.file.is_none() {
            self.file = Some(File::open(&self.path).map_err(io)?);
            self.identity = identity;
        }
        let file = self.file.as_mut().expect("opened above");
        file.seek(SeekFrom::Start(self.offset)).map_err(io)?;
        let before = out.len();
        loop {
            let n = file.read(&mut self.chunk).map_err(io)?;
            if n == 0 {
                break;
            }
            self.offset += n as u64;
            self.pending.extend_from_slice(&self.chunk[..n]);
        }
        // Complete lines only; the tail after the last newline waits.
        let mut start = 0;
        while let Some(end) = self.pending[start..].iter().position(|&b| b == b'\n') {
            let line_end = start + end;
            self.lines += 1;
            let line = String::from_utf8_lossy(&self.pending[start..line_end]).into_owned();
            let seen = self.result.samples.len();
            feed_line(&line, self.lines, &mut self.columns, &self.config, &mut self.result)?;
            out.extend(self.result.samples.drain(seen..));
            start = line_end + 1;
        }
        self.pending.drain(..start);
        Ok(out.len() - before)
    }

    fn restart(&mut self) {
        self.offset = 0;
        self.pending.clear();
        self.columns = None;
        self.lines = 0;
        self.identity = None;
        self.restarts += 1;
    }
}

#[cfg(unix)]
fn file_identity(meta: &std::fs::Metadata) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    Some((meta.dev(), meta.ino()))
}

#[cfg(not(unix))]
fn file_identity(_meta: &std::fs::Metadata) -> Option<(u64, u64)> {
    None
}
