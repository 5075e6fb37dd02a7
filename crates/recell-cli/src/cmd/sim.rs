//! `recell sim`: run one scenario (bundled or a TOML file) in the simulator.
//! Base scenarios run here; arm scenarios (`franka-*`, or files with
//! `kind = "arm"`) go to [`crate::cmd::sim_arm`].

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use recell_io::contour::{Grid, circle, contour_chart};
use recell_io::plot::{ChartSpec, Series, line_chart};
use recell_nav::Field;
use recell_sim::scenario::{self, Scenario};
use recell_sim::world::Sample;
use recell_sim::{RunOptions, RunResult, ScenarioError, Source, World};
use serde_json::{Value, json};

use crate::output::{Output, bad_input};

/// Arguments of `recell sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Bundled scenario name (see `--list`) or a scenario TOML file.
    #[arg(required_unless_present = "list")]
    pub scenario: Option<String>,
    /// List the bundled scenarios and exit.
    #[arg(long)]
    pub list: bool,
    /// Override a scenario value: dotted key, TOML value (repeatable), e.g.
    /// `--set controller.v_max_m_s=0.2 --set people.0.walk.speed_m_s=1.0`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Seed of every random draw (sensor noise, dropout).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Folder for the trajectory CSV and SVG plots.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Most control steps (`duration_s × rate_hz`) a base scenario may take;
    /// the run keeps its trajectory in memory (about 100 bytes a step).
    #[arg(long, default_value_t = recell_sim::scenario::MAX_STEPS)]
    pub max_steps: u64,
    /// Arm scenarios: replay this body-tracker recording as the people
    /// (the body nearest the workstation is the operator).
    #[arg(long, value_name = "FILE")]
    pub operator_recording: Option<PathBuf>,
    /// The recording's format (`auto`: by extension, `.csv` by its header).
    #[arg(long, value_enum, default_value_t = crate::cmd::sim_arm::RecordingFormat::Auto)]
    pub format: crate::cmd::sim_arm::RecordingFormat,
    /// The column-mapping TOML of a Kinect V2 CSV recording.
    #[arg(long, value_name = "FILE")]
    pub mapping: Option<PathBuf>,
    /// Where the recording's camera was: `x,y,z,roll,pitch,yaw_deg` (m, degrees; default: the recording is in the world frame).
    #[arg(long, value_name = "X,Y,Z,ROLL,PITCH,YAW_DEG", allow_hyphen_values = true)]
    pub world_from_camera: Option<String>,
    /// Repeat the recording until the run ends.
    #[arg(long = "loop", conflicts_with = "trim")]
    pub loop_recording: bool,
    /// Cut the recording at the run's end; a shorter one plays once, then its frames stop (the default).
    #[arg(long)]
    pub trim: bool,
    /// The implausible-jump rule: hold the last plausible position for one frame, or stop the arm.
    #[arg(long, value_enum, default_value_t = crate::cmd::sim_arm::JumpRuleArg::Hold)]
    pub jump_rule: crate::cmd::sim_arm::JumpRuleArg,
    /// Who sees the recording: the scenario's cameras, fused (the recording is the people's motion), or nobody but the recording itself.
    #[arg(long, value_enum, default_value_t = crate::cmd::sim_arm::RecordingViewArg::Cameras)]
    pub recording_view: crate::cmd::sim_arm::RecordingViewArg,
}

/// Whether a scenario name or file is an arm scenario.
fn is_arm(name: &str) -> bool {
    if name.starts_with("franka-") {
        return true;
    }
    Path::new(name).is_file() && Source::find(name).is_ok_and(|s| s.kind() == "arm")
}

/// A scenario error as bad input (exit 2) or a runtime error.
pub fn scenario_error(e: ScenarioError) -> anyhow::Error {
    match e {
        ScenarioError::Io { .. } => anyhow::Error::new(e),
        other => bad_input(other.to_string()),
    }
}

/// Loads a base scenario with its overrides.
pub fn load(name: &str, set: &[String]) -> anyhow::Result<(Source, Scenario)> {
    let source = Source::find(name).map_err(scenario_error)?;
    let scenario = source.load(set).map_err(scenario_error)?;
    Ok((source, scenario))
}

