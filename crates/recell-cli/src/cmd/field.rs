//! `recell field`: analysis of a scenario's potential field — the critical
//! attractor strength α̃, the active radii, the placement constraints — and
//! (with `--out`) an SVG of its isolines and gradient lines.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use nalgebra::Point2;
use recell_io::contour::{Grid, circle, contour_chart};
use recell_io::plot::{ChartSpec, Series};
use recell_nav::Field;
use recell_nav::analysis::{active_radius, analyse};
use recell_sim::World;
use serde_json::json;

use super::sim::{load, scenario_error};
use crate::output::Output;

/// Arguments of `recell field`.
#[derive(Debug, Args)]
pub struct FieldArgs {
    /// Bundled scenario name or scenario TOML file.
    pub scenario: String,
    /// Override a scenario value (as for `recell sim`), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Time at which people are placed (moving attractors), s.
    #[arg(long, default_value_t = 0.0)]
    pub at: f64,
    /// Folder for the SVG of isolines and gradient lines.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Gradient lines of `−∇U` from `start`, in steps of `step_m`, until the
/// goal, a stall or `max_steps`.
fn gradient_line(field: &Field, start: Point2<f64>, step_m: f64, max_steps: usize) -> Vec<(f64, f64)> {
    let mut x = start;
    let mut line = vec![(x.x, x.y)];
    for _ in 0..max_steps {
        let g = field.gradient(&x);
        if g.norm() < 1e-6 || (x - field.goal.position).norm() < step_m {
            break;
        }
        x -= g.normalize() * step_m;
        line.push((x.x, x.y));
    }
    line
}

/// Runs `recell field`.
pub fn run(args: FieldArgs, out: &Output) -> anyhow::Result<()> {
    let (source, scenario) = load(&args.scenario, &args.set)?;
    let mut world = World::new(scenario.clone(), source.dir.as_deref()).map_err(scenario_error)?;
    let field = world.field_at(args.at);
    let report = analyse(&field, scenario.zero_threshold)
        .map_err(|e| crate::output::bad_input(format!("{}: {e}", scenario.name)))?;
    let obstacle_radii: Vec<f64> = report.active_radius_obstacles_m.clone();
    let attractor_radii: Vec<f64> = report.attractors.iter().map(|a| a.active_radius_m).collect();
    let alpha_tilde: Vec<f64> = report.attractors.iter().map(|a| a.critical.alpha_tilde).collect();
    let mut doc = json!({
        "scenario": scenario.name,
        "zero_threshold": scenario.zero_threshold,
        "at_s": args.at,
        "alpha_tilde": alpha_tilde.first(),
        "alpha_tilde_all": alpha_tilde,
        "active_radius_obstacle_m": obstacle_radii.first(),
        "active_radius_obstacles_m": obstacle_radii,
        "active_radius_attractor_m": attractor_radii.first(),
        "active_radius_attractors_m": attractor_radii,
        "attractors": report.attractors,
        "constraints": report.constraints,
        "all_constraints_hold": report.all_hold(),
    });
    let mut plot = None;
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join(format!("{}_field.svg", scenario.name));
        let start = Point2::new(scenario.robot.start[0], scenario.robot.start[1]);
        let goal = field.goal.position;
        let span = (goal - start).norm().max(1.0);
        let (cx, cy) = ((start.x + goal.x) / 2.0, (start.y + goal.y) / 2.0);
        let (xr, yr) = ((cx - 0.65 * span, cx + 0.65 * span), (cy - 0.45 * span, cy + 0.45 * span));
        let grid = Grid::sample(xr, yr, 160, 110, |x, y| field.value(&Point2::new(x, y)));
        let mut series = Vec::new();
        // Gradient lines from a row of starts across the start's side.
        let dir_v = (goal - start) / (goal - start).norm().max(1e-9);
        let normal = nalgebra::Vector2::new(-dir_v.y, dir_v.x);
        let mut lines = Vec::new();
        for k in -6..=6 {
            let p = start + normal * (k as f64 * 0.06 * span);
            lines.push(gradient_line(&field, p, 0.005 * span, 4000));
        }
        for (k, l) in lines.into_iter().enumerate() {
            series.push(Series::line(if k == 0 { "gradient lines" } else { "" }, l));
        }
        for (i, r) in field.repulsors.iter().enumerate() {
            let rr = active_radius(r.beta, r.gamma, scenario.zero_threshold).map(|a| a.radius_m).unwrap_or(0.0);
            series.push(Series::line(
                if i == 0 { "obstacle active region" } else { "" },
                circle((r.center.x, r.center.y), rr, 64),
            ));
        }
        let atts: Vec<(f64, f64)> =
            field.attractors.iter().filter(|a| a.alpha > 0.0).map(|a| (a.center.x, a.center.y)).collect();
        let saddles: Vec<(f64, f64)> = report
            .attractors
            .iter()
            .filter(|a| a.critical.alpha_tilde.is_finite())
            .map(|a| (a.critical.saddle.x, a.critical.saddle.y))
            .collect();
        series.push(Series::scatter("local attractor", atts));
        series.push(Series::scatter("would-be saddle", saddles));
        series.push(Series::scatter("start", vec![(start.x, start.y)]));
        series.push(Series::scatter("goal", vec![(goal.x, goal.y)]));
        contour_chart(
            &path,
            &ChartSpec::new(&format!("{}: isolines and gradient lines", scenario.name), "x [m]", "y [m]"),
            &grid,
            &grid.levels(24),
            &series,
        )?;
        plot = Some(path.display().to_string());
        doc["plot"] = json!(plot);
    }
    out.emit(&doc, || {
        let mut s = format!("{} (zero threshold {}):\n", scenario.name, scenario.zero_threshold);
        for (i, r) in report.active_radius_obstacles_m.iter().enumerate() {
            let _ = writeln!(s, "  obstacle {i}: active radius R_o* = {r:.3} m");
        }
        for (i, a) in report.attractors.iter().enumerate() {
            let _ = writeln!(
                s,
                "  attractor {i}: α̃ = {:.4}, α/α̃ = {:.3}, R_a* = {:.3} m, saddle {:.3} m from the goal (ε = {:.3} m)",
                a.critical.alpha_tilde,
                a.strength_ratio,
                a.active_radius_m,
                a.critical.saddle_offset_m,
                a.critical.epsilon_m
            );
        }
        for c in &report.constraints {
            let margin = if c.margin == f64::MAX { "∞".to_string() } else { format!("{:+.4}", c.margin) };
            let _ = writeln!(s, "  [{}] {} (margin {margin})", if c.holds { "ok" } else { "FAILS" }, c.name);
        }
        if let Some(p) = &plot {
            let _ = writeln!(s, "  plot: {p}");
        }
        s
    })
}
