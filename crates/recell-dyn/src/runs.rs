//! Recorded runs and input files as CSV text (parsing only; the CLI reads
//! the files). Errors name the file and the 1-based line.
//!
//! - set velocity: `t,v_set,omega_set` (s, m/s, rad/s);
//! - arm trajectory: `t,q1,…,q6` (s, rad);
//! - run: `t,v_set,omega_set,x,y,phi[,q1,…,q6]`: set velocities and the
//!   measured planar pose (m, m, rad) of the base, optionally the arm joints.
//!
//! Lines starting with `#` and blank lines are skipped; the first other
//! line is the header; columns may come in any order.

use std::fmt::Write;

use crate::DynError;

/// A parsed numeric CSV table.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Column names from the header.
    pub columns: Vec<String>,
    /// Rows of numbers.
    pub rows: Vec<Vec<f64>>,
    /// Source line of each row (1-based).
    pub lines: Vec<usize>,
}

impl Table {
    /// Parses `text`; `file` names it in errors. Every row must have as many
    /// fields as the header, every field a finite number.
    pub fn parse(file: &str, text: &str) -> Result<Self, DynError> {
        let err = |line: usize, message: String| DynError::Csv { file: file.to_string(), line, message };
        let mut columns: Option<Vec<String>> = None;
        let mut rows = Vec::new();
        let mut lines = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let trimmed = raw.trim();
            if trimmed.is_empty() || trimmed.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = trimmed.split(',').map(str::trim).collect();
            match &columns {
                None => columns = Some(fields.iter().map(|f| f.to_ascii_lowercase()).collect()),
                Some(cols) => {
                    if fields.len() != cols.len() {
                        return Err(err(line, format!("{} fields, the header has {}", fields.len(), cols.len())));
                    }
                    let mut row = Vec::with_capacity(fields.len());
                    for (f, name) in fields.iter().zip(cols) {
                        let v: f64 =
                            f.parse().map_err(|_| err(line, format!("column '{name}': '{f}' is not a number")))?;
                        if !v.is_finite() {
                            return Err(err(line, format!("column '{name}': {v} is not finite")));
                        }
                        row.push(v);
                    }
                    rows.push(row);
                    lines.push(line);
                }
            }
        }
        let columns = columns.ok_or_else(|| err(1, "no header line".into()))?;
        if rows.is_empty() {
            return Err(err(text.lines().count().max(1), "no data rows".into()));
        }
        Ok(Self { columns, rows, lines })
    }

    /// Index of a required column.
    pub fn column(&self, file: &str, name: &str) -> Result<usize, DynError> {
        self.columns.iter().position(|c| c == name).ok_or_else(|| DynError::Csv {
            file: file.to_string(),
            line: 1,
            message: format!("missing column '{name}' (have: {})", self.columns.join(", ")),
        })
    }

    /// A column's values.
    pub fn values(&self, index: usize) -> Vec<f64> {
        self.rows.iter().map(|r| r[index]).collect()
    }

    /// Checks that a time column increases strictly.
    pub fn check_times(&self, file: &str, index: usize) -> Result<(), DynError> {
        for k in 1..self.rows.len() {
            if self.rows[k][index] <= self.rows[k - 1][index] {
                return Err(DynError::Csv {
                    file: file.to_string(),
                    line: self.lines[k],
                    message: format!(
                        "time {} does not increase (previous {})",
                        self.rows[k][index],
                        self.rows[k - 1][index]
                    ),
                });
            }
        }
        Ok(())
    }
}

/// A set-velocity input: times and set (v, ω).
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityInput {
    /// Times, s.
    pub t: Vec<f64>,
    /// Set speed, m/s.
    pub v: Vec<f64>,
    /// Set yaw rate, rad/s.
    pub omega: Vec<f64>,
}

/// Parses a set-velocity file (`t,v_set,omega_set`).
pub fn parse_velocity(file: &str, text: &str) -> Result<VelocityInput, DynError> {
    let table = Table::parse(file, text)?;
    let (it, iv, iw) = (table.column(file, "t")?, table.column(file, "v_set")?, table.column(file, "omega_set")?);
    table.check_times(file, it)?;
    Ok(VelocityInput { t: table.values(it), v: table.values(iv), omega: table.values(iw) })
}

/// Parses an arm trajectory (`t,q1,…,qN`): times and joint rows.
pub fn parse_arm_trajectory(file: &str, text: &str, dof: usize) -> Result<(Vec<f64>, Vec<Vec<f64>>), DynError> {
    let table = Table::parse(file, text)?;
    let it = table.column(file, "t")?;
    table.check_times(file, it)?;
    let cols: Vec<usize> = (1..=dof).map(|j| table.column(file, &format!("q{j}"))).collect::<Result<_, _>>()?;
    let q = table.rows.iter().map(|r| cols.iter().map(|&c| r[c]).collect()).collect();
    Ok((table.values(it), q))
}

