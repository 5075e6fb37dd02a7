//! `recell dyn simulate|identify|generate|monitor|rnea`: the mobile base's
//! dynamic model (Chapter 3), its identification, synthetic runs, the
//! digital-twin monitor, and the arm's inverse dynamics.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use recell_dyn::calibration::{CalibrationPoints, run_in_mir_frame};
use recell_dyn::design::suggest_runs;
use recell_dyn::generate::{
    EXCITATIONS, Fault, FaultKind, GeneratorOptions, SCENARIOS, calibration_points, generate_run,
};
use recell_dyn::identify::{Determination, IdentifyOptions, PreparedRun, Problem, identify, validate};
use recell_dyn::model::idx;
use recell_dyn::monitor::{MonitorOptions, monitor};
use recell_dyn::runs::{Run, parse_arm_trajectory, parse_velocity};
use recell_dyn::sensitivity::{SensitivityOptions, sensitivity};
use recell_dyn::sim::{ArmSeries, Inputs, RunOptions, Sample, VelocitySeries, simulate, step_error};
use recell_dyn::uncertainty::combination;
use recell_dyn::{BaseModel, BaseParams, DynError, ParamId};
use recell_io::plot::{ChartSpec, Series, line_chart};
use recell_kin::rnea::{ArmInertials, BaseMotion, RneaData, rnea};
use recell_kin::{Chain, ur5e};
use serde_json::json;

use super::kin::parse_list;
use crate::output::{Output, bad_input};

/// Dynamics subcommands.
#[derive(Debug, Subcommand)]
pub enum DynCommand {
    /// Simulate the base (and arm) from a set-velocity file.
    Simulate(SimulateArgs),
    /// Identify parameters from recorded runs, with sensitivity and validation.
    Identify(IdentifyArgs),
    /// Write synthetic "measured" runs (Tables 3.3–3.4) and calibration points.
    Generate(GenerateArgs),
    /// Replay a run through the model and flag where it departs.
    Monitor(MonitorArgs),
    /// Inverse dynamics of the arm: joint torques and the wrench on its base.
    Rnea(RneaArgs),
}

/// Arguments of `dyn simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Bundled robot (mir250, tiago) or a robot TOML file.
    #[arg(long, default_value = "mir250")]
    pub robot: String,
    /// Set-velocity CSV: t,v_set,omega_set.
    #[arg(long)]
    pub input: PathBuf,
    /// Arm on the base (ur5e).
    #[arg(long, requires = "arm_trajectory")]
    pub arm: Option<String>,
    /// Arm joint trajectory CSV: t,q1..q6 (rad).
    #[arg(long, requires = "arm")]
    pub arm_trajectory: Option<PathBuf>,
    /// Integration step, s.
    #[arg(long, default_value_t = 1e-3)]
    pub dt: f64,
    /// Output sample interval, s.
    #[arg(long, default_value_t = 0.01)]
    pub log_dt: f64,
    /// Skip the check against half the step.
    #[arg(long)]
    pub no_error_check: bool,
    /// Folder for the CSV and SVG plots.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Arguments of `dyn identify`.
#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// Bundled robot (mir250, tiago) or a robot TOML file: the initial guess.
    #[arg(long, default_value = "mir250")]
    pub robot: String,
    /// Folder of run CSVs fitted together; repeat to add folders (each with its own calibration.csv).
    #[arg(long, required = true)]
    pub runs: Vec<PathBuf>,
    /// Parameters to identify, comma separated.
    #[arg(long, default_value = "f,f_a,ki_current,rotor_mass")]
    pub params: String,
    /// Folder of held-back runs for validation.
    #[arg(long)]
    pub validate: Option<PathBuf>,
    /// Calibration points CSV (default: calibration.csv in the runs folder, if present).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Random samples of the sensitivity analysis (0 skips it).
    #[arg(long, default_value_t = 20)]
    pub sensitivity: usize,
    /// Levenberg–Marquardt starts: the initial guess and points drawn within ±40 % of it.
    #[arg(long, default_value_t = 4)]
    pub starts: usize,
    /// Length of the residual blocks of the block-robust intervals, s.
    #[arg(long, default_value_t = 0.5)]
    pub block_s: f64,
    /// Take each run's start pose from its samples at rest instead of fitting it.
    #[arg(long)]
    pub fixed_start: bool,
    /// Skip the prediction of which run types would determine the parameters.
    #[arg(long)]
    pub no_design: bool,
    /// Integration step, s.
    #[arg(long, default_value_t = 1e-3)]
    pub dt: f64,
    /// Folder for plots and the identified robot file.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Arguments of `dyn generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Bundled robot or robot TOML file (before the true values are set).
    #[arg(long, default_value = "mir250")]
    pub robot: String,
    /// Output folder: estimation/ and validation/ with runs and calibration.csv.
    #[arg(long)]
    pub out: PathBuf,
    /// True parameter values, NAME=VALUE comma separated (default: Table 3.6).
    #[arg(long, default_value = "f=0.48,f_a=0.50,ki_current=5.5,rotor_mass=1.62")]
    pub truth: String,
    /// Seed of the measurement noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Position noise (standard deviation), m.
    #[arg(long, default_value_t = 0.0005)]
    pub noise_m: f64,
    /// Heading noise (standard deviation), rad.
    #[arg(long, default_value_t = 0.002)]
    pub heading_noise_rad: f64,
    /// Inject a dragging caster (1, 2, 5 or 6) into every run.
    #[arg(long)]
    pub fault_caster: Option<usize>,
    /// Rolling-resistance coefficient of the dragging caster.
    #[arg(long, default_value_t = 0.6)]
    pub fault_coefficient: f64,
    /// Time window of the fault, START,END in s.
    #[arg(long, default_value = "2.5,4.0")]
    pub fault_window: String,
}

