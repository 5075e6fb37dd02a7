//! Sweeps the saccade-reset filter's threshold K, local window L and follow
//! fraction W under each blink gate, on
//! the synthetic sessions of the OpenFace-like comparison cases, and prints
//! each setting's gaze lag and jitter as fractions of the 5-sample mean's.
//!
//! `cargo run --release -p recell-gaze --example saccade_sweep -- [CASE_INDEX…] [seeds=A..B] [k=A,B,…] [l=A,B,…] [w=A,B,…] [blinks=auto,au45,gaze,off] [au45=R]`
//!
//! Defaults: cases 0 and 2 (2–3 Hz and 20–30 Hz, OpenFace-like noise),
//! seeds 101..133 (the tuning sessions, disjoint from the judged 1–32).

use recell_gaze::eval::{RunConfig, comparison_cases, filter_quality, synthetic_sessions};
use recell_gaze::{BlinkConfig, BlinkSource, FilterSpec, GazeFollower};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let chain = recell_kin::ur5().with_tool(recell_kin::catalog::rg2_tool());
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut wanted: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    if wanted.is_empty() {
        wanted = vec![0, 2];
    }
    let seeds = match args.iter().find_map(|a| a.strip_prefix("seeds=")) {
        Some(range) => {
            let (a, b) = range.split_once("..").ok_or("seeds=A..B")?;
            a.parse::<u64>()?..b.parse::<u64>()?
        }
        None => 101..133,
    };
    let thresholds: Vec<f64> = match args.iter().find_map(|a| a.strip_prefix("k=")) {
        Some(list) => list.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => vec![2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0],
    };
    let locals: Vec<usize> = match args.iter().find_map(|a| a.strip_prefix("l=")) {
        Some(list) => list.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => vec![2, 4, 8],
    };
    let follows: Vec<f64> = match args.iter().find_map(|a| a.strip_prefix("w=")) {
        Some(list) => list.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => vec![0.85, 0.9, 1.0],
    };
    let au45: f64 = match args.iter().find_map(|a| a.strip_prefix("au45=")) {
        Some(v) => v.parse()?,
        None => BlinkConfig::default().au45_intensity_min,
    };
    let gates: Vec<BlinkSource> = match args.iter().find_map(|a| a.strip_prefix("blinks=")) {
        Some(list) => list
            .split(',')
            .map(|g| match g {
                "auto" => Ok(BlinkSource::Auto),
                "au45" => Ok(BlinkSource::ActionUnit),
                "gaze" => Ok(BlinkSource::Gaze),
                "off" => Ok(BlinkSource::Off),
                other => Err(format!("unknown blink gate {other}")),
            })
            .collect::<Result<_, _>>()?,
        None => vec![BlinkSource::Auto, BlinkSource::ActionUnit],
    };
    for (index, case) in comparison_cases().iter().enumerate() {
        if !wanted.contains(&index) {
            continue;
        }
        let sessions = synthetic_sessions(&case.synth, seeds.clone())?;
        let follower = GazeFollower::new(chain.clone(), case.run.follower)?;
        let score = |filter: FilterSpec, source: BlinkSource| -> Result<(f64, f64), Box<dyn std::error::Error>> {
            let blinks = BlinkConfig { source, au45_intensity_min: au45, ..case.run.blinks };
            let run = RunConfig { filter, blinks, ..case.run };
            let (mut lag, mut jitter) = (0.0, 0.0);
            for (script, samples) in &sessions {
                let q = filter_quality(samples, script, &run, &follower)?;
                lag += q.lag_s.unwrap_or(f64::NAN) / sessions.len() as f64;
                jitter += q.jitter_rest_m.unwrap_or(f64::NAN) / sessions.len() as f64;
            }
            Ok((lag, jitter))
        };
        // The reference: mean:5 behind the default gate, as in the table.
        let (m5_lag, m5_jitter) = {
            let run = RunConfig { filter: FilterSpec::Mean { window: 5 }, ..case.run };
            let (mut lag, mut jitter) = (0.0, 0.0);
            for (script, samples) in &sessions {
                let q = filter_quality(samples, script, &run, &follower)?;
                lag += q.lag_s.unwrap_or(f64::NAN) / sessions.len() as f64;
                jitter += q.jitter_rest_m.unwrap_or(f64::NAN) / sessions.len() as f64;
            }
            (lag, jitter)
        };
        println!(
            "case {index}: {} (seeds {seeds:?}): mean:5 lag {m5_lag:.3} s, jitter {:.1} mm",
            case.name,
            m5_jitter * 1e3
        );
        for &source in &gates {
            let (raw_lag, raw_jitter) = score(FilterSpec::None, source)?;
            println!("  blinks {source:?}: none lag ×{:.2}, jitter ×{:.2}", raw_lag / m5_lag, raw_jitter / m5_jitter);
            for (follow_fraction, local_samples) in follows.iter().flat_map(|&w| locals.iter().map(move |&l| (w, l))) {
                for &threshold_sigma in &thresholds {
                    let filter = FilterSpec::SaccadeReset { threshold_sigma, local_samples, follow_fraction };
                    let (lag, jitter) = score(filter, source)?;
                    println!(
                        "  blinks {source:?}: {:<24} lag {lag:.3} s (×{:.2})  jitter {:.1} mm (×{:.2})",
                        filter.to_string(),
                        lag / m5_lag,
                        jitter * 1e3,
                        jitter / m5_jitter
                    );
                }
            }
        }
    }
    Ok(())
}
