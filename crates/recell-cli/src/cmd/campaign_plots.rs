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

/// Bins of the chart of the smallest separation by one varied key.
const BY_KEY_BINS: usize = 40;

/// Writes `NAME_separation_by_KEY.svg` in `dir`: the runs' smallest
/// separation against one varied key, as its minimum, 10 % quantile and
/// median over equal bins of the key's range. Shows which parameter the
/// separation depends on, and where in its range the deep cases lie.
pub fn separation_by(
    dir: &Path,
    name: &str,
    key: &str,
    range: [f64; 2],
    points: &[(f64, f64)],
) -> anyhow::Result<String> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join(format!("{name}_separation_by_{key}.svg"));
    let width = (range[1] - range[0]) / BY_KEY_BINS as f64;
    let mut bins: Vec<Vec<f64>> = vec![Vec::new(); BY_KEY_BINS];
    for &(x, sep) in points {
        if x.is_finite() && sep.is_finite() && width > 0.0 {
            let k = (((x - range[0]) / width).max(0.0) as usize).min(BY_KEY_BINS - 1);
            bins[k].push(sep);
        }
    }
    let (mut min, mut p10, mut median) = (Vec::new(), Vec::new(), Vec::new());
    for (k, bin) in bins.iter_mut().enumerate() {
        if bin.is_empty() {
            continue;
        }
        bin.sort_by(f64::total_cmp);
        let x = range[0] + (k as f64 + 0.5) * width;
        let at = |q: f64| bin[((q * (bin.len() - 1) as f64).round() as usize).min(bin.len() - 1)];
        min.push((x, bin[0]));
        p10.push((x, at(0.1)));
        median.push((x, at(0.5)));
    }
    let title = format!("{name}: smallest separation by {key} ({} runs, {BY_KEY_BINS} bins)", points.len());
    line_chart(
        &path,
        &ChartSpec::new(&title, key, "min separation [m] (<= 0: contact)"),
        &[Series::line("minimum", min), Series::line("10 % quantile", p10), Series::line("median", median)],
    )
    .with_context(|| format!("writing {}", path.display()))?;
    Ok(path.display().to_string())
}