/// Arguments of `dyn monitor`.
#[derive(Debug, Args)]
pub struct MonitorArgs {
    /// Bundled robot or robot TOML file (e.g. the identified one).
    #[arg(long, default_value = "mir250")]
    pub robot: String,
    /// The run CSV.
    #[arg(long)]
    pub run: PathBuf,
    /// Calibration points CSV (default: calibration.csv next to the run, if present).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Prediction window, s.
    #[arg(long, default_value_t = 1.0)]
    pub window: f64,
    /// Position threshold, m.
    #[arg(long, default_value_t = 0.02)]
    pub threshold_m: f64,
    /// Heading threshold, rad.
    #[arg(long, default_value_t = 0.02)]
    pub threshold_rad: f64,
    /// Folder for the plot.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Arguments of `dyn rnea`.
#[derive(Debug, Args)]
pub struct RneaArgs {
    /// Arm (ur5e).
    #[arg(long, default_value = "ur5e")]
    pub robot: String,
    /// Joint angles, rad, comma separated.
    #[arg(long, allow_hyphen_values = true)]
    pub q: String,
    /// Joint velocities, rad/s (default zero).
    #[arg(long, allow_hyphen_values = true)]
    pub qd: Option<String>,
    /// Joint accelerations, rad/s² (default zero).
    #[arg(long, allow_hyphen_values = true)]
    pub qdd: Option<String>,
}

/// Runs a dynamics subcommand.
pub fn run(cmd: DynCommand, out: &Output) -> anyhow::Result<()> {
    match cmd {
        DynCommand::Simulate(a) => run_simulate(a, out),
        DynCommand::Identify(a) => run_identify(a, out),
        DynCommand::Generate(a) => run_generate(a, out),
        DynCommand::Monitor(a) => run_monitor(a, out),
        DynCommand::Rnea(a) => run_rnea(a, out),
    }
}

/// Bad input for library errors caused by the user's data, runtime errors otherwise.
fn classify(e: DynError, context: &str) -> anyhow::Error {
    match e {
        DynError::Diverged { .. } | DynError::Identify(_) => anyhow::anyhow!("{context}: {e}"),
        other => bad_input(format!("{context}: {other}")),
    }
}

fn load_robot(name: &str) -> anyhow::Result<BaseParams> {
    let path = Path::new(name);
    if path.extension().is_some_and(|e| e == "toml") || path.exists() {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading robot file {name}"))?;
        BaseParams::from_toml(&text).map_err(|e| classify(e, name))
    } else {
        BaseParams::bundled(name).map_err(|e| bad_input(e.to_string()))
    }
}

fn arm_model(name: &str) -> anyhow::Result<(Chain, ArmInertials)> {
    match name.to_ascii_lowercase().as_str() {
        "ur5e" => Ok((ur5e(), ArmInertials::ur5e())),
        other => Err(bad_input(format!("--arm {other}: inertial parameters ship for ur5e only"))),
    }
}

fn read(path: &Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))
}

fn progress_bar(len: u64, message: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed}") {
        bar.set_style(style);
    }
    bar.set_message(message.to_string());
    bar
}

fn write_csv(path: &Path, columns: &[&str], rows: impl Iterator<Item = Vec<f64>>) -> anyhow::Result<()> {
    let mut s = columns.join(",");
    s.push('\n');
    for r in rows {
        let line: Vec<String> = r.iter().map(|v| format!("{v:.6}")).collect();
        s += &line.join(",");
        s.push('\n');
    }
    std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))
}

