//! Isoline (contour) charts of a scalar field on a regular grid, with line
//! and marker series drawn over them: potential fields with a base's path,
//! obstacles, attractors and the goal.
//!
//! Isolines come from marching squares: for every grid cell and level, the
//! level's crossings of the cell's edges (linearly interpolated) are joined
//! into one or two segments; the saddle case is split by the cell's mean.

use std::path::Path;

use plotters::prelude::*;

use crate::plot::{ChartSpec, PALETTE, PlotError, Series, padded, plottable, plottable_point, title_with_dropped};

/// Samples of a scalar field on a regular grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Range of x, (min, max).
    pub x: (f64, f64),
    /// Range of y, (min, max).
    pub y: (f64, f64),
    /// Number of samples along x (≥ 2).
    pub nx: usize,
    /// Number of samples along y (≥ 2).
    pub ny: usize,
    /// Values, row by row: `values[j * nx + i]` at `(x_i, y_j)`.
    pub values: Vec<f64>,
}

impl Grid {
    /// Samples `f` on an `nx` × `ny` grid over the ranges.
    pub fn sample(x: (f64, f64), y: (f64, f64), nx: usize, ny: usize, f: impl Fn(f64, f64) -> f64) -> Self {
        let (nx, ny) = (nx.max(2), ny.max(2));
        let mut values = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                values.push(f(Self::at(x, nx, i), Self::at(y, ny, j)));
            }
        }
        Self { x, y, nx, ny, values }
    }

    fn at(r: (f64, f64), n: usize, i: usize) -> f64 {
        r.0 + (r.1 - r.0) * i as f64 / (n - 1) as f64
    }

    /// `count` levels evenly spaced between the 2 % and 98 % quantiles of the
    /// finite values (robust to the steep peaks of repulsors).
    pub fn levels(&self, count: usize) -> Vec<f64> {
        let mut v: Vec<f64> = self.values.iter().copied().filter(|v| v.is_finite()).collect();
        if v.is_empty() || count == 0 {
            return Vec::new();
        }
        v.sort_by(f64::total_cmp);
        let lo = v[(v.len() as f64 * 0.02) as usize];
        let hi = v[((v.len() as f64 * 0.98) as usize).min(v.len() - 1)];
        (0..count).map(|k| lo + (hi - lo) * (k as f64 + 0.5) / count as f64).collect()
    }

    /// The isoline segments of `level`.
    pub fn isolines(&self, level: f64) -> Vec<[(f64, f64); 2]> {
        let mut out = Vec::new();
        let v = |i: usize, j: usize| self.values[j * self.nx + i];
        for j in 0..self.ny - 1 {
            for i in 0..self.nx - 1 {
                let (x0, x1) = (Self::at(self.x, self.nx, i), Self::at(self.x, self.nx, i + 1));
                let (y0, y1) = (Self::at(self.y, self.ny, j), Self::at(self.y, self.ny, j + 1));
                // Corners counter-clockwise from (x0, y0).
                let c = [(x0, y0, v(i, j)), (x1, y0, v(i + 1, j)), (x1, y1, v(i + 1, j + 1)), (x0, y1, v(i, j + 1))];
                if c.iter().any(|p| !p.2.is_finite()) {
                    continue;
                }
                let mut cross = Vec::with_capacity(4);
                for e in 0..4 {
                    let (a, b) = (c[e], c[(e + 1) % 4]);
                    if (a.2 >= level) != (b.2 >= level) {
                        let t = (level - a.2) / (b.2 - a.2);
                        cross.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
                    }
                }
                match cross.len() {
                    2 => out.push([cross[0], cross[1]]),
                    4 => {
                        let mean = c.iter().map(|p| p.2).sum::<f64>() / 4.0;
                        if (mean >= level) == (c[0].2 >= level) {
                            out.push([cross[0], cross[3]]);
                            out.push([cross[1], cross[2]]);
                        } else {
                            out.push([cross[0], cross[1]]);
                            out.push([cross[2], cross[3]]);
                        }
                    }
                    _ => {}
                }
            }
        }
        out
    }
}

/// Points of a circle, for drawing discs as line series.
pub fn circle(center: (f64, f64), radius: f64, points: usize) -> Vec<(f64, f64)> {
    (0..=points.max(3))
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / points.max(3) as f64;
            (center.0 + radius * a.cos(), center.1 + radius * a.sin())
        })
        .collect()
}

