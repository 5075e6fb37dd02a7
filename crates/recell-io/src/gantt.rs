//! Gantt charts (one row per agent, coloured bars by category) and scatter
//! plots with a shaded region and point labels.

use std::path::Path;

use plotters::prelude::*;

use crate::plot::{ChartSpec, PALETTE, PlotError, padded, plottable, plottable_point, title_with_dropped};

/// A range as given when plotters can lay it out, else a padded unit range.
fn padded_if_bad(r: (f64, f64)) -> (f64, f64) {
    if plottable(r.0) && plottable(r.1) && r.1 > r.0 { r } else { padded(r.0, r.1) }
}

fn err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError { path: path.display().to_string(), message: e.to_string() }
}

/// A bar category: legend text and colour.
#[derive(Debug, Clone)]
pub struct GanttCategory {
    /// Legend text.
    pub name: String,
    /// Fill colour (red, green, blue).
    pub color: (u8, u8, u8),
}

/// One bar of a Gantt row.
#[derive(Debug, Clone)]
pub struct GanttBar {
    /// Start, in x units.
    pub start: f64,
    /// End, in x units.
    pub end: f64,
    /// Index into the categories.
    pub category: usize,
    /// Text drawn inside the bar when it fits (empty for none).
    pub label: String,
}

/// One row (an agent).
#[derive(Debug, Clone)]
pub struct GanttRow {
    /// Row name on the y axis.
    pub name: String,
    /// Bars, any order.
    pub bars: Vec<GanttBar>,
}

/// Draws a Gantt chart: rows top to bottom in the given order.
pub fn gantt_chart(
    path: &Path,
    spec: &ChartSpec,
    categories: &[GanttCategory],
    rows: &[GanttRow],
) -> Result<(), PlotError> {
    let drawable = |b: &GanttBar| plottable(b.start) && plottable(b.end) && b.end > b.start;
    let x_max = rows.iter().flat_map(|r| &r.bars).filter(|b| drawable(b)).map(|b| b.end).fold(0.0, f64::max);
    let dropped = rows.iter().flat_map(|r| &r.bars).filter(|b| !drawable(b) && b.end != b.start).count();
    let title = title_with_dropped(spec.title, dropped);
    let x_max = if x_max > 0.0 { x_max * 1.02 } else { 1.0 };
    let n = rows.len().max(1) as f64;
    let root = SVGBackend::new(path, spec.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let names: Vec<String> = rows.iter().map(|r| r.name.clone()).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption(&title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..x_max, 0.0..n)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc(spec.x_label)
        .y_desc(spec.y_label)
        .y_labels(rows.len().max(1) * 2 + 1)
        .y_label_formatter(&|y| {
            // Row k (from the top) is centred at n - k - 0.5.
            let k = n - y - 0.5;
            if (k - k.round()).abs() < 1e-6 && k >= -0.5 {
                names.get(k.round() as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .disable_y_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| err(path, e))?;
    let px_per_unit = (spec.size.0 as f64 - 140.0) / x_max;
    for (k, row) in rows.iter().enumerate() {
        let (y0, y1) = (n - k as f64 - 0.85, n - k as f64 - 0.15);
        for b in &row.bars {
            if !drawable(b) {
                continue;
            }
            let color =
                categories.get(b.category).map(|c| RGBColor(c.color.0, c.color.1, c.color.2)).unwrap_or(PALETTE[7]);
            chart
                .draw_series(std::iter::once(Rectangle::new([(b.start, y0), (b.end, y1)], color.filled())))
                .map_err(|e| err(path, e))?;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(b.start, y0), (b.end, y1)],
                    BLACK.mix(0.4).stroke_width(1),
                )))
                .map_err(|e| err(path, e))?;
            let width_px = (b.end - b.start) * px_per_unit;
            if !b.label.is_empty() && width_px > 7.0 * b.label.len() as f64 {
                chart
                    .draw_series(std::iter::once(Text::new(
                        b.label.clone(),
                        (b.start + 2.0 / px_per_unit, 0.5 * (y0 + y1) + 0.1),
                        ("sans-serif", 11).into_font().color(&BLACK),
                    )))
                    .map_err(|e| err(path, e))?;
            }
        }
    }
    for c in categories {
        let color = RGBColor(c.color.0, c.color.1, c.color.2);
        chart
            .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
            .map_err(|e| err(path, e))?
            .label(c.name.clone())
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + Rectangle::new([(0, -5), (16, 5)], color.filled())
                    + Rectangle::new([(0, -5), (16, 5)], BLACK.mix(0.4).stroke_width(1))
            });
    }
    if !categories.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(path, e))?;
    }
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