fn plot(dir: &Path, file: &str, title: &str, x: &str, y: &str, series: &[Series]) -> anyhow::Result<()> {
    line_chart(&dir.join(file), &ChartSpec::new(title, x, y), series).map_err(anyhow::Error::from)
}

fn series_of(log: &[Sample], name: &str, f: impl Fn(&Sample) -> f64) -> Series {
    Series::line(name, log.iter().map(|s| (s.t, f(s))).collect())
}

fn run_simulate(a: SimulateArgs, out: &Output) -> anyhow::Result<()> {
    if !(a.dt > 0.0 && a.dt <= 0.01 && a.log_dt >= a.dt) {
        return Err(bad_input(format!(
            "--dt must be in (0, 0.01] s and --log-dt ≥ --dt (got {} and {})",
            a.dt, a.log_dt
        )));
    }
    let params = load_robot(&a.robot)?;
    let model = BaseModel::new(params.clone()).map_err(|e| classify(e, &a.robot))?;
    let file = a.input.display().to_string();
    let vel = parse_velocity(&file, &read(&a.input)?).map_err(|e| classify(e, "set velocity"))?;
    let velocity = VelocitySeries::new(vel.t, vel.v, vel.omega).map_err(|e| classify(e, &file))?;
    let arm = match (&a.arm, &a.arm_trajectory) {
        (Some(name), Some(path)) => {
            let (chain, inertials) = arm_model(name)?;
            let f = path.display().to_string();
            let (t, q) =
                parse_arm_trajectory(&f, &read(path)?, chain.dof()).map_err(|e| classify(e, "arm trajectory"))?;
            Some(ArmSeries::from_trajectory(&model, &chain, &inertials, &t, &q).map_err(|e| classify(e, &f))?)
        }
        _ => None,
    };
    let inputs = Inputs { velocity, arm };
    let t0 = inputs.velocity.t[0];
    let t_end = inputs.velocity.end();
    let state0 = model.initial_state(0.0, 0.0, 0.0);
    let log_every = ((a.log_dt / a.dt).round() as usize).max(1);
    let started = std::time::Instant::now();
    let log = simulate(&model, &inputs, state0, t0, RunOptions { dt: a.dt, log_every, t_end })
        .map_err(|e| classify(e, "simulation"))?;
    let wall_s = started.elapsed().as_secs_f64();
    let check = if a.no_error_check {
        None
    } else {
        Some(step_error(&model, &inputs, state0, t0, a.dt, t_end).map_err(|e| classify(e, "step check"))?)
    };
    let last = log.last().expect("at least one sample");
    let max_of = |f: &dyn Fn(&Sample) -> f64| log.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
    let max_slip = max_of(&|s| s.diag.slip_ratio.iter().fold(0.0_f64, |m, v| m.max(v.abs())));
    let max_alpha = max_of(&|s| s.diag.slip_angle.iter().fold(0.0_f64, |m, v| m.max(v.abs())));
    let min_load = -max_of(&|s| -s.diag.normal_n.iter().fold(f64::INFINITY, |m, v| m.min(*v)));
    let max_current = max_of(&|s| s.diag.current_a.iter().fold(0.0_f64, |m, v| m.max(v.abs())));
    let mut files = Vec::new();
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let csv = dir.join("dyn_simulation.csv");
        write_csv(&csv, &Sample::COLUMNS, log.iter().map(Sample::row))?;
        files.push(csv.display().to_string());
        let path = Series::line("G", log.iter().map(|s| (s.state[idx::X], s.state[idx::Y])).collect());
        line_chart(&dir.join("dyn_path.svg"), &ChartSpec::new("Base path", "x [m]", "y [m]").equal(), &[path])?;
        plot(
            dir,
            "dyn_pose.svg",
            "Pose over time",
            "t [s]",
            "x, y [m], ψ [rad]",
            &[
                series_of(&log, "x", |s| s.state[idx::X]),
                series_of(&log, "y", |s| s.state[idx::Y]),
                series_of(&log, "ψ", |s| s.state[idx::PSI]),
            ],
        )?;
        plot(
            dir,
            "dyn_velocity.svg",
            "Velocity: set and model",
            "t [s]",
            "m/s, rad/s",
            &[
                series_of(&log, "v set", |s| s.set.v_m_s),
                series_of(&log, "u", |s| s.state[idx::U]),
                series_of(&log, "ω set", |s| s.set.omega_rad_s),
                series_of(&log, "ψ̇", |s| s.state[idx::R]),
            ],
        )?;
        plot(
            dir,
            "dyn_currents.svg",
            "Motor currents",
            "t [s]",
            "i [A]",
            &[series_of(&log, "left", |s| s.diag.current_a[0]), series_of(&log, "right", |s| s.diag.current_a[1])],
        )?;
        plot(
            dir,
            "dyn_slip.svg",
            "Slip of the driving wheels",
            "t [s]",
            "σ, α [-, rad]",
            &[
                series_of(&log, "σ left", |s| s.diag.slip_ratio[0]),
                series_of(&log, "σ right", |s| s.diag.slip_ratio[1]),
                series_of(&log, "α left", |s| s.diag.slip_angle[2]),
                series_of(&log, "α right", |s| s.diag.slip_angle[3]),
            ],
        )?;
        let loads: Vec<Series> =
            (0..6).map(|k| series_of(&log, &format!("wheel {}", k + 1), move |s| s.diag.normal_n[k])).collect();
        plot(dir, "dyn_normal_loads.svg", "Normal loads", "t [s]", "F_N [N]", &loads)?;
        let casters: Vec<Series> = ["1", "2", "5", "6"]
            .iter()
            .enumerate()
            .map(|(k, n)| series_of(&log, &format!("δ{n}"), move |s| s.state[idx::CASTER[k]]))
            .collect();
        plot(dir, "dyn_casters.svg", "Caster angles", "t [s]", "δ [rad]", &casters)?;
        if inputs.arm.is_some() {
            plot(
                dir,
                "dyn_arm_q1.svg",
                "Arm first joint",
                "t [s]",
                "q1 [rad]",
                &[series_of(&log, "q1", |s| s.arm_q1)],
            )?;
        }
        files.push(format!("{}/dyn_*.svg", dir.display()));
    }
    let doc = json!({
        "robot": params.name,
        "dt_s": a.dt,
        "duration_s": t_end - t0,
        "wall_time_s": wall_s,
        "final_pose": {"x_m": last.state[idx::X], "y_m": last.state[idx::Y], "psi_rad": last.state[idx::PSI]},
        "max_slip_ratio": max_slip,
        "max_slip_angle_rad": max_alpha,
        "min_normal_load_n": min_load,
        "max_current_a": max_current,
        "step_check": check,
        "samples": log.len(),
        "files": files,
    });
    out.emit(&doc, || {
        let mut s = format!(
            "Simulated {} for {:.2} s at dt = {} s in {:.3} s wall time\n  final pose x = {:.4} m, y = {:.4} m, ψ = {:.4} rad\n  max |slip ratio| {:.4}, max |slip angle| {:.4} rad, min normal load {:.1} N, max current {:.2} A\n",
            params.name, t_end - t0, a.dt, wall_s, last.state[idx::X], last.state[idx::Y], last.state[idx::PSI], max_slip, max_alpha, min_load, max_current
        );
        if let Some(c) = check {
            let _ = writeln!(s, "  step check vs dt/2: position {:.2e} m, heading {:.2e} rad", c.max_position_m, c.max_heading_rad);
        }
        for f in &files {
            let _ = writeln!(s, "  wrote {f}");
        }
        s
    })
}

