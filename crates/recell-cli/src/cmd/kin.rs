//! `recell kin fk|jacobian|ik`: kinematics of a catalog robot or a URDF chain.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};
use recell_core::frames::{to_rows, to_xyz_rpy};
use recell_kin::urdf::chain_from_urdf_file;
use recell_kin::{Chain, ChainData, Jacobian, ResolvedRateIk, Robot, forward_kinematics, tcp_jacobian};
use serde::Serialize;

use crate::output::{Output, bad_input};

/// Kinematics subcommands.
#[derive(Debug, Subcommand)]
pub enum KinCommand {
    /// Print the TCP pose in the base frame.
    Fk(ChainArgs),
    /// Print the 6×n geometric Jacobian at the TCP in the base frame.
    Jacobian(ChainArgs),
    /// Solve inverse kinematics for a TCP position (orientation of the start pose kept).
    Ik(IkArgs),
}

/// Which chain, at which joint values.
#[derive(Debug, Args)]
pub struct ChainArgs {
    /// Catalog robot: ur5, ur5e or fr3.
    #[arg(long, default_value = "fr3", conflicts_with = "urdf")]
    pub robot: String,
    /// Load the chain from a URDF file instead of the catalog.
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// Tip link of the URDF chain (default: the end of the single path).
    #[arg(long, requires = "urdf")]
    pub tip: Option<String>,
    /// Joint values in radians, comma separated (free joints only), or `home`.
    #[arg(long, allow_hyphen_values = true, default_value = "home")]
    pub q: String,
    /// Lock joint J (1-based) at VALUE radians: `--lock 3=0`. Repeatable.
    #[arg(long = "lock", value_name = "J=VALUE", allow_hyphen_values = true)]
    pub locks: Vec<String>,
    /// Accept joint values outside the joint limits.
    #[arg(long)]
    pub allow_outside_limits: bool,
}

/// Inverse kinematics arguments.
#[derive(Debug, Args)]
pub struct IkArgs {
    #[command(flatten)]
    pub chain: ChainArgs,
    /// Target TCP position x,y,z in metres in the base frame.
    #[arg(long, allow_hyphen_values = true)]
    pub target: String,
}

#[derive(Serialize)]
struct KinReport {
    robot: String,
    q: Vec<f64>,
    pose: [[f64; 4]; 4],
    #[serde(skip_serializing_if = "Option::is_none")]
    jacobian: Option<Vec<Vec<f64>>>,
}

#[derive(Serialize)]
struct IkReport {
    robot: String,
    q_start: Vec<f64>,
    q: Vec<f64>,
    converged: bool,
    iterations: usize,
    position_error_m: f64,
    orientation_error_rad: f64,
    pose: [[f64; 4]; 4],
}

/// Parses a comma-separated list of numbers; names the position of a bad one.
pub fn parse_list(text: &str, what: &str) -> anyhow::Result<Vec<f64>> {
    text.split(',')
        .enumerate()
        .map(|(i, s)| {
            let s = s.trim();
            s.parse::<f64>()
                .map_err(|_| bad_input(format!("{what}: value {} ('{s}') is not a number", i + 1)))
                .and_then(|v| {
                    if v.is_finite() { Ok(v) } else { Err(bad_input(format!("{what}: value {} is not finite", i + 1))) }
                })
        })
        .collect()
}

/// The chain the arguments describe, and its joint vector.
pub fn resolve(args: &ChainArgs) -> anyhow::Result<(Chain, Vec<f64>)> {
    let (mut chain, home) = match &args.urdf {
        Some(path) => {
            let chain = chain_from_urdf_file(path, None, args.tip.as_deref()).map_err(|e| bad_input(e.to_string()))?;
            let home = chain.free_limits().map(|l| 0.0_f64.clamp(l.lower, l.upper)).collect();
            (chain, home)
        }
        None => {
            let robot: Robot = args.robot.parse().map_err(|e: recell_kin::KinError| bad_input(e.to_string()))?;
            (robot.chain(), robot.home())
        }
    };
    let mut home: Vec<Option<f64>> = home.into_iter().map(Some).collect();
    for lock in &args.locks {
        let (j, v) =
            lock.split_once('=').ok_or_else(|| bad_input(format!("--lock '{lock}': expected J=VALUE, e.g. 3=0")))?;
        let j: usize =
            j.trim().parse().map_err(|_| bad_input(format!("--lock '{lock}': joint '{j}' is not a number")))?;
        let v: f64 =
            v.trim().parse().map_err(|_| bad_input(format!("--lock '{lock}': value '{v}' is not a number")))?;
        chain = chain.lock(j, v).map_err(|e| bad_input(format!("--lock {lock}: {e}")))?;
        if let Some(slot) = home.get_mut(j - 1) {
            *slot = None;
        }
    }
    let q = if args.q.trim().eq_ignore_ascii_case("home") {
        home.into_iter().flatten().collect()
    } else {
        parse_list(&args.q, "--q")?
    };
    chain.check_q(&q, !args.allow_outside_limits).map_err(|e| {
        let hint =
            if matches!(e, recell_kin::KinError::OutsideLimits { .. }) { " (use --allow-outside-limits)" } else { "" };
        bad_input(format!("--q: {e}{hint}"))
    })?;
    Ok((chain, q))
}

