//! Prints the filter comparison of docs/gaze.md: per case, every filter of
//! the comparison (the arm following every filtered sample) and the raw
//! gaze, the 5-sample mean and the saccade-reset filter with the arm
//! following fixations, averaged
//! over the bundled sessions (seeds 1–8) or `seeds=A..B`; then the demo's
//! one session (the dissertation loop, seed 1, mean:5).
//!
//! `cargo run --release -p recell-gaze --example comparison_table -- [CASE_INDEX…] [seeds=A..B]`

use recell_gaze::eval::{
    COMPARISON_SEEDS, RunConfig, compare, comparison_cases, comparison_filters_for, evaluate, run_replay,
    synthetic_sessions, tuned_saccade_reset,
};
use recell_gaze::synth::SynthConfig;
use recell_gaze::{FilterSpec, FixationConfig, GazeFollower};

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
    println!("| case | filter | gaze lag [s] | × mean:5 | TCP lag [s] | jitter [mm] | reached |");
    println!("|---|---|---|---|---|---|---|");
    for (index, case) in comparison_cases().iter().enumerate() {
        if !wanted.is_empty() && !wanted.contains(&index) {
            continue;
        }
        let samples = compare(&chain, &case.synth, &case.run, &comparison_filters_for(case.name), seeds.clone())?;
        let fixations = RunConfig { fixations: Some(FixationConfig::default()), ..case.run };
        let mut followed = vec![FilterSpec::None, FilterSpec::Mean { window: 5 }];
        followed.extend(tuned_saccade_reset(case.name));
        let held = compare(&chain, &case.synth, &fixations, &followed, seeds.clone())?;
        let mean5_lag = samples.iter().find(|r| r.filter == "mean:5").map_or(f64::NAN, |r| r.lag_s);
        let rows = samples.iter().map(|r| (r, "")).chain(held.iter().map(|r| (r, " + fixations")));
        for (k, (r, suffix)) in rows.enumerate() {
            println!(
                "| {} | {}{suffix} | {:.3} | {:.2} | {:.3} | {:.1} | {}/{} |",
                if k == 0 { case.name } else { "" },
                r.filter,
                r.lag_s,
                r.lag_s / mean5_lag,
                r.tcp_lag_s,
                r.jitter_rest_m * 1e3,
                r.fixations_reached,
                r.fixations
            );
        }
    }
    // The demo's one session: the dissertation loop, seed 1, mean:5.
    let synth = SynthConfig { seed: 1, ..SynthConfig::dissertation_loop() };
    let (script, samples) = synthetic_sessions(&synth, 1..2)?.remove(0);
    let run = RunConfig {
        filter: FilterSpec::Mean { window: 5 },
        stale_after_s: 2.0,
        reset_gap_s: 2.0,
        ..RunConfig::default()
    };
    let m =
        evaluate(&run_replay(chain.clone(), &samples, run)?, Some(&script), &GazeFollower::new(chain, run.follower)?);
    println!(
        "one session with mean:5: returns home {}, largest TCP speed {:.3} m/s",
        m.returns_home, m.max_tcp_speed_m_s
    );
    Ok(())
}