/// Run files (every .csv except calibration.csv) of a folder, sorted by name.
fn load_runs(dir: &Path) -> anyhow::Result<Vec<Run>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| bad_input(format!("reading folder {}: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "csv") && p.file_name().is_some_and(|n| n != "calibration.csv"))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(bad_input(format!("{}: no run CSV files", dir.display())));
    }
    paths
        .iter()
        .map(|p| {
            let name = p.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
            Run::parse(&name, &p.display().to_string(), &read(p)?).map_err(|e| classify(e, "run"))
        })
        .collect()
}

/// `mir_from_mocap` from an explicit or default calibration file; identity without one.
fn load_calibration(
    explicit: Option<&Path>,
    default_dir: &Path,
    out: &Output,
) -> anyhow::Result<nalgebra::Isometry3<f64>> {
    let path = match explicit {
        Some(p) => Some(p.to_path_buf()),
        None => Some(default_dir.join("calibration.csv")).filter(|p| p.exists()),
    };
    match path {
        Some(p) => {
            let f = p.display().to_string();
            let pts = CalibrationPoints::parse(&f, &read(&p)?).map_err(|e| classify(e, "calibration"))?;
            pts.mir_from_mocap().map_err(|e| classify(e, &f))
        }
        None => {
            out.status("no calibration.csv: motion-capture and MiR frames taken as identical");
            Ok(nalgebra::Isometry3::identity())
        }
    }
}

