//! Numeric CSV tables with named columns (the calibration files): a header
//! row, `#` comments, every value a number inside its range
//! ([`recell_core::limits`]), at most a given number of rows.

use recell_core::limits::{self, Range};
use thiserror::Error;

/// Why a table could not be read; every message names the file, and the
/// line and column where there is one.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{source_name}: {message}")]
pub struct TableError {
    /// The file.
    pub source_name: String,
    /// What is wrong, with the line and column.
    pub message: String,
}

/// The rows of the requested columns, in the order asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    /// One row per data line: the required columns, then the optional ones
    /// when the header has all of them.
    pub rows: Vec<Vec<f64>>,
    /// Whether the optional columns were present.
    pub has_optional: bool,
}

/// The range of a column by its name: rotation-vector components (`*_rx`,
/// `*_ry`, `*_rz`) in radians, everything else a coordinate in metres.
pub fn column_range(name: &str) -> Range {
    if name.ends_with("_rx") || name.ends_with("_ry") || name.ends_with("_rz") {
        limits::ANGLE_RAD
    } else {
        limits::POSITION_M
    }
}

/// Reads `required` (and, when all are present, `optional`) columns from CSV
/// bytes; `max_rows` bounds the rows (the option `raise_with` names how a
/// user raises it).
pub fn read_columns(
    source_name: &str,
    bytes: &[u8],
    required: &[&str],
    optional: &[&str],
    max_rows: u64,
    raise_with: Option<&str>,
) -> Result<Columns, TableError> {
    let fail = |message: String| TableError { source_name: source_name.to_string(), message };
    let text = limits::utf8(bytes).map_err(|e| fail(e.to_string()))?;
    let mut reader =
        csv::ReaderBuilder::new().trim(csv::Trim::All).comment(Some(b'#')).flexible(true).from_reader(text.as_bytes());
    let headers = reader.headers().map_err(|e| fail(e.to_string()))?.clone();
    let find = |name: &str| headers.iter().position(|h| h == name);
    let mut index = Vec::new();
    for name in required {
        index.push(find(name).ok_or_else(|| {
            fail(format!("missing column '{name}' (header: {})", headers.iter().collect::<Vec<_>>().join(",")))
        })?);
    }
    let has_optional = !optional.is_empty() && optional.iter().all(|n| find(n).is_some());
    if has_optional {
        index.extend(optional.iter().filter_map(|n| find(n)));
    }
    let mut rows = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let record = record.map_err(|e| fail(e.to_string()))?;
        let line = record.position().map_or(i + 2, |p| p.line() as usize);
        if rows.len() as u64 >= max_rows {
            let e = limits::check_count("rows", rows.len() as u64 + 1, 0, max_rows, raise_with).unwrap_err();
            return Err(fail(format!("line {line}: more than {max_rows} rows: {e}")));
        }
        let mut row = Vec::with_capacity(index.len());
        for (&col, name) in index.iter().zip(required.iter().chain(optional)) {
            let cell = record.get(col).unwrap_or("");
            let v: f64 =
                cell.parse().map_err(|_| fail(format!("line {line}, column '{name}': '{cell}' is not a number")))?;
            column_range(name)
                .check(name, v)
                .map_err(|e| fail(format!("line {line}, column '{name}': {}: expected {}", e.value, e.range)))?;
            row.push(v);
        }
        rows.push(row);
    }
    Ok(Columns { rows, has_optional })
}

/// A pose as written in a TOML file: translation (m) and roll, pitch, yaw (degrees).
#[derive(Debug, Clone, Copy, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseToml {
    xyz: [f64; 3],
    #[serde(default)]
    rpy_deg: [f64; 3],
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct HandEyeToml {
    base_from_camera: PoseToml,
}

/// Reads a hand-eye file (`[base_from_camera]` with `xyz` in metres and
/// `rpy_deg`, as `recell calibrate hand-eye --write` makes it): the camera's
/// pose in the arm base frame.
pub fn hand_eye_from_toml_str(source_name: &str, text: &str) -> Result<nalgebra::Isometry3<f64>, TableError> {
    let fail = |message: String| TableError { source_name: source_name.to_string(), message };
    let file: HandEyeToml = toml::from_str(text).map_err(|e| fail(e.to_string()))?;
    let p = file.base_from_camera;
    limits::POSITION_M.check_all("base_from_camera.xyz", &p.xyz).map_err(|e| fail(e.to_string()))?;
    limits::ANGLE_DEG.check_all("base_from_camera.rpy_deg", &p.rpy_deg).map_err(|e| fail(e.to_string()))?;
    Ok(recell_core::frames::from_xyz_rpy(p.xyz, p.rpy_deg.map(f64::to_radians)))
}

#[cfg(test)]
mod tests {
    use super::*;

    const COLS: [&str; 3] = ["source_x", "source_y", "source_z"];

    #[test]
    fn reads_columns_in_the_order_asked_with_comments_and_spaces() {
        let t =
            read_columns("p.csv", b"source_z, source_x,source_y\n# c\n3, 1, 2\n6,4,5\n", &COLS, &[], 10, None).unwrap();
        assert_eq!(t.rows, vec![vec![1.0, 2.0, 3.0], vec![4.0, 5.0, 6.0]]);
        assert!(!t.has_optional);
    }

    #[test]
    fn bad_values_name_file_line_column_and_range() {
        // Regression: 1e308 coordinates gave null residuals.
        let e = read_columns("p.csv", b"source_x,source_y,source_z\n0,0,0\n1e308,0,0\n", &COLS, &[], 10, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.csv") && e.contains("line 3") && e.contains("source_x") && e.contains("[-10000"), "{e}");
        let e = read_columns("p.csv", b"source_x,source_y,source_z\nnan,0,0\n", &COLS, &[], 10, None).unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = read_columns("p.csv", b"source_x,source_y,source_z\n0,\xff,0\n", &COLS, &[], 10, None).unwrap_err();
        assert!(e.to_string().contains("UTF-8") && e.to_string().contains("line 2"), "{e}");
        let e = read_columns("p.csv", b"a,b\n1,2\n", &COLS, &[], 10, None).unwrap_err();
        assert!(e.to_string().contains("missing column 'source_x'"), "{e}");
    }

    #[test]
    fn hand_eye_files_are_read_and_extreme_angles_refused() {
        let t = hand_eye_from_toml_str("he.toml", "[base_from_camera]\nxyz = [0.1, 0.2, 0.3]\nrpy_deg = [0, 0, 90]\n")
            .unwrap();
        assert!((t.translation.vector.y - 0.2).abs() < 1e-12);
        assert!((t.rotation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let e = hand_eye_from_toml_str("he.toml", "[base_from_camera]\nxyz = [0, 0, 0]\nrpy_deg = [1e308, 0, 0]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("he.toml") && e.contains("rpy_deg[0]") && e.contains("°"), "{e}");
        assert!(hand_eye_from_toml_str("he.toml", "[base_from_camera]\nxyz = [0, 0]\n").is_err());
    }

    #[test]
    fn too_many_rows_are_refused_naming_the_option() {
        let mut text = String::from("source_x,source_y,source_z\n");
        for k in 0..20 {
            text += &format!("{k},0,1\n");
        }
        assert_eq!(read_columns("p.csv", text.as_bytes(), &COLS, &[], 20, None).unwrap().rows.len(), 20);
        let e = read_columns("p.csv", text.as_bytes(), &COLS, &[], 19, Some("--max-rows")).unwrap_err().to_string();
        assert!(e.contains("line 21") && e.contains("--max-rows"), "{e}");
    }
}
