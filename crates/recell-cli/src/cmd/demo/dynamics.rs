//! Demo leg: the MiR250 drives the straight test run (IY1 of Table 3.4) at
//! 1 m/s while the UR5e on it swings its first joint ±90°; the base's
//! predicted deviation from the same run with the arm still is the effect
//! the dissertation looked for (figs. 3.37–3.38).

use std::path::Path;

use recell_dyn::generate::{SCENARIOS, arm_pose, duration, set_velocity};
use recell_dyn::model::idx;
use recell_dyn::sim::{ArmSeries, Inputs, RunOptions, VelocitySeries, simulate};
use recell_dyn::{BaseModel, BaseParams};
use recell_io::plot::{ChartSpec, Series, line_chart};
use recell_kin::rnea::ArmInertials;
use recell_kin::ur5e;
use serde_json::json;

use super::Leg;
use crate::output::Output;

pub fn run(dir: &Path, out: &Output) -> anyhow::Result<Leg> {
    out.status("demo: MiR250 dynamics with the UR5e swinging");
    let model = BaseModel::new(BaseParams::bundled("mir250")?)?;
    let scenario = SCENARIOS.iter().find(|s| s.name == "IY1").expect("IY1 is bundled");
    let end = duration(scenario);
    let rate = 125.0;
    let n = (end * rate) as usize + 1;
    let t: Vec<f64> = (0..n).map(|k| k as f64 / rate).collect();
    let (v, w): (Vec<f64>, Vec<f64>) = t.iter().map(|&ti| set_velocity(scenario, ti)).unzip();
    let velocity = VelocitySeries::new(t.clone(), v, w)?;
    let chain = ur5e();
    let arm = ArmInertials::ur5e();
    let still: Vec<Vec<f64>> = t.iter().map(|_| arm_pose(0.0).to_vec()).collect();
    let swing: Vec<Vec<f64>> = t.iter().map(|&ti| arm_pose(ti).to_vec()).collect();
    let opts = RunOptions { dt: 1e-3, log_every: 10, t_end: end };
    let state0 = model.initial_state(0.0, 0.0, 0.0);
    let mut logs = Vec::new();
    for q in [&still, &swing] {
        let arm_series = ArmSeries::from_trajectory(&model, &chain, &arm, &t, q)?;
        let inputs = Inputs { velocity: velocity.clone(), arm: Some(arm_series) };
        logs.push(simulate(&model, &inputs, state0, 0.0, opts)?);
    }
    let (a, b) = (&logs[0], &logs[1]);
    let mut max_lateral: f64 = 0.0;
    let mut max_heading: f64 = 0.0;
    let mut max_load_swing: f64 = 0.0;
    for (sa, sb) in a.iter().zip(b) {
        // Lateral deviation: the offset between the two runs perpendicular to the still run's heading.
        let (dx, dy) = (sb.state[idx::X] - sa.state[idx::X], sb.state[idx::Y] - sa.state[idx::Y]);
        let psi = sa.state[idx::PSI];
        max_lateral = max_lateral.max((-psi.sin() * dx + psi.cos() * dy).abs());
        max_heading = max_heading.max((sb.state[idx::PSI] - sa.state[idx::PSI]).abs());
        for k in 0..6 {
            max_load_swing = max_load_swing.max((sb.diag.normal_n[k] - sa.diag.normal_n[k]).abs());
        }
    }
    let series = |log: &[recell_dyn::sim::Sample], name: &str, k: usize, scale: f64| {
        Series::line(name, log.iter().map(|s| (s.t, s.state[k] * scale)).collect())
    };
    line_chart(
        &dir.join("dyn_iy1_y.svg"),
        &ChartSpec::new("IY1: lateral position of the MiR250", "t [s]", "y [mm]"),
        &[series(a, "arm still", idx::Y, 1000.0), series(b, "arm swinging", idx::Y, 1000.0)],
    )?;
    line_chart(
        &dir.join("dyn_iy1_heading.svg"),
        &ChartSpec::new("IY1: heading of the MiR250", "t [s]", "ψ [mrad]"),
        &[series(a, "arm still", idx::PSI, 1000.0), series(b, "arm swinging", idx::PSI, 1000.0)],
    )?;
    line_chart(
        &dir.join("dyn_iy1_q1.svg"),
        &ChartSpec::new("IY1: UR5e first joint", "t [s]", "q1 [rad]"),
        &[Series::line("q1", b.iter().map(|s| (s.t, s.arm_q1)).collect())],
    )?;
    let summary = format!(
        "Dynamics — MiR250 on run IY1 (1 m/s, {:.1} s) with the UR5e swinging q1 ±90°:\n  deviation from the arm-still run: lateral {:.1} mm, heading {:.2} mrad; normal loads change by up to {:.0} N\n",
        end,
        max_lateral * 1000.0,
        max_heading * 1000.0,
        max_load_swing
    );
    Ok(Leg {
        name: "dynamics",
        json: json!({
            "run": "IY1",
            "duration_s": end,
            "max_lateral_deviation_m": max_lateral,
            "max_heading_deviation_rad": max_heading,
            "max_normal_load_change_n": max_load_swing,
            "files": ["dyn_iy1_y.svg", "dyn_iy1_heading.svg", "dyn_iy1_q1.svg"],
        }),
        summary,
    })
}
