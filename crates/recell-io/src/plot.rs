//! SVG charts with plotters: line charts of several series, scatter plots
//! and histograms, with titles, axis labels and legends.

use std::path::Path;

use plotters::prelude::*;
use thiserror::Error;

/// A plot could not be drawn or written.
#[derive(Debug, Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    /// File being written.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

fn err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError { path: path.display().to_string(), message: e.to_string() }
}

/// The colours of successive series (colour-blind friendly, Okabe–Ito).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(240, 228, 66),
    RGBColor(0, 0, 0),
];

/// One named series of (x, y) points.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Points in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Draw markers instead of a line.
    pub markers: bool,
}

impl Series {
    /// A line series.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self { name: name.into(), points, markers: false }
    }

    /// A scatter series.
    pub fn scatter(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self { name: name.into(), points, markers: true }
    }
}

/// Axis labels and options of a chart.
#[derive(Debug, Clone)]
pub struct ChartSpec<'a> {
    /// Title above the chart.
    pub title: &'a str,
    /// Label of the x axis (with unit).
    pub x_label: &'a str,
    /// Label of the y axis (with unit).
    pub y_label: &'a str,
    /// Same scale on both axes (for paths in a plane).
    pub equal_axes: bool,
    /// Size in pixels.
    pub size: (u32, u32),
}

impl<'a> ChartSpec<'a> {
    /// A 900×600 chart with independent axes.
    pub fn new(title: &'a str, x_label: &'a str, y_label: &'a str) -> Self {
        Self { title, x_label, y_label, equal_axes: false, size: (900, 600) }
    }

    /// The same chart with equal axis scales.
    pub fn equal(mut self) -> Self {
        self.equal_axes = true;
        self
    }
}

/// Bounds of all finite points, padded by 5 %; a unit box when empty.
/// The largest magnitude a plotted value may have. Values beyond it, or not
/// finite, are left out of a chart (plotters cannot lay out such ranges), and
/// the chart's title says how many were left out.
pub const PLOT_LIMIT: f64 = 1e12;

/// Whether a value can be plotted.
pub fn plottable(v: f64) -> bool {
    v.is_finite() && v.abs() <= PLOT_LIMIT
}

/// Whether a point can be plotted.
pub fn plottable_point(p: &(f64, f64)) -> bool {
    plottable(p.0) && plottable(p.1)
}

/// The title, with a note when values were left out.
pub fn title_with_dropped(title: &str, dropped: usize) -> String {
    match dropped {
        0 => title.to_string(),
        1 => format!("{title} (1 value not finite or beyond ±1e12 left out)"),
        n => format!("{title} ({n} values not finite or beyond ±1e12 left out)"),
    }
}

/// A range with 5 % padding, never empty even around large values.
pub fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(plottable(lo) && plottable(hi)) || lo > hi {
        return (0.0, 1.0);
    }
    let span = (hi - lo).max(1e-9 * lo.abs().max(hi.abs()).max(1.0));
    (lo - 0.05 * span, hi + 0.05 * span)
}

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
    let mut yr = (f64::INFINITY, f64::NEG_INFINITY);
    for p in series.iter().flat_map(|s| s.points.iter()).filter(|p| plottable_point(p)) {
        xr = (xr.0.min(p.0), xr.1.max(p.0));
        yr = (yr.0.min(p.1), yr.1.max(p.1));
    }
    (padded(xr.0, xr.1), padded(yr.0, yr.1))
}

