//! Demo leg: the three robots' home poses and a resolved-rate straight-line
//! motion of the FR3 TCP at 1 kHz, with its tracking error.

use std::path::Path;

use nalgebra::{Point3, Vector3, Vector6};
use recell_core::frames::to_xyz_rpy;
use recell_io::plot::{ChartSpec, Series, line_chart};
use recell_kin::ik::straight_line;
use recell_kin::{ChainData, Jacobian, ResolvedRateIk, Robot, forward_kinematics};
use serde_json::json;

use super::Leg;
use crate::output::Output;

/// Control rate of the motion, Hz.
const RATE_HZ: f64 = 1000.0;
/// Duration of the straight-line move, s.
const MOVE_S: f64 = 2.0;

pub fn run(dir: &Path, out: &Output) -> anyhow::Result<Leg> {
    out.status("demo: kinematics of the UR5, UR5e and FR3");
    let mut homes = Vec::new();
    let mut summary = String::from("Kinematics — TCP at the home pose (base frame):\n");
    for robot in Robot::ALL {
        let chain = robot.chain();
        let mut data = ChainData::new(&chain);
        let q = robot.home();
        forward_kinematics(&chain, &mut data, &q)?;
        let p = to_xyz_rpy(&data.base_from_tcp());
        summary += &format!("  {:<5} ({:+.4}, {:+.4}, {:+.4}) m\n", robot.name(), p[0], p[1], p[2]);
        homes.push(json!({"robot": robot.name(), "q": q, "tcp_xyz_rpy": p}));
    }

    // FR3: straight line of the TCP, 0.3 m along y and 0.1 m down, in 2 s,
    // tracked by the closed-loop resolved-rate law (eq. 5.5) at 1 kHz.
    let chain = Robot::Fr3.chain();
    let mut data = ChainData::new(&chain);
    let mut q = Robot::Fr3.home();
    forward_kinematics(&chain, &mut data, &q)?;
    let start_pose = data.base_from_tcp();
    let start = Point3::from(start_pose.translation.vector);
    let end = start + Vector3::new(0.0, 0.3, -0.1);
    let ik = ResolvedRateIk { gain_position: 20.0, gain_orientation: 20.0, ..ResolvedRateIk::default() };
    let mut jac = Jacobian::zeros();
    let mut qdot = vec![0.0; chain.dof()];
    let dt = 1.0 / RATE_HZ;
    let steps = (MOVE_S * 1.25 * RATE_HZ) as usize;
    let (mut desired, mut actual, mut error) = (Vec::new(), Vec::new(), Vec::new());
    let mut max_error: f64 = 0.0;
    for k in 0..=steps {
        let t = k as f64 * dt;
        let (p_d, v_d) = straight_line(&start, &end, MOVE_S, t);
        let mut target = start_pose;
        target.translation.vector = p_d.coords;
        let ff = Vector6::new(v_d.x, v_d.y, v_d.z, 0.0, 0.0, 0.0);
        let (e, _) = ik.velocity(&chain, &data, &mut jac, &target, &ff, &mut qdot)?;
        let p = data.base_from_tcp().translation.vector;
        let err = e.fixed_rows::<3>(0).norm();
        max_error = max_error.max(err);
        if k % 10 == 0 {
            desired.push((p_d.y, p_d.z));
            actual.push((p.y, p.z));
            error.push((t, err * 1e3));
        }
        for (qi, vi) in q.iter_mut().zip(&qdot) {
            *qi += vi * dt;
        }
        forward_kinematics(&chain, &mut data, &q)?;
    }
    let final_error = (data.base_from_tcp().translation.vector - end.coords).norm();
    let path_svg = dir.join("kin_fr3_line_path.svg");
    line_chart(
        &path_svg,
        &ChartSpec::new("FR3 TCP straight line (y–z plane of the base)", "y [m]", "z [m]").equal(),
        &[Series::line("desired", desired), Series::line("TCP", actual)],
    )?;
    let err_svg = dir.join("kin_fr3_line_error.svg");
    line_chart(
        &err_svg,
        &ChartSpec::new("FR3 TCP tracking error, resolved rate at 1 kHz", "t [s]", "error [mm]"),
        &[Series::line("|p_d − p|", error)],
    )?;
    summary += &format!(
        "  FR3 straight line 0.316 m in {MOVE_S} s at {RATE_HZ} Hz: max tracking error {:.3} mm, final {:.4} mm\n",
        max_error * 1e3,
        final_error * 1e3
    );
    Ok(Leg {
        name: "kinematics",
        json: json!({
            "homes": homes,
            "fr3_line": {
                "rate_hz": RATE_HZ,
                "duration_s": MOVE_S,
                "max_tracking_error_m": max_error,
                "final_error_m": final_error,
                "plots": [path_svg.display().to_string(), err_svg.display().to_string()],
            }
        }),
        summary,
    })
}