/// Runs `recell sim`.
pub fn run(args: SimArgs, out: &Output) -> anyhow::Result<()> {
    if args.list {
        let mut rows = scenario::list();
        rows.extend(crate::cmd::sim_arm::list());
        let json: Vec<Value> = rows.iter().map(|(n, d)| json!({"name": n, "description": d})).collect();
        return out.emit(&json, || rows.iter().map(|(n, d)| format!("{n:18} {d}\n")).collect());
    }
    let name = args.scenario.clone().unwrap_or_default();
    if is_arm(&name) {
        return crate::cmd::sim_arm::run(&args, out);
    }
    if args.operator_recording.is_some() {
        return Err(bad_input(format!("--operator-recording: `{name}` is not an arm scenario (franka-…)")));
    }
    let source = Source::find(&name).map_err(scenario_error)?;
    let scenario = source.load_with_max_steps(&args.set, args.max_steps).map_err(scenario_error)?;
    let world = World::new(scenario.clone(), source.dir.as_deref()).map_err(scenario_error)?;
    let result = world.run(RunOptions { seed: args.seed, record: args.out.is_some() });
    let mut doc = serde_json::to_value(&result.metrics)?;
    if let Some(dir) = &args.out {
        let files = write_outputs(dir, &scenario, &result, &scenario.name)?;
        doc["files"] = json!(files);
    }
    out.emit(&doc, || summary(&result))
}

/// A short human summary of a run.
pub fn summary(r: &RunResult) -> String {
    let m = &r.metrics;
    let mut s = format!(
        "{}: {} in {:.2} s, path {:.2} m, min clearance {:.3} m{}\n",
        m.scenario,
        if m.reached_goal { "reached the goal" } else { "did NOT reach the goal" },
        m.time_to_goal_s.unwrap_or(m.duration_s),
        m.path_length_m,
        m.min_clearance_m,
        if m.clearance_violated { " (VIOLATED)" } else { "" },
    );
    for (p, a) in m.passed.iter().zip(&m.approaches) {
        let _ = writeln!(
            s,
            "  {:10} passed on its {:5} closest {:.3} m (safety {:.2} m) at {:.1} s",
            p.obstacle, p.side, a.min_distance_m, a.safety_distance_m, a.at_s
        );
    }
    let _ = writeln!(
        s,
        "  max |ω| {:.2} rad/s, heading change {:.2} rad, ω reversals {}, stalls {}",
        m.max_abs_omega_rad_s, m.heading_change_rad, m.omega_reversals, m.stalls
    );
    if m.supervisor_enabled {
        let _ = writeln!(
            s,
            "  supervisor: {} protective stops ({} ticks stopped, {} slowed), fastest approach at contact {:.3} m/s",
            m.protective_stops, m.supervisor_stop_ticks, m.supervisor_limited_ticks, m.max_contact_approach_m_s
        );
    }
    s
}

