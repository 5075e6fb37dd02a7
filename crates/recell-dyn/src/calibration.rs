//! Spatial calibration (section 3.5.2): the transform between the MiR's
//! odometry/map frame and the motion-capture frame from points measured in
//! both, using `recell-core`'s registration — the three-point auxiliary
//! frame of eq. 3.51–3.59 for exactly three points, the least-squares rigid
//! fit for more. The motion-capture data are taken as already turned z-up
//! (eq. 3.60's A_o applied).
//!
//! File format (CSV): `mir_x,mir_y,mir_z,mocap_x,mocap_y,mocap_z`, one row
//! per point.

use nalgebra::{Isometry3, Point3};
use recell_core::registration::{rigid_fit, three_point_transform};

use crate::DynError;
use crate::runs::{Run, Table};

/// Points measured in both frames.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationPoints {
    /// Positions from the MiR's feedback, MiR frame, m.
    pub in_mir: Vec<Point3<f64>>,
    /// The same points from motion capture, m.
    pub in_mocap: Vec<Point3<f64>>,
}

impl CalibrationPoints {
    /// Parses the CSV format above.
    pub fn parse(file: &str, text: &str) -> Result<Self, DynError> {
        let t = Table::parse(file, text)?;
        let c: Vec<usize> = ["mir_x", "mir_y", "mir_z", "mocap_x", "mocap_y", "mocap_z"]
            .iter()
            .map(|n| t.column(file, n))
            .collect::<Result<_, _>>()?;
        if t.rows.len() < 3 {
            return Err(DynError::Csv {
                file: file.into(),
                line: t.lines[0],
                message: "need at least three points".into(),
            });
        }
        Ok(Self {
            in_mir: t.rows.iter().map(|r| Point3::new(r[c[0]], r[c[1]], r[c[2]])).collect(),
            in_mocap: t.rows.iter().map(|r| Point3::new(r[c[3]], r[c[4]], r[c[5]])).collect(),
        })
    }

    /// The points as CSV text.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("mir_x,mir_y,mir_z,mocap_x,mocap_y,mocap_z\n");
        for (a, b) in self.in_mir.iter().zip(&self.in_mocap) {
            s += &format!("{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}\n", a.x, a.y, a.z, b.x, b.y, b.z);
        }
        s
    }

    /// `mir_from_mocap`: maps motion-capture coordinates into the MiR frame.
    pub fn mir_from_mocap(&self) -> Result<Isometry3<f64>, DynError> {
        if self.in_mir.len() != self.in_mocap.len() || self.in_mir.len() < 3 {
            return Err(DynError::Calibration("need the same three or more points in both frames".into()));
        }
        if self.in_mir.len() == 3 {
            let a = [self.in_mir[0], self.in_mir[1], self.in_mir[2]];
            let b = [self.in_mocap[0], self.in_mocap[1], self.in_mocap[2]];
            three_point_transform(&a, &b).map_err(|e| DynError::Calibration(e.to_string()))
        } else {
            rigid_fit(&self.in_mocap, &self.in_mir)
                .map(|f| f.target_from_source)
                .map_err(|e| DynError::Calibration(e.to_string()))
        }
    }
}

/// Yaw (rotation about z) of a transform, rad.
pub fn yaw_of(t: &Isometry3<f64>) -> f64 {
    let m = t.rotation.to_rotation_matrix();
    m[(1, 0)].atan2(m[(0, 0)])
}

/// The run's measured poses mapped through `mir_from_mocap` (positions by
/// the transform, headings by its yaw).
pub fn run_in_mir_frame(run: &Run, mir_from_mocap: &Isometry3<f64>) -> Run {
    let yaw = yaw_of(mir_from_mocap);
    let mut out = run.clone();
    for k in 0..run.t.len() {
        let p = mir_from_mocap * Point3::new(run.x[k], run.y[k], 0.0);
        out.x[k] = p.x;
        out.y[k] = p.y;
        out.phi[k] = run.phi[k] + yaw;
    }
    out
}