/// A labelled point of a scatter plot.
#[derive(Debug, Clone)]
pub struct LabelledPoint {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// Text next to the point.
    pub label: String,
}

/// A shaded axis-aligned region of a scatter plot.
#[derive(Debug, Clone)]
pub struct Region {
    /// x range.
    pub x: (f64, f64),
    /// y range.
    pub y: (f64, f64),
    /// Legend text.
    pub name: String,
}

/// Scatter plot of labelled points over a shaded region, on fixed axis ranges.
pub fn region_scatter(
    path: &Path,
    spec: &ChartSpec,
    x_range: (f64, f64),
    y_range: (f64, f64),
    region: &Region,
    points: &[LabelledPoint],
) -> Result<(), PlotError> {
    let x_range = padded_if_bad(x_range);
    let y_range = padded_if_bad(y_range);
    // The region is clipped to the axes; one that is not a plottable range is not drawn.
    let region_ok = [region.x.0, region.x.1, region.y.0, region.y.1].into_iter().all(plottable);
    let clip = |v: f64, r: (f64, f64)| v.clamp(r.0, r.1);
    let dropped = points.iter().filter(|p| !plottable_point(&(p.x, p.y))).count();
    let mut title = title_with_dropped(spec.title, dropped);
    if !region_ok {
        title += " (region out of range: left out)";
    }
    let root = SVGBackend::new(path, spec.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc(spec.x_label)
        .y_desc(spec.y_label)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| err(path, e))?;
    let green = PALETTE[2];
    let corners = [
        (clip(region.x.0, x_range), clip(region.y.0, y_range)),
        (clip(region.x.1, x_range), clip(region.y.1, y_range)),
    ];
    chart
        .draw_series(region_ok.then(|| Rectangle::new(corners, green.mix(0.2).filled())))
        .map_err(|e| err(path, e))?
        .label(region.name.clone())
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 16, y + 5)], green.mix(0.4).filled()));
    let blue = PALETTE[0];
    chart
        .draw_series(
            points.iter().filter(|p| plottable_point(&(p.x, p.y))).map(|p| Circle::new((p.x, p.y), 4, blue.filled())),
        )
        .map_err(|e| err(path, e))?
        .label("task")
        .legend(move |(x, y)| Circle::new((x + 8, y), 4, blue.filled()));
    chart
        .draw_series(
            points
                .iter()
                .filter(|p| plottable_point(&(p.x, p.y)))
                .map(|p| Text::new(p.label.clone(), (p.x, p.y), ("sans-serif", 10).into_font().color(&BLACK))),
        )
        .map_err(|e| err(path, e))?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gantt_and_region_scatter_write_svg() {
        let dir = std::env::temp_dir().join(format!("recell-gantt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cats = vec![
            GanttCategory { name: "work".into(), color: (213, 94, 0) },
            GanttCategory { name: "stop".into(), color: (255, 255, 255) },
        ];
        let rows = vec![
            GanttRow {
                name: "operator".into(),
                bars: vec![GanttBar { start: 0.0, end: 50.0, category: 0, label: "D1".into() }],
            },
            GanttRow {
                name: "robot".into(),
                bars: vec![GanttBar { start: 10.0, end: 20.0, category: 1, label: String::new() }],
            },
        ];
        let path = dir.join("gantt.svg");
        gantt_chart(&path, &ChartSpec::new("Gantt", "t [s]", ""), &cats, &rows).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("operator") && svg.contains("robot") && svg.contains("D1") && svg.contains("stop"));
        let path = dir.join("scatter.svg");
        let region = Region { x: (0.0, 100.0), y: (0.0, 100.0), name: "automate".into() };
        let pts = vec![LabelledPoint { x: 90.0, y: 40.0, label: "D1".into() }];
        region_scatter(&path, &ChartSpec::new("NA-TAA", "TAA", "NA"), (-100.0, 100.0), (-100.0, 100.0), &region, &pts)
            .unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("automate") && svg.contains("D1"));
        std::fs::remove_dir_all(&dir).ok();
    }

    const EXTREMES: [f64; 5] = [1e308, -1e308, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];

    #[test]
    fn gantt_bars_with_extreme_times_are_left_out_and_counted() {
        let dir = std::env::temp_dir().join(format!("recell-gantt-x-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("gantt.svg");
        let cats = vec![GanttCategory { name: "work".into(), color: (213, 94, 0) }];
        let bar = |start, end, label: &str| GanttBar { start, end, category: 0, label: label.into() };
        let mut bars = vec![bar(0.0, 40.0, "D1")];
        bars.extend(EXTREMES.iter().map(|&v| bar(0.0, v, "end")));
        bars.extend(EXTREMES.iter().map(|&v| bar(v, 10.0, "start")));
        let rows = vec![GanttRow { name: "robot".into(), bars }];
        gantt_chart(&path, &ChartSpec::new("Gantt", "t [s]", ""), &cats, &rows).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        // 1e308 as a start is after the end: refused like the others.
        assert!(svg.contains("Gantt (10 values not finite or beyond ±1e12 left out)"), "{svg}");
        assert!(svg.contains("D1") && !svg.contains("\nend\n") && !svg.contains("\nstart\n"));
        // Only extreme bars: an empty chart with the note, not an error.
        let rows = vec![GanttRow { name: "robot".into(), bars: vec![bar(f64::NAN, 1e308, "x")] }];
        gantt_chart(&path, &ChartSpec::new("Gantt", "t [s]", ""), &cats, &rows).unwrap();
        assert!(std::fs::read_to_string(&path).unwrap().contains("(1 value not finite"));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn scatter_points_ranges_and_regions_with_extreme_values_are_left_out() {
        let dir = std::env::temp_dir().join(format!("recell-scatter-x-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("scatter.svg");
        let mut pts = vec![LabelledPoint { x: 90.0, y: 40.0, label: "D1".into() }];
        for &v in &EXTREMES {
            pts.push(LabelledPoint { x: v, y: 0.0, label: "bad".into() });
            pts.push(LabelledPoint { x: 0.0, y: v, label: "bad".into() });
        }
        let region = Region { x: (0.0, 1e308), y: (f64::NEG_INFINITY, 100.0), name: "automate".into() };
        for (xr, yr) in [((-100.0, 100.0), (-100.0, 100.0)), ((-1e308, 1e308), (f64::NAN, f64::INFINITY))] {
            region_scatter(&path, &ChartSpec::new("NA-TAA", "TAA", "NA"), xr, yr, &region, &pts).unwrap();
            let svg = std::fs::read_to_string(&path).unwrap();
            assert!(
                svg.contains("NA-TAA (10 values not finite or beyond ±1e12 left out) (region out of range: left out)")
            );
            assert!(!svg.contains("\nbad\n"), "{svg}");
        }
        region_scatter(&path, &ChartSpec::new("NA-TAA", "TAA", "NA"), (-100.0, 100.0), (-100.0, 100.0), &region, &pts)
            .unwrap();
        assert!(std::fs::read_to_string(&path).unwrap().contains("\nD1\n"));
        // A region past the axes is clipped to them, not left out.
        let region = Region { x: (0.0, 1e9), y: (0.0, 1e9), name: "automate".into() };
        region_scatter(&path, &ChartSpec::new("NA-TAA", "TAA", "NA"), (-100.0, 100.0), (-100.0, 100.0), &region, &pts)
            .unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(!svg.contains("region out of range") && svg.contains("automate"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