fn prepare(
    model: &BaseModel,
    runs: Vec<Run>,
    mir_from_mocap: &nalgebra::Isometry3<f64>,
) -> anyhow::Result<Vec<PreparedRun>> {
    let (chain, inertials) = (ur5e(), ArmInertials::ur5e());
    runs.into_iter()
        .map(|r| {
            let name = r.name.clone();
            PreparedRun::new(model, run_in_mir_frame(&r, mir_from_mocap), Some((&chain, &inertials)))
                .map_err(|e| classify(e, &name))
        })
        .collect()
}

fn fit_plots(dir: &Path, params: &BaseParams, runs: &[PreparedRun], dt: f64, tag: &str) -> anyhow::Result<()> {
    for r in runs {
        let log = r.simulate(params, dt).map_err(|e| classify(e, &r.run.name))?;
        let model = |k: usize, name: &str| Series::line(name, log.iter().map(|p| (p[0], p[k])).collect());
        let meas = |v: &[f64], name: &str| Series::line(name, r.run.t.iter().copied().zip(v.iter().copied()).collect());
        for (k, axis, label, v) in
            [(1, "x", "x [m]", &r.run.x), (2, "y", "y [m]", &r.run.y), (3, "phi", "φ [rad]", &r.run.phi)]
        {
            plot(
                dir,
                &format!("dyn_{tag}_{}_{axis}.svg", r.run.name),
                &format!("{}: {axis}, model vs measured", r.run.name),
                "t [s]",
                label,
                &[meas(v, "measured"), model(k, "model")],
            )?;
        }
        if let Some(arm) = &r.inputs.arm {
            let q1 = Series::line("q1", arm.t.iter().copied().zip(arm.q1.iter().copied()).collect());
            plot(
                dir,
                &format!("dyn_{tag}_{}_q1.svg", r.run.name),
                &format!("{}: arm first joint", r.run.name),
                "t [s]",
                "q1 [rad]",
                &[q1],
            )?;
        }
    }
    Ok(())
}