/// Draws the series into an SVG file.
pub fn line_chart(path: &Path, spec: &ChartSpec, series: &[Series]) -> Result<(), PlotError> {
    let ((mut x0, mut x1), (mut y0, mut y1)) = bounds(series);
    let dropped = series.iter().flat_map(|s| &s.points).filter(|p| !plottable_point(p)).count();
    let title = title_with_dropped(spec.title, dropped);
    if spec.equal_axes {
        // Widen the narrower range so one metre is the same length on both axes.
        let (w, h) = (spec.size.0 as f64 - 120.0, spec.size.1 as f64 - 110.0);
        let scale = ((x1 - x0) / w).max((y1 - y0) / h);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        (x0, x1) = (cx - scale * w / 2.0, cx + scale * w / 2.0);
        (y0, y1) = (cy - scale * h / 2.0, cy + scale * h / 2.0);
    }
    let root = SVGBackend::new(path, spec.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc(spec.x_label)
        .y_desc(spec.y_label)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| err(path, e))?;
    for (i, s) in series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(plottable_point).collect();
        let anno = if s.markers {
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled()))).map_err(|e| err(path, e))?
        } else {
            chart.draw_series(LineSeries::new(pts, color.stroke_width(2))).map_err(|e| err(path, e))?
        };
        if !s.name.is_empty() {
            anno.label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3)));
        }
    }
    if series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(path, e))?;
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// A histogram of `values` in `bins` equal bins between their minimum and
/// maximum, drawn as bars.
pub fn histogram(path: &Path, spec: &ChartSpec, values: &[f64], bins: usize) -> Result<(), PlotError> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| plottable(*v)).collect();
    let title = title_with_dropped(spec.title, values.len() - finite.len());
    let bins = bins.max(1);
    let (lo, hi) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let (lo, hi) =
        if lo.is_finite() { (lo, if hi > lo { hi } else { lo + 1.0_f64.max(1e-9 * lo.abs()) }) } else { (0.0, 1.0) };
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for v in &finite {
        let k = (((v - lo) / width) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.1;
    let root = SVGBackend::new(path, spec.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(lo..hi, 0.0..top)
        .map_err(|e| err(path, e))?;
    chart.configure_mesh().x_desc(spec.x_label).y_desc(spec.y_label).draw().map_err(|e| err(path, e))?;
    chart
        .draw_series(counts.iter().enumerate().map(|(k, &c)| {
            let x0 = lo + k as f64 * width;
            Rectangle::new([(x0, 0.0), (x0 + width, c as f64)], PALETTE[0].mix(0.8).filled())
        }))
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extreme_values_never_reach_plotters_and_are_counted_in_the_title() {
        let dir = std::env::temp_dir().join(format!("recell-plot-x-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.svg");
        for pts in [
            vec![(-1e308, 0.05), (0.0, 1.0), (1.0, 2.0)],
            vec![(1e12, 1e12), (1e12, 1e12), (f64::INFINITY, 0.0), (1.0, -1e300)],
            vec![(f64::NAN, f64::NAN)],
            vec![(5e11, 1.0), (5e11 + 1e-4, 1.0)],
        ] {
            let dropped = pts.iter().filter(|p| !plottable_point(p)).count();
            line_chart(&path, &ChartSpec::new("T", "x", "y").equal(), &[Series::line("s", pts.clone())]).unwrap();
            let svg = std::fs::read_to_string(&path).unwrap();
            assert_eq!(svg.contains("left out"), dropped > 0, "{pts:?}");
            histogram(&path, &ChartSpec::new("H", "x", "n"), &pts.iter().map(|p| p.0).collect::<Vec<_>>(), 5).unwrap();
        }
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("H"));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn histograms_of_extreme_values_leave_them_out_and_say_so() {
        let dir = std::env::temp_dir().join(format!("recell-hist-x-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("h.svg");
        let extremes = [1e308, -1e308, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        let mut values = vec![1.0, 2.0, 2.5, 3.0];
        values.extend(extremes);
        histogram(&path, &ChartSpec::new("Errors", "e", "n"), &values, 3).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("Errors (5 values not finite or beyond ±1e12 left out)"), "{svg}");
        // The x axis spans the kept values only, 1 … 3 (the counts reach 2.2), not ±1e308.
        assert!(svg.contains("\n3.0\n"), "{svg}");
        assert!(!svg.contains("e308"), "{svg}");
        histogram(&path, &ChartSpec::new("Errors", "e", "n"), &extremes, 3).unwrap();
        assert!(std::fs::read_to_string(&path).unwrap().contains("Errors (5 values"));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn writes_svg_with_labels() {
        let dir = std::env::temp_dir().join(format!("recell-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("lines.svg");
        let s = vec![
            Series::line("sine", (0..50).map(|i| (i as f64 * 0.1, (i as f64 * 0.1).sin())).collect()),
            Series::scatter("dots", vec![(0.0, 0.0), (1.0, 0.5), (f64::NAN, 1.0)]),
        ];
        line_chart(&path, &ChartSpec::new("Test chart", "t [s]", "y [m]").equal(), &s).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(svg.contains("Test chart"));
        assert!(svg.contains("sine"));
        let hpath = dir.join("hist.svg");
        histogram(&hpath, &ChartSpec::new("H", "x", "count"), &[1.0, 2.0, 2.5, 3.0], 3).unwrap();
        assert!(std::fs::read_to_string(&hpath).unwrap().contains("<rect"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