/// Draws the isolines of `grid` at `levels` (light blue, darker for higher
/// levels) under `series`, on equal axes over the grid's ranges.
pub fn contour_chart(
    path: &Path,
    spec: &ChartSpec,
    grid: &Grid,
    levels: &[f64],
    series: &[Series],
) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError { path: path.display().to_string(), message: e.to_string() };
    // A grid plotters cannot lay out is not drawn; the title says so.
    let grid_ok = [grid.x.0, grid.x.1, grid.y.0, grid.y.1].into_iter().all(plottable)
        && grid.x.1 > grid.x.0
        && grid.y.1 > grid.y.0;
    let dropped = series.iter().flat_map(|s| &s.points).filter(|p| !plottable_point(p)).count();
    let mut title = title_with_dropped(spec.title, dropped);
    let (mut x0, mut x1, mut y0, mut y1) = if grid_ok {
        (grid.x.0, grid.x.1, grid.y.0, grid.y.1)
    } else {
        title += " (field grid out of range: isolines left out)";
        let pts = || series.iter().flat_map(|s| &s.points).filter(|p| plottable_point(p));
        let (xa, xb) = pts().fold((f64::INFINITY, f64::NEG_INFINITY), |r, p| (r.0.min(p.0), r.1.max(p.0)));
        let (ya, yb) = pts().fold((f64::INFINITY, f64::NEG_INFINITY), |r, p| (r.0.min(p.1), r.1.max(p.1)));
        let ((xa, xb), (ya, yb)) = (padded(xa, xb), padded(ya, yb));
        (xa, xb, ya, yb)
    };
    // Equal scales: widen the narrower range.
    let (w, h) = (spec.size.0 as f64 - 120.0, spec.size.1 as f64 - 110.0);
    let scale = ((x1 - x0) / w).max((y1 - y0) / h);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (x0, x1) = (cx - scale * w / 2.0, cx + scale * w / 2.0);
    (y0, y1) = (cy - scale * h / 2.0, cy + scale * h / 2.0);
    let root = SVGBackend::new(path, spec.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(spec.x_label)
        .y_desc(spec.y_label)
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(|e| err(&e))?;
    let n = levels.len().max(1) as f64;
    let levels = if grid_ok { levels } else { &[] };
    for (k, level) in levels.iter().enumerate() {
        let shade = 230 - (150.0 * k as f64 / n) as u8;
        let color = RGBColor(shade, shade, 255);
        chart
            .draw_series(
                grid.isolines(*level)
                    .into_iter()
                    .filter(|s| plottable_point(&s[0]) && plottable_point(&s[1]))
                    .map(|s| PathElement::new(vec![s[0], s[1]], color.stroke_width(1))),
            )
            .map_err(|e| err(&e))?;
    }
    for (i, s) in series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(plottable_point).collect();
        let anno = if s.markers {
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled()))).map_err(|e| err(&e))?
        } else {
            chart.draw_series(LineSeries::new(pts, color.stroke_width(2))).map_err(|e| err(&e))?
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
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isolines_of_a_paraboloid_are_circles() {
        let g = Grid::sample((-1.0, 1.0), (-1.0, 1.0), 81, 81, |x, y| x * x + y * y);
        let segs = g.isolines(0.25);
        assert!(segs.len() > 20);
        for s in &segs {
            for p in s {
                let r = (p.0 * p.0 + p.1 * p.1).sqrt();
                assert!((r - 0.5).abs() < 0.01, "r = {r}");
            }
        }
        assert!(g.isolines(5.0).is_empty());
        let levels = g.levels(5);
        assert_eq!(levels.len(), 5);
        assert!(levels.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn extreme_values_are_left_out_and_the_title_says_so() {
        // Regression: a scenario start of [-1e308, 0.05] reached a plotters assertion.
        let dir = std::env::temp_dir().join(format!("recell-contour-x-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.svg");
        let g = Grid::sample((-1e308, 2.0), (-1.0, 1.0), 10, 10, |x, y| x * x + y * y);
        let s = vec![Series::line("path", vec![(-1e308, 0.05), (0.0, 0.0), (2.0, f64::NAN), (1.0, 0.5)])];
        contour_chart(&path, &ChartSpec::new("Field", "x [m]", "y [m]"), &g, &g.levels(8), &s).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("2 values not finite or beyond ±1e12 left out"), "{svg}");
        assert!(svg.contains("isolines left out"));
        let g = Grid::sample((0.0, 2.0), (-1.0, 1.0), 10, 10, |x, y| x * x + y * y);
        contour_chart(&path, &ChartSpec::new("Field", "x [m]", "y [m]"), &g, &g.levels(8), &s).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("2 values") && !svg.contains("isolines left out"));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn writes_a_contour_svg() {
        let dir = std::env::temp_dir().join(format!("recell-contour-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.svg");
        let g = Grid::sample((0.0, 2.0), (-1.0, 1.0), 40, 30, |x, y| (x - 1.0).powi(2) + y * y);
        let s =
            vec![Series::line("path", vec![(0.0, 0.0), (2.0, 0.0)]), Series::line("disc", circle((1.0, 0.0), 0.2, 32))];
        contour_chart(&path, &ChartSpec::new("Field", "x [m]", "y [m]"), &g, &g.levels(8), &s).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("Field") && svg.contains("path") && svg.contains("<polyline"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
