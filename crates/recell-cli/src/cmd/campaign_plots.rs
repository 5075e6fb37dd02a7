//! The plots of a campaign: the distribution of the smallest separation per
//! run as a histogram and as an empirical CDF.

use std::path::Path;

use anyhow::Context;
use recell_campaign::stats::ecdf;
use recell_io::plot::{ChartSpec, Series, histogram, line_chart};

/// Writes `NAME_separation_hist.svg` and `NAME_separation_cdf.svg` in `dir`.
pub fn separation(dir: &Path, name: &str, separations_m: &[f64]) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let finite: Vec<f64> = separations_m.iter().copied().filter(|v| v.is_finite()).collect();
    let hist = dir.join(format!("{name}_separation_hist.svg"));
    let title = format!("{name}: smallest separation per run ({} runs)", finite.len());
    histogram(&hist, &ChartSpec::new(&title, "min separation [m] (<= 0: contact)", "runs"), &finite, 30)
        .with_context(|| format!("writing {}", hist.display()))?;
    let cdf = dir.join(format!("{name}_separation_cdf.svg"));
    // A staircase: each value's step drawn as a vertical and a horizontal segment.
    let mut points = Vec::new();
    let mut last = 0.0;
    for (x, f) in ecdf(&finite) {
        points.push((x, last));
        points.push((x, f));
        last = f;
    }
    let title = format!("{name}: empirical CDF of the smallest separation");
    line_chart(
        &cdf,
        &ChartSpec::new(&title, "min separation [m]", "fraction of runs <= x"),
        &[Series::line("runs", points)],
    )
    .with_context(|| format!("writing {}", cdf.display()))?;
    Ok(vec![hist.display().to_string(), cdf.display().to_string()])
}