/// A recorded (or synthetic) run.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Name (file stem, e.g. `IN1`).
    pub name: String,
    /// Times, s.
    pub t: Vec<f64>,
    /// Set speed, m/s.
    pub v_set: Vec<f64>,
    /// Set yaw rate, rad/s.
    pub omega_set: Vec<f64>,
    /// Measured x, m.
    pub x: Vec<f64>,
    /// Measured y, m.
    pub y: Vec<f64>,
    /// Measured heading, rad.
    pub phi: Vec<f64>,
    /// Arm joint angles per sample, if recorded.
    pub q: Option<Vec<Vec<f64>>>,
}

/// Number of arm joints a run file may carry.
pub const RUN_ARM_DOF: usize = 6;

impl Run {
    /// Parses a run file; `q1…q6` are optional but all-or-none.
    pub fn parse(name: &str, file: &str, text: &str) -> Result<Self, DynError> {
        let table = Table::parse(file, text)?;
        let it = table.column(file, "t")?;
        table.check_times(file, it)?;
        if table.rows.len() < 2 {
            return Err(DynError::Csv {
                file: file.into(),
                line: table.lines[0],
                message: "a run needs at least two samples".into(),
            });
        }
        let get = |n: &str| table.column(file, n).map(|i| table.values(i));
        let has_q: Vec<bool> = (1..=RUN_ARM_DOF).map(|j| table.columns.iter().any(|c| *c == format!("q{j}"))).collect();
        let q = if has_q.iter().all(|&h| h) {
            let cols: Vec<usize> =
                (1..=RUN_ARM_DOF).map(|j| table.column(file, &format!("q{j}"))).collect::<Result<_, _>>()?;
            Some(table.rows.iter().map(|r| cols.iter().map(|&c| r[c]).collect()).collect())
        } else if has_q.iter().any(|&h| h) {
            return Err(DynError::Csv {
                file: file.into(),
                line: 1,
                message: "arm columns q1…q6 must all be present or all absent".into(),
            });
        } else {
            None
        };
        Ok(Self {
            name: name.to_string(),
            t: table.values(it),
            v_set: get("v_set")?,
            omega_set: get("omega_set")?,
            x: get("x")?,
            y: get("y")?,
            phi: get("phi")?,
            q,
        })
    }

    /// The run as CSV text (the format [`Run::parse`] reads).
    pub fn to_csv(&self) -> String {
        let mut s = String::from("t,v_set,omega_set,x,y,phi");
        if self.q.is_some() {
            for j in 1..=RUN_ARM_DOF {
                let _ = write!(s, ",q{j}");
            }
        }
        s.push('\n');
        for k in 0..self.t.len() {
            let _ = write!(
                s,
                "{:.4},{:.6},{:.6},{:.6},{:.6},{:.6}",
                self.t[k], self.v_set[k], self.omega_set[k], self.x[k], self.y[k], self.phi[k]
            );
            if let Some(q) = &self.q {
                for v in &q[k] {
                    let _ = write!(s, ",{v:.6}");
                }
            }
            s.push('\n');
        }
        s
    }

    /// Duration, s.
    pub fn duration(&self) -> f64 {
        self.t[self.t.len() - 1] - self.t[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn malformed_files_name_the_line() {
        let text = "# comment\nt,v_set,omega_set,x,y,phi\n0,0,0,0,0,0\n0.1,0.1,0,0.01,abc,0\n";
        let e = Run::parse("r", "r.csv", text).unwrap_err().to_string();
        assert!(e.contains("r.csv, line 4") && e.contains("'abc'"), "{e}");
        let short = "t,v_set,omega_set,x,y,phi\n0,0,0,0,0,0\n0.1,0.1,0\n";
        assert!(Run::parse("r", "r.csv", short).unwrap_err().to_string().contains("line 3"));
        let back = "t,v_set,omega_set,x,y,phi\n0,0,0,0,0,0\n0.2,0,0,0,0,0\n0.1,0,0,0,0,0\n";
        assert!(Run::parse("r", "r.csv", back).unwrap_err().to_string().contains("line 4"));
        let missing = "t,v_set,x,y,phi\n0,0,0,0,0\n0.1,0,0,0,0\n";
        assert!(Run::parse("r", "r.csv", missing).unwrap_err().to_string().contains("omega_set"));
        let partial_arm = "t,v_set,omega_set,x,y,phi,q1\n0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n";
        assert!(Run::parse("r", "r.csv", partial_arm).is_err());
        let nan = "t,v_set,omega_set\n0,0,0\n0.1,NaN,0\n";
        assert!(parse_velocity("v.csv", nan).unwrap_err().to_string().contains("line 3"));
    }

    #[test]
    fn run_round_trips_through_csv() {
        let run = Run {
            name: "a".into(),
            t: vec![0.0, 0.5],
            v_set: vec![0.0, 0.3],
            omega_set: vec![0.0, 0.1],
            x: vec![1.0, 1.1],
            y: vec![2.0, 2.05],
            phi: vec![0.1, 0.12],
            q: Some(vec![vec![0.0; 6], vec![0.1; 6]]),
        };
        let back = Run::parse("a", "a.csv", &run.to_csv()).unwrap();
        assert_eq!(back, run);
    }
}
