//! OpenFace 2.0 FeatureExtraction CSV: header, rows and three sources.
//!
//! OpenFace writes one row per processed frame. Releases up to 2.0.x separate
//! the fields by `", "`, later ones by `","`; names and values are trimmed so
//! both read the same. Columns are found by name, so extra columns (eye and
//! face landmarks, shape parameters, action units) and other orders are
//! fine. The columns used:
//!
//! `frame, face_id, timestamp, confidence, success, gaze_0_x, gaze_0_y,
//! gaze_0_z, gaze_1_x, gaze_1_y, gaze_1_z, gaze_angle_x, gaze_angle_y,
//! pose_Tx, pose_Ty, pose_Tz, pose_Rx, pose_Ry, pose_Rz`
//! (`face_id` is optional: 2.0.0 did not write it).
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

use nalgebra::{Vector2, Vector3};
use serde::Serialize;

use crate::GazeError;

/// Columns the reader needs, in the order of [`Row::values`].
const REQUIRED: [&str; 18] = [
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
    "pose_Tx",
    "pose_Ty",
    "pose_Tz",
    "pose_Rx",
    "pose_Ry",
    "pose_Rz",
];
/// Slot of the optional `face_id` column.
const FACE_ID_SLOT: usize = REQUIRED.len();
const SLOTS: usize = REQUIRED.len() + 1;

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
    /// `gaze_angle_x`, `gaze_angle_y`: both eyes' mean direction, rad.
    pub gaze_angle_rad: Vector2<f64>,
    /// Head position in the camera frame, m (`pose_T*` / 1000).
    pub head_in_camera_m: Vector3<f64>,
    /// Head rotation (`pose_Rx`, `pose_Ry`, `pose_Rz`), rad.
    pub head_rotation_rad: Vector3<f64>,
}

/// Why rows were skipped, counted by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SkipCounts {
    /// `success = 0`: the tracker lost the face.
    pub failed_tracking: u64,
    /// Confidence under the threshold.
    pub low_confidence: u64,
    /// NaN or infinite values in a used column.
    pub non_finite: u64,
    /// Wrong number of fields or a used field that is not a number.
    pub malformed: u64,
    /// A face other than the one followed.
    pub other_face: u64,
}

impl SkipCounts {
    /// All skipped rows.
    pub fn total(&self) -> u64 {
        self.failed_tracking + self.low_confidence + self.non_finite + self.malformed + self.other_face
    }
}

/// What the reader keeps and skips.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReaderConfig {
    /// Rows with a lower confidence are skipped (OpenFace's own success
    /// threshold is close to 0.75 for its landmark detector).
    pub min_confidence: f64,
    /// The face followed (`face_id`); rows of other faces are skipped.
    pub face_id: u32,
}

impl Default for ReaderConfig {
    fn default() -> Self {
        Self { min_confidence: 0.75, face_id: 0 }
    }
}

/// Where each used column is in a row, from the header.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    /// For each field index of a row, the slot it fills (or `usize::MAX`).
    slot_of_field: Vec<usize>,
    field_count: usize,
}

impl Columns {
    /// Reads a header line. `line` is the 1-based line number used in errors.
    pub fn parse(header: &str, line: u64) -> Result<Self, GazeError> {
        let names: Vec<&str> = header.trim_end_matches(['\r', '\n']).split(',').map(str::trim).collect();
        let mut slot_of_field = vec![usize::MAX; names.len()];
        for (slot, want) in REQUIRED.iter().enumerate() {
            let field = names.iter().position(|n| n == want).ok_or(GazeError::MissingColumn { line, column: want })?;
            slot_of_field[field] = slot;
        }
        if let Some(field) = names.iter().position(|n| *n == "face_id") {
            slot_of_field[field] = FACE_ID_SLOT;
        }
        Ok(Self { field_count: names.len(), slot_of_field })
    }

    /// Number of fields every row must have.
    pub fn field_count(&self) -> usize {
        self.field_count
    }