/// Bounds of the path plot: the path, obstacles, people, tables, goal.
fn plot_bounds(s: &Scenario, samples: &[Sample]) -> ((f64, f64), (f64, f64)) {
    let mut pts: Vec<(f64, f64)> = samples.iter().map(|p| (p.x_m, p.y_m)).collect();
    pts.extend(samples.iter().flat_map(|p| p.people.iter().copied()));
    pts.push((s.goal.position[0], s.goal.position[1]));
    pts.push((s.robot.start[0], s.robot.start[1]));
    for o in &s.obstacles {
        pts.push((o.center[0] - o.radius_m, o.center[1] - o.radius_m));
        pts.push((o.center[0] + o.radius_m, o.center[1] + o.radius_m));
    }
    for t in &s.tables {
        pts.push((t.center[0] - t.field_size_m[0] / 2.0, t.center[1] - t.field_size_m[1] / 2.0));
        pts.push((t.center[0] + t.field_size_m[0] / 2.0, t.center[1] + t.field_size_m[1] / 2.0));
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in pts.into_iter().filter(|(x, y)| x.is_finite() && y.is_finite()) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let pad = 0.15 * ((x1 - x0).max(y1 - y0)).max(0.5);
    ((x0 - pad, x1 + pad), (y0 - pad, y1 + pad))
}

/// Path plot over the isolines of `field`: path, obstacles, people, tables,
/// attractors, start and goal.
pub fn path_plot(path: &Path, title: &str, s: &Scenario, samples: &[Sample], field: &Field) -> anyhow::Result<()> {
    let (xr, yr) = plot_bounds(s, samples);
    let grid = Grid::sample(xr, yr, 140, 100, |x, y| field.value(&nalgebra::Point2::new(x, y)));
    let mut series = vec![Series::line("base path", samples.iter().map(|p| (p.x_m, p.y_m)).collect())];
    for (i, person) in s.people.iter().enumerate() {
        series.push(Series::line(
            format!("{} path", person.name),
            samples.iter().filter_map(|p| p.people.get(i).copied()).collect(),
        ));
    }
    for o in &s.obstacles {
        series.push(Series::line(o.name.clone(), circle((o.center[0], o.center[1]), o.radius_m, 48)));
    }
    for t in &s.tables {
        let (hx, hy) = (t.size_m[0] / 2.0, t.size_m[1] / 2.0);
        let (sn, cs) = t.heading_deg.to_radians().sin_cos();
        let corner = |a: f64, b: f64| (t.center[0] + cs * a - sn * b, t.center[1] + sn * a + cs * b);
        series.push(Series::line(
            t.name.clone(),
            vec![corner(-hx, -hy), corner(hx, -hy), corner(hx, hy), corner(-hx, hy), corner(-hx, -hy)],
        ));
    }
    let attractors: Vec<(f64, f64)> =
        field.attractors.iter().filter(|a| a.alpha > 0.0).map(|a| (a.center.x, a.center.y)).collect();
    if !attractors.is_empty() {
        series.push(Series::scatter("local attractor", attractors));
    }
    series.push(Series::scatter("start", vec![(s.robot.start[0], s.robot.start[1])]));
    series.push(Series::scatter("goal", vec![(s.goal.position[0], s.goal.position[1])]));
    let levels = grid.levels(24);
    contour_chart(path, &ChartSpec::new(title, "x [m]", "y [m]"), &grid, &levels, &series)
        .with_context(|| format!("writing {}", path.display()))
}

/// Clearance (or person distance) against time with the safety band.
pub fn clearance_plot(path: &Path, title: &str, r: &RunResult) -> anyhow::Result<()> {
    let m = &r.metrics;
    let person = m.approaches.iter().find(|a| a.kind == "person");
    let t_end = r.samples.last().map_or(0.0, |p| p.t_s);
    let series = match person {
        Some(a) => vec![
            Series::line(
                "distance to the person [m]",
                r.samples.iter().map(|p| (p.t_s, p.person_distance_m)).collect(),
            ),
            Series::line(
                format!("safety distance {:.2} m", a.safety_distance_m),
                vec![(0.0, a.safety_distance_m), (t_end, a.safety_distance_m)],
            ),
        ],
        None => vec![
            Series::line("footprint clearance [m]", r.samples.iter().map(|p| (p.t_s, p.clearance_m)).collect()),
            Series::line("contact", vec![(0.0, 0.0), (t_end, 0.0)]),
        ],
    };
    line_chart(path, &ChartSpec::new(title, "t [s]", "distance [m]"), &series)
        .with_context(|| format!("writing {}", path.display()))
}

/// Writes `<stem>_trajectory.csv`, `<stem>_path.svg`, `<stem>_clearance.svg`.
pub fn write_outputs(dir: &Path, s: &Scenario, r: &RunResult, stem: &str) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let csv_path = dir.join(format!("{stem}_trajectory.csv"));
    let mut csv = String::from("t_s,x_m,y_m,heading_rad,v_m_s,omega_rad_s,person_distance_m,clearance_m");
    for p in &s.people {
        let _ = write!(csv, ",{0}_x_m,{0}_y_m", p.name);
    }
    csv.push('\n');
    for p in &r.samples {
        let _ = write!(
            csv,
            "{:.4},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5}",
            p.t_s, p.x_m, p.y_m, p.heading_rad, p.v_m_s, p.omega_rad_s, p.person_distance_m, p.clearance_m
        );
        for q in &p.people {
            let _ = write!(csv, ",{:.5},{:.5}", q.0, q.1);
        }
        csv.push('\n');
    }
    std::fs::write(&csv_path, csv).with_context(|| format!("writing {}", csv_path.display()))?;
    let path_svg = dir.join(format!("{stem}_path.svg"));
    let (field, when) = if s.people.is_empty() {
        (&r.field_at_start, "field isolines")
    } else {
        (&r.field_at_closest, "field isolines at the closest approach")
    };
    path_plot(&path_svg, &format!("{}: base path, {when}", s.name), s, &r.samples, field)?;
    let clr_svg = dir.join(format!("{stem}_clearance.svg"));
    clearance_plot(&clr_svg, &format!("{}: clearance over time", s.name), r)?;
    let mcap = dir.join(format!("{stem}.mcap"));
    super::sim_mcap::write_base(&mcap, s, r)?;
    Ok([csv_path, path_svg, clr_svg, mcap].iter().map(|p| p.display().to_string()).collect())
}
