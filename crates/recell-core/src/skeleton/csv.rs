//! The CSV format of skeleton recordings.

use std::fmt::Write as _;

use nalgebra::Point3;

use super::{JOINT_COUNT, JointId, SkeletonError, SkeletonFrame, TrackingState};

/// The CSV header of a skeleton recording.
pub fn csv_header() -> String {
    let mut h = String::from("time_s,camera");
    for j in JointId::ALL {
        let n = j.name();
        let _ = write!(h, ",{n}_x,{n}_y,{n}_z,{n}_state");
    }
    h
}

/// Writes frames as a CSV recording (header plus one row per frame,
/// positions to 0.1 mm).
pub fn write_csv(frames: &[SkeletonFrame]) -> String {
    let mut s = csv_header();
    s.push('\n');
    for f in frames {
        let _ = write!(s, "{},{}", f.time_s, f.camera);
        for k in 0..JOINT_COUNT {
            let p = f.joints[k];
            let _ = write!(s, ",{:.4},{:.4},{:.4},{}", p.x, p.y, p.z, f.states[k].code());
        }
        s.push('\n');
    }
    s
}

/// Reads a CSV recording. The header must be exactly [`csv_header`]; every
/// row must have all columns, numbers where numbers belong, a state of 0, 1
/// or 2, a non-negative integer camera and a time no earlier than the row
/// before. Errors name the 1-based line and the column. Blank lines are
/// skipped.
pub fn read_csv(text: &str) -> Result<Vec<SkeletonFrame>, SkeletonError> {
    let header = csv_header();
    let expected: Vec<&str> = header.split(',').collect();
    let mut lines = text.lines().enumerate();
    let (_, first) = lines.next().ok_or_else(|| SkeletonError::Csv { line: 1, message: "empty file".into() })?;
    let got: Vec<&str> = first.trim().split(',').map(str::trim).collect();
    if got != expected {
        let which = expected
            .iter()
            .zip(got.iter().chain(std::iter::repeat(&"<missing>")))
            .position(|(e, g)| e != g)
            .unwrap_or(expected.len());
        let message = if which < expected.len() {
            format!(
                "header column {} should be '{}', found '{}'",
                which + 1,
                expected[which],
                got.get(which).copied().unwrap_or("<missing>")
            )
        } else {
            format!("header has {} columns, expected {}", got.len(), expected.len())
        };
        return Err(SkeletonError::Csv { line: 1, message });
    }
    let mut frames = Vec::new();
    let mut last_time = f64::NEG_INFINITY;
    for (i, raw) in lines {
        let line = i + 1;
        let row = raw.trim();
        if row.is_empty() {
            continue;
        }
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != expected.len() {
            return Err(SkeletonError::Csv {
                line,
                message: format!("{} columns, expected {}", fields.len(), expected.len()),
            });
        }
        let err = |col: usize, what: &str| SkeletonError::Csv {
            line,
            message: format!("column {} ({}): {what}, found '{}'", col + 1, expected[col], fields[col]),
        };
        let number = |col: usize| -> Result<f64, SkeletonError> {
            let v: f64 = fields[col].parse().map_err(|_| err(col, "expected a number"))?;
            if v.is_finite() { Ok(v) } else { Err(err(col, "expected a finite number")) }
        };
        let time_s = number(0)?;
        if time_s < last_time {
            return Err(SkeletonError::Csv {
                line,
                message: format!("time {time_s} s goes backwards (previous row: {last_time} s)"),
            });
        }
        last_time = time_s;
        let camera: u32 = fields[1].parse().map_err(|_| err(1, "expected a camera index (0, 1, …)"))?;
        let mut frame = SkeletonFrame::empty(time_s, camera);
        for k in 0..JOINT_COUNT {
            let c = 2 + 4 * k;
            frame.joints[k] = Point3::new(number(c)?, number(c + 1)?, number(c + 2)?);
            frame.states[k] = fields[c + 3]
                .parse::<u8>()
                .ok()
                .and_then(TrackingState::from_code)
                .ok_or_else(|| err(c + 3, "expected a tracking state 0, 1 or 2"))?;
        }
        frames.push(frame);
    }
    Ok(frames)
}
