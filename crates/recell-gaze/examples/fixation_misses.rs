//! Lists every fixation the arm did not reach on the synthetic sessions of
//! the filter comparison, with what the arm and the gaze did during it, and
//! a cause for each (see docs/gaze.md, "Fixations reached").
//!
//! `cargo run --release -p recell-gaze --example fixation_misses -- [CASE_INDEX…] [seeds=A..B] [filter=SPEC] [fixations=off|on|RADIUS_M,MIN_DURATION_S] [quiet] [show=SEED]`
//!
//! Causes, first match wins: `blink or outlier followed` (from 0.5 s after
//! the saccade on, the followed point strayed over 0.2 m from the true
//! one), `edge of reach` (the TCP left the work height by over 50 mm: the
//! arm was stretched to its reach), `arriving from home` (the first
//! fixation after looking away, the arm starting at home, and never within
//! twice the stop distance), `jitter about the stop distance` (within twice
//! the stop distance of the followed point, never within it), otherwise
//! `arriving late`. `ramp=M` sets the controller's speed ramp, `show=SEED`
//! prints every tenth tick of that seed's misses.

use recell_gaze::eval::{COMPARISON_SEEDS, RunConfig, comparison_cases, evaluate, run_replay, synthetic_sessions};
use recell_gaze::{FilterSpec, FixationConfig, GazeFollower, Mode};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let chain = recell_kin::ur5().with_tool(recell_kin::catalog::rg2_tool());
    let args: Vec<String> = std::env::args().skip(1).collect();
    let wanted: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let seeds = match args.iter().find_map(|a| a.strip_prefix("seeds=")) {
        Some(range) => {
            let (a, b) = range.split_once("..").ok_or("seeds=A..B")?;
            a.parse::<u64>()?..b.parse::<u64>()?
        }
        None => COMPARISON_SEEDS,
    };
    let filter: FilterSpec = args.iter().find_map(|a| a.strip_prefix("filter=")).unwrap_or("none").parse()?;
    let fixations = match args.iter().find_map(|a| a.strip_prefix("fixations=")) {
        None | Some("off") => None,
        Some("on") => Some(FixationConfig::default()),
        Some(values) => {
            let v: Vec<f64> = values.split(',').map(str::parse).collect::<Result<_, _>>()?;
            let &[radius_m, min_duration_s] = &v[..] else { return Err("fixations=RADIUS_M,MIN_DURATION_S".into()) };
            Some(FixationConfig { radius_m, min_duration_s, ..FixationConfig::default() })
        }
    };
    let ramp: Option<f64> = args.iter().find_map(|a| a.strip_prefix("ramp=")).map(str::parse).transpose()?;
    let quiet = args.iter().any(|a| a == "quiet");
    let show: Option<u64> = args.iter().find_map(|a| a.strip_prefix("show=")).map(str::parse).transpose()?;
    for (index, case) in comparison_cases().iter().enumerate() {
        if !wanted.is_empty() && !wanted.contains(&index) {
            continue;
        }
        let mut run = RunConfig { filter, fixations, ..case.run };
        if let Some(r) = ramp {
            run.follower.speed_ramp_m = r;
        }
        let follower = GazeFollower::new(chain.clone(), run.follower)?;
        let stop = run.follower.stop_distance_m;
        let (mut total, mut reached) = (0, 0);
        for (seed, (script, samples)) in seeds.clone().zip(synthetic_sessions(&case.synth, seeds.clone())?) {
            let trace = run_replay(chain.clone(), &samples, run)?;
            let m = evaluate(&trace, Some(&script), &follower);
            total += m.fixations.unwrap_or(0);
            reached += m.fixations_reached.unwrap_or(0);
            let times = m.time_within_stop_s.unwrap_or_default();
            let fixations = script.segments.iter().filter(|s| s.fixation.is_some());
            for (seg, &time) in fixations.zip(&times) {
                if time > 0.0 {
                    continue;
                }
                let ticks: Vec<_> = trace.ticks.iter().filter(|t| t.t >= seg.start_s && t.t < seg.end_s).collect();
                let truth = seg.point_xy_m;
                let dist = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
                let min_followed = ticks.iter().filter_map(|t| t.distance_m).fold(f64::INFINITY, f64::min);
                let end_tcp = ticks.last().map_or(f64::NAN, |t| dist([t.tcp[0], t.tcp[1]], truth));
                let settled: Vec<_> = ticks.iter().filter(|t| t.t >= seg.start_s + seg.saccade_s + 0.5).collect();
                let blink = settled.iter().filter_map(|t| t.target_xy).any(|p| dist(p, truth) > 0.2);
                let from_home = ticks.first().is_some_and(|t| matches!(t.mode, Mode::Waiting | Mode::Homing));
                let z_error = ticks.iter().map(|t| (t.tcp[2] - follower.work_z()).abs()).fold(0.0, f64::max);
                let off_truth = settled.iter().filter_map(|t| t.target_xy).map(|p| dist(p, truth)).fold(0.0, f64::max);
                let cause = if blink {
                    "blink or outlier followed"
                } else if z_error > 0.05 {
                    "edge of reach (work height lost)"
                } else if from_home && min_followed > 2.0 * stop {
                    "arriving from home"
                } else if min_followed < 2.0 * stop {
                    "jitter about the stop distance"
                } else {
                    "arriving late"
                };
                if show == Some(seed) {
                    for t in ticks.iter().step_by(10) {
                        let f = t.target_xy.map_or("-".to_string(), |p| format!("({:.3}, {:.3})", p[0], p[1]));
                        let raw = t.raw_xy.map_or("-".to_string(), |p| format!("({:.3}, {:.3})", p[0], p[1]));
                        let d = t.distance_m.map_or(f64::NAN, |d| d);
                        println!(
                            "  t {:.2} raw {raw} followed {f} tcp ({:.3}, {:.3}, {:.3}) d {d:.3} {:?}",
                            t.t, t.tcp[0], t.tcp[1], t.tcp[2], t.mode
                        );
                    }
                }
                if quiet {
                    continue;
                }
                println!(
                    "{} seed {seed} fixation {:?} ({:.1} s): nearest the followed point {:.3} m, TCP from the truth at the end {:.3} m, followed point off the truth by up to {:.3} m after the saccade, work height off by up to {:.3} m: {cause}",
                    case.name,
                    seg.fixation,
                    seg.end_s - seg.start_s,
                    min_followed,
                    end_tcp,
                    off_truth,
                    z_error,
                );
            }
        }
        let stage = fixations.map_or("off".to_string(), |f| format!("{},{}", f.radius_m, f.min_duration_s));
        println!("{}: {filter}, fixations {stage}: {reached} of {total} reached", case.name);
    }
    Ok(())
}