fn pose_text(rows: &[[f64; 4]; 4], xyzrpy: [f64; 6]) -> String {
    let mut s = String::from("TCP pose in the base frame (4x4):\n");
    for r in rows {
        s += &format!("  {:>10.6} {:>10.6} {:>10.6} {:>10.6}\n", r[0], r[1], r[2], r[3]);
    }
    s += &format!(
        "  xyz = ({:.6}, {:.6}, {:.6}) m, rpy = ({:.6}, {:.6}, {:.6}) rad\n",
        xyzrpy[0], xyzrpy[1], xyzrpy[2], xyzrpy[3], xyzrpy[4], xyzrpy[5]
    );
    s
}

/// Runs a kinematics subcommand.
pub fn run(cmd: KinCommand, out: &Output) -> anyhow::Result<()> {
    match cmd {
        KinCommand::Fk(args) => fk_or_jacobian(&args, false, out),
        KinCommand::Jacobian(args) => fk_or_jacobian(&args, true, out),
        KinCommand::Ik(args) => ik(&args, out),
    }
}

fn fk_or_jacobian(args: &ChainArgs, with_jacobian: bool, out: &Output) -> anyhow::Result<()> {
    let (chain, q) = resolve(args)?;
    let mut data = ChainData::new(&chain);
    forward_kinematics(&chain, &mut data, &q).context("forward kinematics")?;
    let tcp = data.base_from_tcp();
    let jacobian = if with_jacobian {
        let mut jac = Jacobian::zeros();
        tcp_jacobian(&chain, &data, &mut jac)?;
        Some((0..6).map(|r| (0..chain.dof()).map(|c| jac[(r, c)]).collect()).collect::<Vec<Vec<f64>>>())
    } else {
        None
    };
    let report = KinReport { robot: chain.name.clone(), q: q.clone(), pose: to_rows(&tcp), jacobian };
    out.emit(&report, || {
        let mut s = format!("{} at q = {:?}\n", report.robot, report.q);
        s += &pose_text(&report.pose, to_xyz_rpy(&tcp));
        if let Some(j) = &report.jacobian {
            s += "Jacobian at the TCP (rows vx vy vz wx wy wz; one column per free joint):\n";
            for (row, name) in j.iter().zip(["vx", "vy", "vz", "wx", "wy", "wz"]) {
                s += &format!("  {name} ");
                for v in row {
                    s += &format!("{v:>10.6}");
                }
                s += "\n";
            }
        }
        s
    })
}

fn ik(args: &IkArgs, out: &Output) -> anyhow::Result<()> {
    let (chain, q) = resolve(&args.chain)?;
    let target = parse_list(&args.target, "--target")?;
    if target.len() != 3 {
        return Err(bad_input(format!("--target: expected x,y,z, got {} values", target.len())));
    }
    let mut data = ChainData::new(&chain);
    forward_kinematics(&chain, &mut data, &q)?;
    let mut goal = data.base_from_tcp();
    goal.translation.vector = nalgebra::Vector3::new(target[0], target[1], target[2]);
    let sol = ResolvedRateIk::default().solve(&chain, &q, &goal)?;
    forward_kinematics(&chain, &mut data, &sol.q)?;
    let report = IkReport {
        robot: chain.name.clone(),
        q_start: q,
        q: sol.q.clone(),
        converged: sol.converged,
        iterations: sol.iterations,
        position_error_m: sol.position_error,
        orientation_error_rad: sol.orientation_error,
        pose: to_rows(&data.base_from_tcp()),
    };
    out.emit(&report, || {
        format!(
            "{}: {} after {} iterations, position error {:.3e} m, orientation error {:.3e} rad\nq = {:?}\n",
            report.robot,
            if report.converged { "converged" } else { "did NOT converge" },
            report.iterations,
            report.position_error_m,
            report.orientation_error_rad,
            report.q
        )
    })?;
    if sol.converged {
        Ok(())
    } else {
        Err(anyhow::anyhow!("inverse kinematics did not converge (target unreachable?)"))
    }
}