fn run_identify(a: IdentifyArgs, out: &Output) -> anyhow::Result<()> {
    let base = load_robot(&a.robot)?;
    let model = BaseModel::new(base.clone()).map_err(|e| classify(e, &a.robot))?;
    let ids: Vec<ParamId> = a
        .params
        .split(',')
        .map(|s| s.parse::<ParamId>().map_err(|e| bad_input(format!("--params: {e}"))))
        .collect::<Result<_, _>>()?;
    if a.starts == 0 || a.block_s.is_nan() || a.block_s <= 0.0 {
        return Err(bad_input(format!("--starts must be ≥ 1 and --block-s > 0 (got {} and {})", a.starts, a.block_s)));
    }
    let mut runs = Vec::new();
    let mut mir_from_mocap = nalgebra::Isometry3::identity();
    for (k, dir) in a.runs.iter().enumerate() {
        let explicit = if k == 0 { a.calibration.as_deref() } else { None };
        let cal = load_calibration(explicit, dir, out)?;
        if k == 0 {
            mir_from_mocap = cal;
        }
        runs.extend(prepare(&model, load_runs(dir)?, &cal)?);
    }
    let options = IdentifyOptions {
        dt: a.dt,
        starts: a.starts,
        block_s: a.block_s,
        fit_start_pose: !a.fixed_start,
        ..IdentifyOptions::default()
    };

    let influence = if a.sensitivity > 0 {
        let bar = progress_bar(a.sensitivity as u64, "sensitivity");
        let sens_ids: Vec<ParamId> = ParamId::ALL.to_vec();
        let opts = SensitivityOptions { samples: a.sensitivity, dt: a.dt, ..SensitivityOptions::default() };
        let inf = sensitivity(&base, &sens_ids, &runs, &opts, &|done, _| bar.set_position(done as u64))
            .map_err(|e| classify(e, "sensitivity"))?;
        bar.finish_and_clear();
        Some(inf)
    } else {
        None
    };

    let problem = Problem { base: base.clone(), ids: ids.clone(), runs: &runs, options: options.clone() };
    let initial: Vec<f64> = ids.iter().map(|id| base.get(*id)).collect();
    let bar = progress_bar(options.max_iterations as u64, "identification");
    let started = std::time::Instant::now();
    let est = identify(&problem, &initial, &|start, i, cost| {
        if start == 0 {
            bar.set_position(i as u64);
            bar.set_message(format!("identification ({} starts), cost {cost:.3e}", a.starts));
        }
    })
    .map_err(|e| classify(e, "identification"))?;
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    let identified = problem.with_values(&est.values());
    let design = if a.no_design {
        None
    } else {
        let (chain, inertials) = (ur5e(), ArmInertials::ur5e());
        Some(suggest_runs(&problem, &est, Some((&chain, &inertials))).map_err(|e| classify(e, "run design"))?)
    };

    let (validation, held_back) = match &a.validate {
        Some(dir) => {
            let cal = load_calibration(None, dir, out).unwrap_or(mir_from_mocap);
            let held = prepare(&model, load_runs(dir)?, &cal)?;
            let before = validate(&base, &held, a.dt).map_err(|e| classify(e, "validation"))?;
            let after = validate(&identified, &held, a.dt).map_err(|e| classify(e, "validation"))?;
            (Some(json!({"initial": before, "identified": after})), held)
        }
        None => (None, Vec::new()),
    };
    let mut files = Vec::new();
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        fit_plots(dir, &identified, &runs, a.dt, "fit")?;
        fit_plots(dir, &identified, &held_back, a.dt, "validation")?;
        let file = dir.join("identified.toml");
        let mut text = toml::to_string(&identified).context("serialising the identified robot")?;
        text.insert_str(
            0,
            &format!(
                "# Identified by `recell dyn identify` from {} ({}).\n",
                a.runs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "),
                a.params
            ),
        );
        std::fs::write(&file, text).with_context(|| format!("writing {}", file.display()))?;
        files.push(file.display().to_string());
        files.push(format!("{}/dyn_fit_*.svg, dyn_validation_*.svg", dir.display()));
    }
    let doc = json!({
        "robot": base.name,
        "runs": runs.iter().map(|r| r.run.name.clone()).collect::<Vec<_>>(),
        "sensitivity": influence,
        "estimate": est,
        "design": design,
        "wall_time_s": wall_s,
        "validation": validation,
        "files": files,
    });
    out.emit(&doc, || {
        let mut s = format!("Identified {} on {} runs in {} iterations ({:.1} s): {}\n", a.params, runs.len(), est.iterations, wall_s, est.stop_reason);
        if let Some(inf) = &influence {
            s += "  sensitivity (parameter influence, mean |index| over runs):\n";
            for i in inf.iter().take(6) {
                let _ = writeln!(s, "    {:<15} {:.2}  per run {:?}", i.name, i.mean_abs, i.per_run.iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>());
            }
        }
        let _ = writeln!(s, "  95 % intervals: {}", est.interval_method);
        for p in &est.params {
            let _ = writeln!(s, "  {:<12} {:.5} → {:.5}  95 % [{:.5}, {:.5}] (robust s.e. {:.2e}, white {:.2e}), {} determined{}", p.name, p.initial, p.value, p.ci95[0], p.ci95[1], p.std_error, p.std_error_white, match p.determined { Determination::Well => "well", Determination::Poorly => "poorly", Determination::Not => "not" }, if p.at_bound { ", at bound" } else { "" });
        }
        let id = &est.identifiability;
        let _ = writeln!(s, "  Fisher information (relative parameters): condition number {:.3e}, weakest direction {} (95 % ±{:.1} %)", id.fisher_condition, combination(&id.names.iter().map(String::as_str).collect::<Vec<_>>(), &id.weakest_direction), 100.0 * id.weakest_half_width);
        let agree = est.starts.iter().filter(|st| st.verdict == "best" || st.verdict == "same minimum").count();
        let _ = writeln!(s, "  starts: {agree} of {} reached the same minimum{}", est.starts.len(), if est.starts_agree { "" } else { " — they disagree, see the warnings" });
        for w in &id.warnings {
            let _ = writeln!(s, "  warning: {w}");
        }
        if let Some(d) = &design {
            for t in &d.suggestions {
                let _ = writeln!(s, "  suggestion: {t}");
            }
        }
        for r in &est.fit {
            let _ = writeln!(s, "  fit {:<5} RMSE x {:.2e} m, y {:.2e} m, φ {:.2e} rad", r.run, r.x_m, r.y_m, r.phi_rad);
        }
        if let Some(after) = validation.as_ref().and_then(|v| v["identified"].as_array()) {
            let v = validation.as_ref().expect("checked above");
            {
                for (r, b) in after.iter().zip(v["initial"].as_array().into_iter().flatten()) {
                    let _ = writeln!(s, "  validation {:<5} RMSE x {:.2e} m, y {:.2e} m, φ {:.2e} rad (initial guess: x {:.2e}, y {:.2e}, φ {:.2e})",
                        r["run"].as_str().unwrap_or(""), r["x_m"].as_f64().unwrap_or(f64::NAN), r["y_m"].as_f64().unwrap_or(f64::NAN), r["phi_rad"].as_f64().unwrap_or(f64::NAN),
                        b["x_m"].as_f64().unwrap_or(f64::NAN), b["y_m"].as_f64().unwrap_or(f64::NAN), b["phi_rad"].as_f64().unwrap_or(f64::NAN));
                }
            }
        }
        for f in &files {
            let _ = writeln!(s, "  wrote {f}");
        }
        s
    })
}