    /// Parses one data row. Allocation-free.
    pub fn parse_row(&self, row: &str, config: &ReaderConfig) -> RowOutcome {
        let mut values = [f64::NAN; SLOTS];
        let mut has_face_id = false;
        let mut count = 0;
        for (field, text) in row.trim_end_matches(['\r', '\n']).split(',').enumerate() {
            count += 1;
            let Some(&slot) = self.slot_of_field.get(field) else { continue };
            if slot == usize::MAX {
                continue;
            }
            let text = text.trim();
            // OpenFace writes `-nan`/`nan`/`inf` through iostreams; Rust
            // parses `nan`, `inf` and their signed forms.
            match text.parse::<f64>() {
                Ok(v) => values[slot] = v,
                Err(_) => return RowOutcome::Skipped(SkipReason::Malformed),
            }
            if slot == FACE_ID_SLOT {
                has_face_id = true;
            }
        }
        if count != self.field_count {
            return RowOutcome::Skipped(SkipReason::Malformed);
        }
        let v = |name: usize| values[name];
        let face_id = if has_face_id { values[FACE_ID_SLOT] } else { 0.0 };
        // Order of checks: who the row belongs to, whether the tracker says
        // it holds a face, then how good it is.
        if !face_id.is_finite() || face_id < 0.0 || face_id.fract() != 0.0 {
            return RowOutcome::Skipped(SkipReason::Malformed);
        }
        if face_id as u32 != config.face_id {
            return RowOutcome::Skipped(SkipReason::OtherFace);
        }
        if v(3) == 0.0 {
            return RowOutcome::Skipped(SkipReason::FailedTracking);
        }
        if values[..REQUIRED.len()].iter().any(|x| !x.is_finite()) {
            return RowOutcome::Skipped(SkipReason::NonFinite);
        }
        if v(2) < config.min_confidence {
            return RowOutcome::Skipped(SkipReason::LowConfidence);
        }
        if v(0) < 0.0 || v(0).fract() != 0.0 {
            return RowOutcome::Skipped(SkipReason::Malformed);
        }
        let vec3 = |i: usize| Vector3::new(v(i), v(i + 1), v(i + 2));
        RowOutcome::Sample(GazeSample {
            frame: v(0) as u64,
            face_id: face_id as u32,
            timestamp_s: v(1),
            confidence: v(2),
            gaze_0_in_camera: vec3(4),
            gaze_1_in_camera: vec3(7),
            gaze_angle_rad: Vector2::new(v(10), v(11)),
            head_in_camera_m: vec3(12) * 1e-3,
            head_rotation_rad: vec3(15),
        })
    }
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
}

/// The result of parsing one row.
#[derive(Debug, Clone, Copy, PartialEq)]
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
}

/// Reads a whole OpenFace CSV from a file or standard input. A header line
/// that appears again in the middle (OpenFace restarted into the same
/// stream) replaces the column map.
pub fn read_all(mut input: impl BufRead, source_name: &str, config: &ReaderConfig) -> Result<ReadResult, GazeError> {
    let io = |error| GazeError::Io { source_name: source_name.to_string(), error };
    let mut columns: Option<Columns> = None;
    let mut result = ReadResult { samples: Vec::new(), rows_read: 0, skipped: SkipCounts::default() };
    let mut line = String::new();
    let mut number = 0u64;
    loop {
        line.clear();
        if input.read_line(&mut line).map_err(io)? == 0 {
            break;
        }
        number += 1;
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
        *columns = Some(Columns::parse(trimmed, number)?);
        return Ok(());
    }
    let Some(cols) = columns else {
        // Data before any header cannot be interpreted.
        return Columns::parse(trimmed, number).map(|_| ());
    };
    result.rows_read += 1;
    match cols.parse_row(trimmed, config) {
        RowOutcome::Sample(s) => result.samples.push(s),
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
/// for its end. If the file shrinks or is replaced (OpenFace restarted), the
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
            result: ReadResult { samples: Vec::new(), rows_read: 0, skipped: SkipCounts::default() },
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

    /// Data rows read so far (valid and skipped).
    pub fn rows_read(&self) -> u64 {
        self.result.rows_read
    }

    /// Skipped rows so far.
    pub fn skipped(&self) -> SkipCounts {
        self.result.skipped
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
            let mut batch = ReadResult { samples: Vec::new(), rows_read: 0, skipped: SkipCounts::default() };
            feed_line(&line, self.lines, &mut self.columns, &self.config, &mut batch)?;
            self.result.rows_read += batch.rows_read;
            add_counts(&mut self.result.skipped, &batch.skipped);
            out.extend(batch.samples);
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

fn add_counts(total: &mut SkipCounts, more: &SkipCounts) {
    total.failed_tracking += more.failed_tracking;
    total.low_confidence += more.low_confidence;
    total.non_finite += more.non_finite;
    total.malformed += more.malformed;
    total.other_face += more.other_face;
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
