//! `recell`: plan, simulate and run a collaborative battery-disassembly cell.
//!
//! Exit codes: 0 success, 1 failure while running, 2 bad usage or bad input.

mod cmd;
mod output;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use output::{BadInput, Output};

/// recell: a collaborative EV-battery disassembly cell (planning, navigation,
/// arm safety, vision, gaze, dynamics), in simulation or on ROS 2 robots.
#[derive(Debug, Parser)]
#[command(name = "recell", version, about, propagate_version = true)]
struct Cli {
    /// Print one JSON document on stdout instead of the human summary.
    #[arg(long, global = true)]
    json: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the bundled demonstration in the simulator and write out/demo/.
    Demo(cmd::demo::DemoArgs),
    /// Gaze-following UR5 from OpenFace 2.0 output; synthetic OpenFace sessions.
    #[command(subcommand)]
    Gaze(cmd::gaze::GazeCommand),
    /// Potential-field analysis of a base scenario: α̃, active radii, constraints, isolines.
    Field(cmd::field::FieldArgs),
    /// Run one simulator scenario (base or arm); `--list` shows the bundled ones.
    Sim(cmd::sim::SimArgs),
    /// Monte Carlo sweep of a base scenario (collision rate, clearance quantiles),
    /// or of the whole cell with `recell sweep cell` / `cell:FILE.toml`.
    Sweep(cmd::sweep::SweepArgs),
    /// Search the varied parameters for the worst case (cross-entropy
    /// method) instead of sampling them; writes the scenario that replays it.
    Falsify(cmd::falsify::FalsifyArgs),
    /// Rebuild the report and plots of a cell run from its MCAP recording alone.
    Replay(cmd::cell::ReplayArgs),
    /// Run the cell's executive on real robots over ROS 2 (no ROS installation needed).
    #[cfg(feature = "ros")]
    Ros(cmd::ros::RosArgs),
    /// The simulated cell on ROS 2 (robot drivers, sensors, operator), in
    /// lockstep with `recell ros --use-sim-time`.
    #[cfg(feature = "ros")]
    RosWorld(cmd::ros_world::RosWorldArgs),
    /// Kinematics of the catalog robots (UR5, UR5e, FR3) or a URDF chain.
    #[command(subcommand)]
    Kin(cmd::kin::KinCommand),
    /// Dynamics of the mobile base and the arm on it: simulate, identify, generate runs, monitor, RNEA.
    #[command(subcommand, name = "dyn")]
    Dyn(cmd::dynamics::DynCommand),
    /// Disassembly planning: who does which step when (random list scheduling or the optimiser).
    Plan(cmd::plan::PlanArgs),
    /// ArUco markers: generate, detect (with pose), benchmark the detector.
    #[command(subcommand)]
    Markers(cmd::markers::MarkersCommand),
    /// Pose of a battery object in the arm base frame from one camera image.
    Locate(cmd::locate::LocateArgs),
    /// Calibrations: three-point, rigid, Kinect cones, camera-to-arm hand-eye.
    #[command(subcommand)]
    Calibrate(cmd::calibrate::CalibrateCommand),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap prints help/version with exit 0 and usage errors with 2.
            let code = e.exit_code();
            e.print().ok();
            return ExitCode::from(code as u8);
        }
    };
    let out = Output::new(cli.json);
    let result = match cli.command {
        Command::Demo(args) => cmd::demo::run(args, &out),
        Command::Field(args) => cmd::field::run(args, &out),
        Command::Sim(args) => cmd::sim::run(args, &out),
        Command::Sweep(args) => cmd::sweep::run(args, &out),
        Command::Falsify(args) => cmd::falsify::run(args, &out),
        Command::Replay(args) => cmd::cell::replay(args, &out),
        #[cfg(feature = "ros")]
        Command::Ros(args) => cmd::ros::run(args, &out),
        #[cfg(feature = "ros")]
        Command::RosWorld(args) => cmd::ros_world::run(args, &out),
        Command::Gaze(c) => cmd::gaze::run(c, &out),
        Command::Kin(c) => cmd::kin::run(c, &out),
        Command::Dyn(c) => cmd::dynamics::run(c, &out),
        Command::Plan(args) => cmd::plan::run(args, &out, cli.json),
        Command::Markers(c) => cmd::markers::run(c, &out),
        Command::Locate(args) => cmd::locate::run(args, &out),
        Command::Calibrate(c) => cmd::calibrate::run(c, &out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

/// The exit code of an error: 2 when anything in its chain marks bad input
/// (a [`BadInput`], or a file that is not UTF-8 text), else 1.
fn exit_code(e: &anyhow::Error) -> u8 {
    let bad = e.chain().any(|c| {
        c.downcast_ref::<BadInput>().is_some()
            || c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::InvalidData)
            || c.downcast_ref::<recell_core::limits::NotUtf8>().is_some()
    });
    if bad { 2 } else { 1 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_input_anywhere_in_the_chain_is_exit_2() {
        use anyhow::Context;
        assert_eq!(exit_code(&output::bad_input("x.toml: line 3: bad")), 2);
        let wrapped = Err::<(), _>(output::bad_input("inner")).context("outer").unwrap_err();
        assert_eq!(exit_code(&wrapped), 2);
        let not_utf8 = std::fs::read_to_string(write_temp(b"a\xff")).unwrap_err();
        assert_eq!(exit_code(&anyhow::Error::new(not_utf8).context("reading robot file")), 2);
        let missing_dir = std::io::Error::new(std::io::ErrorKind::PermissionDenied, "cannot create out/");
        assert_eq!(exit_code(&anyhow::Error::new(missing_dir)), 1);
    }

    fn write_temp(bytes: &[u8]) -> std::path::PathBuf {
        let p = std::env::temp_dir().join(format!("recell-exit-{}.csv", std::process::id()));
        std::fs::write(&p, bytes).unwrap();
        p
    }
}
