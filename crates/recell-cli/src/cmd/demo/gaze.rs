//! Demo leg: the gaze-following UR5 of section 4.3 on synthetic OpenFace
//! sessions. Reproduces the dissertation's filter finding (a longer moving
//! mean is smoother but lags more) and compares the One Euro filter (the
//! case's tuned settings, with the paper's 1 Hz derivative cutoff and with
//! all three parameters), at the dissertation loop's 2–3 Hz and at
//! OpenFace's 20–30 Hz, with OpenFace-like noise and with a steadier tracker.

use std::path::Path;

use recell_gaze::FilterSpec;
use recell_gaze::eval::{
    COMPARISON_SEEDS, ComparisonRow, RunConfig, compare, comparison_cases, comparison_filters_for, evaluate, run_replay,
};
use recell_gaze::synth::{SynthConfig, write_session};
use recell_gaze::{GazeFollower, ReaderConfig, read_all};
use recell_io::plot::{ChartSpec, Series, line_chart};
use serde_json::{Value, json};

use super::Leg;
use crate::cmd::gaze::{ur5_rg2, write_plots};
use crate::output::Output;

fn row_json(r: &ComparisonRow) -> Value {
    serde_json::to_value(r).unwrap_or(Value::Null)
}

pub fn run(dir: &Path, out: &Output) -> anyhow::Result<Leg> {
    out.status("demo: gaze-following UR5 on synthetic OpenFace sessions");
    let chain = ur5_rg2();
    let mut summary = String::from(
        "Gaze following (UR5 + RG2, 125 Hz; lags by cross-correlation with the true gaze, means over 8 sessions):\n",
    );
    summary += &format!(
        "  {:<48} {:<24} {:>8} {:>9} {:>9} {:>11} {:>9}\n",
        "case", "filter", "lag [s]", "× mean:5", "TCP [s]", "jitter [mm]", "reached"
    );
    let mut cases_json = Vec::new();
    let mut charts = Vec::new();
    for (i, case) in comparison_cases().iter().enumerate() {
        let rows = compare(&chain, &case.synth, &case.run, &comparison_filters_for(case.name), COMPARISON_SEEDS)?;
        let mean5_lag = rows.iter().find(|r| r.filter == "mean:5").map_or(f64::NAN, |r| r.lag_s);
        for r in &rows {
            summary += &format!(
                "  {:<48} {:<24} {:>8.3} {:>9.2} {:>9.3} {:>11.1} {:>5}/{}\n",
                case.name,
                r.filter,
                r.lag_s,
                r.lag_s / mean5_lag,
                r.tcp_lag_s,
                r.jitter_rest_m * 1e3,
                r.fixations_reached,
                r.fixations
            );
        }
        charts.push((case.name, rows.clone()));
        cases_json.push(json!({"case": case.name, "rows": rows.iter().map(row_json).collect::<Vec<_>>()}));
        if i % 2 == 1 {
            // One chart per rate: lag against jitter, both noise models.
            let (a, b) = (&charts[i - 1], &charts[i]);
            let mut series = Vec::new();
            for (name, rows) in [a, b] {
                let means: Vec<(f64, f64)> = rows
                    .iter()
                    .filter(|r| r.filter == "none" || r.filter.starts_with("mean"))
                    .map(|r| (r.lag_s, r.jitter_rest_m * 1e3))
                    .collect();
                let euro: Vec<(f64, f64)> = rows
                    .iter()
                    .filter(|r| r.filter.starts_with("one-euro"))
                    .map(|r| (r.lag_s, r.jitter_rest_m * 1e3))
                    .collect();
                let saccade: Vec<(f64, f64)> = rows
                    .iter()
                    .filter(|r| r.filter.starts_with("saccade-reset"))
                    .map(|r| (r.lag_s, r.jitter_rest_m * 1e3))
                    .collect();
                let noise = name.split(", ").nth(1).unwrap_or(name);
                // The target: a third of the 5-sample mean's lag, at most its jitter.
                let target: Vec<(f64, f64)> = rows
                    .iter()
                    .filter(|r| r.filter == "mean:5")
                    .flat_map(|r| {
                        let (lag, jitter) = (r.lag_s / 3.0, r.jitter_rest_m * 1e3);
                        [(0.0, jitter), (lag, jitter), (lag, 0.0)]
                    })
                    .collect();
                series.push(Series::line(format!("raw, mean 5, mean 10 ({noise})"), means));
                series.push(Series::scatter(format!("One Euro ({noise})"), euro));
                series.push(Series::scatter(format!("saccade-reset ({noise})"), saccade));
                series.push(Series::line(format!("goal: ≤ mean 5 jitter, ≤ ⅓ its lag ({noise})"), target));
            }
            let rate = if i == 1 { "dissertation" } else { "openface" };
            let svg = dir.join(format!("gaze_filters_{rate}.svg"));
            let title = format!("Lag vs jitter of the gaze filters ({})", a.0.split(", ").next().unwrap_or(""));
            line_chart(&svg, &ChartSpec::new(&title, "lag behind the true gaze [s]", "jitter at rest [mm]"), &series)?;
            summary += &format!("  wrote {}\n", svg.display());
        }
    }
    // Figs. 4.14–4.15: one session of the dissertation loop with the 5-sample mean.
    let synth = SynthConfig { seed: 1, ..SynthConfig::dissertation_loop() };
    let mut csv = Vec::new();
    let (script, _) = write_session(&synth, &mut csv)?;
    let read = read_all(&csv[..], "demo session", &ReaderConfig::default())?;
    let filter: FilterSpec = "mean:5".parse()?;
    let config = RunConfig { filter, stale_after_s: 2.0, reset_gap_s: 2.0, ..RunConfig::default() };
    let trace = run_replay(chain.clone(), &read.samples, config)?;
    let metrics = evaluate(&trace, Some(&script), &GazeFollower::new(chain, config.follower)?);
    let plots = write_plots(dir, &trace, Some(&script), &filter)?;
    summary += &format!(
        "  one session with mean:5: returns home {}, largest TCP speed {:.3} m/s; plots {}\n",
        metrics.returns_home,
        metrics.max_tcp_speed_m_s,
        plots.join(", ")
    );
    Ok(Leg {
        name: "gaze",
        json: json!({"seeds": COMPARISON_SEEDS.end - COMPARISON_SEEDS.start, "cases": cases_json, "session": {"filter": "mean:5", "metrics": metrics, "plots": plots}}),
        summary,
    })
}