fn run_generate(a: GenerateArgs, out: &Output) -> anyhow::Result<()> {
    let mut truth = load_robot(&a.robot)?;
    for item in a.truth.split(',').filter(|s| !s.trim().is_empty()) {
        let (name, value) =
            item.split_once('=').ok_or_else(|| bad_input(format!("--truth: '{item}' is not NAME=VALUE")))?;
        let id: ParamId = name.parse().map_err(|e| bad_input(format!("--truth: {e}")))?;
        let v: f64 = value.trim().parse().map_err(|_| bad_input(format!("--truth: '{value}' is not a number")))?;
        truth.set(id, v);
    }
    truth.validate().map_err(|e| bad_input(format!("--truth: {e}")))?;
    if !(a.noise_m >= 0.0 && a.heading_noise_rad >= 0.0) {
        return Err(bad_input("--noise-m and --heading-noise-rad must be ≥ 0"));
    }
    let fault = match a.fault_caster {
        Some(c) => {
            let caster = [1, 2, 5, 6]
                .iter()
                .position(|&k| k == c)
                .ok_or_else(|| bad_input("--fault-caster must be 1, 2, 5 or 6"))?;
            let w = parse_list(&a.fault_window, "--fault-window")?;
            if w.len() != 2 || w[1] <= w[0] {
                return Err(bad_input("--fault-window must be START,END with END > START"));
            }
            Some(Fault {
                start_s: w[0],
                end_s: w[1],
                kind: FaultKind::DraggingCaster { caster, coefficient: a.fault_coefficient },
            })
        }
        None => None,
    };
    let opts = GeneratorOptions {
        seed: a.seed,
        position_noise_m: a.noise_m,
        heading_noise_rad: a.heading_noise_rad,
        ..GeneratorOptions::default()
    };
    let (chain, inertials) = (ur5e(), ArmInertials::ur5e());
    let cal = calibration_points(&opts).to_csv();
    let mut written = Vec::new();
    for sub in ["estimation", "validation", "excitation"] {
        let dir = a.out.join(sub);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        std::fs::write(dir.join("calibration.csv"), &cal).context("writing calibration.csv")?;
    }
    for (i, s) in SCENARIOS.iter().chain(&EXCITATIONS).enumerate() {
        let run = generate_run(&truth, i, s, Some((&chain, &inertials)), &opts, fault.as_ref())
            .map_err(|e| classify(e, s.name))?;
        let sub = if i >= SCENARIOS.len() {
            "excitation"
        } else if s.estimation {
            "estimation"
        } else {
            "validation"
        };
        let path = a.out.join(sub).join(format!("{}.csv", s.name));
        std::fs::write(&path, run.to_csv()).with_context(|| format!("writing {}", path.display()))?;
        written.push(json!({"run": s.name, "file": path.display().to_string(), "samples": run.t.len(), "arm": run.q.is_some(), "estimation": s.estimation}));
    }
    let truth_file = a.out.join("truth.toml");
    std::fs::write(&truth_file, toml::to_string(&truth).context("serialising the true robot")?)
        .context("writing truth.toml")?;
    let doc = json!({"robot": truth.name, "truth": a.truth, "seed": a.seed, "noise_m": a.noise_m, "runs": written, "truth_file": truth_file.display().to_string(), "fault": a.fault_caster});
    out.emit(&doc, || {
        let mut s = format!("Wrote {} synthetic runs (truth {}) to {}/estimation, /validation and /excitation (the designed runs {}), with calibration.csv and truth.toml\n", SCENARIOS.len() + EXCITATIONS.len(), a.truth, a.out.display(), EXCITATIONS.iter().map(|e| e.name).collect::<Vec<_>>().join(", "));
        if let Some(c) = a.fault_caster {
            let _ = writeln!(s, "  with caster {c} dragging (coefficient {}) during {} s", a.fault_coefficient, a.fault_window);
        }
        s
    })
}

fn run_monitor(a: MonitorArgs, out: &Output) -> anyhow::Result<()> {
    let params = load_robot(&a.robot)?;
    let model = BaseModel::new(params.clone()).map_err(|e| classify(e, &a.robot))?;
    let name = a.run.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let run = Run::parse(&name, &a.run.display().to_string(), &read(&a.run)?).map_err(|e| classify(e, "run"))?;
    let dir = a.run.parent().unwrap_or(Path::new("."));
    let cal = load_calibration(a.calibration.as_deref(), dir, out)?;
    let prepared = prepare(&model, vec![run], &cal)?.remove(0);
    let opts = MonitorOptions {
        window_s: a.window,
        position_threshold_m: a.threshold_m,
        heading_threshold_rad: a.threshold_rad,
        ..MonitorOptions::default()
    };
    let report = monitor(&model, &prepared, &opts).map_err(|e| classify(e, "monitor"))?;
    let flagged: Vec<_> = report.flagged().cloned().collect();
    let mut files = Vec::new();
    if let Some(d) = &a.out {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
        let pos = Series::line(
            "position deviation [m]",
            report.windows.iter().map(|w| (w.end_s, w.position_error_m)).collect(),
        );
        let head = Series::line(
            "heading deviation [rad]",
            report.windows.iter().map(|w| (w.end_s, w.heading_error_rad.abs())).collect(),
        );
        let thr = Series::line(
            "threshold",
            vec![(prepared.run.t[0], a.threshold_m), (*prepared.run.t.last().unwrap_or(&0.0), a.threshold_m)],
        );
        let marks = Series::scatter(
            "flagged",
            flagged.iter().map(|w| (w.end_s, w.position_error_m.max(w.heading_error_rad.abs()))).collect(),
        );
        plot(
            d,
            &format!("dyn_monitor_{name}.svg"),
            &format!("{name}: measured vs model, per {} s window", a.window),
            "t [s]",
            "deviation",
            &[pos, head, thr, marks],
        )?;
        files.push(d.join(format!("dyn_monitor_{name}.svg")).display().to_string());
    }
    let doc = json!({"run": name, "windows": report.windows, "flagged": flagged, "files": files});
    out.emit(&doc, || {
        let mut s = format!(
            "Monitored {name}: {} windows of {} s, {} flagged\n",
            report.windows.len(),
            a.window,
            flagged.len()
        );
        for w in &flagged {
            let _ = writeln!(
                s,
                "  {:.2}–{:.2} s: position {:.4} m, heading {:.4} rad",
                w.start_s, w.end_s, w.position_error_m, w.heading_error_rad
            );
        }
        for f in &files {
            let _ = writeln!(s, "  wrote {f}");
        }
        s
    })
}

fn run_rnea(a: RneaArgs, out: &Output) -> anyhow::Result<()> {
    let (chain, inertials) = arm_model(&a.robot)?;
    let dof = chain.dof();
    let q = parse_list(&a.q, "--q")?;
    let qd = a.qd.as_deref().map(|s| parse_list(s, "--qd")).transpose()?.unwrap_or_else(|| vec![0.0; dof]);
    let qdd = a.qdd.as_deref().map(|s| parse_list(s, "--qdd")).transpose()?.unwrap_or_else(|| vec![0.0; dof]);
    for (v, n) in [(&q, "--q"), (&qd, "--qd"), (&qdd, "--qdd")] {
        if v.len() != dof {
            return Err(bad_input(format!("{n}: expected {dof} values, got {}", v.len())));
        }
    }
    let mut data = RneaData::new(&chain);
    rnea(&chain, &inertials, &mut data, &q, &qd, &qdd, &BaseMotion::default()).map_err(|e| bad_input(e.to_string()))?;
    let w = data.wrench_on_base;
    let tau = data.tau(&chain).to_vec();
    let doc = json!({
        "robot": a.robot,
        "q": q, "qd": qd, "qdd": qdd,
        "tau": tau,
        "base_wrench": {"force": [w.force.x, w.force.y, w.force.z], "torque": [w.torque.x, w.torque.y, w.torque.z]},
        "frame": "arm base frame, gravity along -z; base_wrench is the wrench the arm applies to its mount, torque about the base origin",
        "inertial_source": inertials.source,
    });
    out.emit(&doc, || {
        format!(
            "{} joint torques [N·m]: {}\n  wrench on the base: force ({:.3}, {:.3}, {:.3}) N, torque ({:.3}, {:.3}, {:.3}) N·m (arm base frame, gravity −z)\n",
            a.robot,
            tau.iter().map(|t| format!("{t:.4}")).collect::<Vec<_>>().join(", "),
            w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z
        )
    })
}
