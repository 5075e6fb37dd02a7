//! Sub-pixel corner refinement by edge-line fitting.
//!
//! Each side of the quadrilateral is sampled away from its corners. Along the
//! side's normal the intensity profile is searched for the crossing of the
//! level half-way between the dark border and the white margin (the edge of a
//! symmetric blur of a step), with linear interpolation. A total-least-squares
//! line is fitted to the edge points of each side (one pass of outlier
//! rejection), and the corners are the intersections of consecutive lines.
//! Two passes: the second searches along the normals of the first pass's lines.

use crate::GrayImage;

type Pt = [f64; 2];

/// A line through `point` with unit `direction`.
#[derive(Debug, Clone, Copy)]
struct Line {
    point: Pt,
    direction: Pt,
}

fn intersect(a: &Line, b: &Line) -> Option<Pt> {
    let det = a.direction[0] * b.direction[1] - a.direction[1] * b.direction[0];
    if det.abs() < 1e-9 {
        return None;
    }
    let dx = b.point[0] - a.point[0];
    let dy = b.point[1] - a.point[1];
    let t = (dx * b.direction[1] - dy * b.direction[0]) / det;
    Some([a.point[0] + t * a.direction[0], a.point[1] + t * a.direction[1]])
}

/// Total-least-squares line through points.
fn fit_line(points: &[Pt]) -> Option<Line> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let cx = points.iter().map(|p| p[0]).sum::<f64>() / n;
    let cy = points.iter().map(|p| p[1]).sum::<f64>() / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p[0] - cx, p[1] - cy);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // Principal direction of the 2×2 scatter matrix.
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    Some(Line { point: [cx, cy], direction: [angle.cos(), angle.sin()] })
}

fn distance_to(line: &Line, p: &Pt) -> f64 {
    ((p[0] - line.point[0]) * line.direction[1] - (p[1] - line.point[1]) * line.direction[0]).abs()
}

/// Edge point along the normal through `base`, or None without contrast.
/// The plateaus and the half-level crossing are searched within `reach`;
/// with `wide`, the slope's centroid may extend half a reach further (a
/// wide blur).
fn edge_along_normal(
    image: &GrayImage,
    base: Pt,
    outward: Pt,
    reach: f64,
    min_contrast: f64,
    wide: bool,
    profile: &mut Vec<f64>,
) -> Option<Pt> {
    const STEP: f64 = 0.25;
    let half = (reach / STEP).round() as usize;
    let pad = if wide { half / 2 } else { 0 };
    // Samples at s = (i − half − pad)·STEP; within the reach from `first` to `last`.
    let (first, last) = (pad, 2 * half + pad);
    let at = |i: usize| (i as f64 - (half + pad) as f64) * STEP;
    profile.clear();
    for i in 0..=2 * (half + pad) {
        let s = at(i);
        profile.push(image.sample(base[0] + s * outward[0], base[1] + s * outward[1]));
    }
    let inside = 0.5 * (profile[first] + profile[first + 1]);
    let outside = 0.5 * (profile[last] + profile[last - 1]);
    if outside - inside < min_contrast {
        return None;
    }
    let mid = 0.5 * (inside + outside);
    // The crossing nearest to the current estimate (s = 0).
    let mut best: Option<(f64, usize)> = None;
    for k in first..last {
        let (a, b) = (profile[k], profile[k + 1]);
        if (a - mid) * (b - mid) <= 0.0 && a != b {
            let s = at(k) + (mid - a) / (b - a) * STEP;
            if best.is_none_or(|(bs, _)| s.abs() < bs.abs()) {
                best = Some((s, k));
            }
        }
    }
    let (crossing, k) = best?;
    // The centroid of the rising slope around that crossing: for a step
    // blurred by any symmetric kernel (defocus, motion) the slope is the
    // kernel itself, centred on the edge, even where the plateaus the
    // half-level comes from are spoiled by the neighbouring cells. The
    // slope is taken down to a fifth of its height near the crossing, and
    // no further than where it stops rising (the next cell's edge).
    let slope = |i: usize| profile[i + 1] - profile[i];
    let steps = profile.len() - 1;
    let peak = (k.saturating_sub(2)..(k + 3).min(steps)).map(slope).fold(0.0, f64::max);
    let floor = 0.2 * peak;
    let (mut lo, mut hi) = (k, k);
    while lo > 0 && slope(lo - 1) > floor {
        lo -= 1;
    }
    while hi + 1 < steps && slope(hi + 1) > floor {
        hi += 1;
    }
    let (mut weight, mut moment) = (0.0, 0.0);
    for i in lo..=hi {
        let g = (slope(i) - floor).max(0.0);
        weight += g;
        moment += g * (at(i) + 0.5 * STEP);
    }
    let s = if peak > 0.0 && weight > 0.0 && lo > 0 && hi + 1 < steps { moment / weight } else { crossing };
    Some([base[0] + s * outward[0], base[1] + s * outward[1]])
}

/// Reusable buffers for [`refine_corners`].
#[derive(Debug, Default, Clone)]
pub(crate) struct RefineBuffers {
    profile: Vec<f64>,
    points: Vec<Pt>,
    residuals: Vec<f64>,
}

/// The first pass retries a side half a reach and a reach further out only
/// when the reach is below this (pixels): see `refine_corners`.
const RETRY_BELOW_REACH_PX: f64 = 2.0;

/// Largest distance (pixels) of an edge point from its side's final line
/// for the point to count as lying on a straight edge.
const ON_EDGE_PX: f64 = 1.0;

/// Largest mean offset (pixels) of the first or the last third of a side's
/// edge points from the line fitted to all of them, for the side to count
/// as straight; see [`end_bend`].
const MAX_END_BEND_PX: f64 = 0.3;

/// The same bound as a share of a cell, whichever of the two is larger.
const MAX_END_BEND_CELLS: f64 = 0.06;

/// How far the ends of a side bend away from its fitted line: the larger of
/// the mean signed distances of the first and the last third of the edge
/// points (in order along the side). A straight edge's points scatter on
/// both sides of the line at either end (a few hundredths of a pixel on
/// average); where an occluder covers a corner, the points near that corner
/// follow the occluder's outline instead of the marker's edge and all lie
/// to one side, so the side's line, and the corner where it meets the next,
/// are pulled off by pixels.
fn end_bend(points: &[Pt], line: &Line) -> f64 {
    let third = points.len() / 3;
    if third == 0 {
        return 0.0;
    }
    let signed = |p: &Pt| (p[0] - line.point[0]) * line.direction[1] - (p[1] - line.point[1]) * line.direction[0];
    let head = points[..third].iter().map(signed).sum::<f64>() / third as f64;
    let tail = points[points.len() - third..].iter().map(signed).sum::<f64>() / third as f64;
    head.abs().max(tail.abs())
}

fn distance(a: Pt, b: Pt) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

/// How far the search along side `k`'s normal reaches: 0.6 of a cell
/// across that side, within 1–5 px. `cell` is the mean cell along the
/// sides; on a marker seen obliquely along a diagonal (a rhombus) or
/// foreshortened across one pair of sides, the cells across a side are
/// narrower than that, by the quadrilateral's height over that side (the
/// mean distance of the other two corners from it) against its mean side.
/// A reach from the mean cell would then pass the black border into the
/// next white cell, and the inner plateau would read white.
fn side_reach(cell: f64, corners: &[Pt; 4], k: usize, outward: Pt, mean_side: f64) -> f64 {
    let a = corners[k];
    let depth = |p: Pt| (a[0] - p[0]) * outward[0] + (a[1] - p[1]) * outward[1];
    let height = 0.5 * (depth(corners[(k + 2) % 4]) + depth(corners[(k + 3) % 4]));
    let across = if mean_side > 0.0 && height > 0.0 { cell * (height / mean_side).min(1.0) } else { cell };
    (0.6 * across).clamp(1.0, 5.0)
}

/// Refines clockwise quadrilateral corners whose dark side is inside. `cell`
/// is the size of one marker cell in pixels (it bounds the search reach).
/// In the last pass at least `min_on_edge` of the edge points found along
/// each side must lie within [`ON_EDGE_PX`] of the line fitted to them (a
/// side bent by an occluder, or a polygon side that is not the marker's
/// edge, fails this), and neither end of a side may bend off its line by
/// more than [`MAX_END_BEND_PX`] or [`MAX_END_BEND_CELLS`] of a cell,
/// whichever is larger (see [`end_bend`]). `rough` is for corners that may be up to two cells
/// off (taken from a larger outline): four passes instead of two, and the
/// corners may move two cells instead of one. None when an edge cannot be
/// found, is not straight enough, or the result moves too far.
pub(crate) fn refine_corners(
    image: &GrayImage,
    corners: &[Pt; 4],
    cell: f64,
    min_contrast: f64,
    min_on_edge: f64,
    rough: bool,
    buffers: &mut RefineBuffers,
) -> Option<[Pt; 4]> {
    let mut current = *corners;
    let passes = if rough { 4 } else { 2 };
    for pass in 0..passes {
        let mut lines = [Line { point: [0.0; 2], direction: [1.0, 0.0] }; 4];
        let mean_side = (0..4).map(|k| distance(current[k], current[(k + 1) % 4])).sum::<f64>() / 4.0;
        for k in 0..4 {
            let (a, b) = (current[k], current[(k + 1) % 4]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = (dx * dx + dy * dy).sqrt();
            if len < 2.0 {
                return None;
            }
            let u = [dx / len, dy / len];
            let outward = [u[1], -u[0]];
            let reach = side_reach(cell, &current, k, outward, mean_side);
            // The earlier passes only bring the sides near the edges: a third
            // of the points, and no widened profiles.
            let last = pass + 1 == passes;
            let full = ((len / 1.5) as usize).clamp(5, 60);
            let samples = if last { full } else { (full / 3).max(5) };
            // The first pass starts from contour pixels, dark pixels up to
            // a pixel or so inside the edge. On cells under 3⅓ px (a reach
            // under 2 px) that offset is comparable to the reach, and the
            // inner end of the profile may pass the black border into a
            // white cell, so no edge is found. There a side that finds under
            // half of its edge points is searched again half a reach, and
            // then a whole reach, further out (the reach is at least 1 px, so
            // on cells of 1–2 px across a side the contour may lie a reach
            // inside the edge).
            let shifts: &[f64] = if pass == 0 && reach < RETRY_BELOW_REACH_PX { &[0.0, 0.5, 1.0] } else { &[0.0] };
            for &shift in shifts {
                buffers.points.clear();
                for i in 0..samples {
                    let t = 0.12 + 0.76 * i as f64 / (samples - 1) as f64;
                    let base = [a[0] + t * dx + shift * reach * outward[0], a[1] + t * dy + shift * reach * outward[1]];
                    if let Some(p) =
                        edge_along_normal(image, base, outward, reach, min_contrast, last, &mut buffers.profile)
                    {
                        buffers.points.push(p);
                    }
                }
                if 2 * buffers.points.len() >= samples {
                    break;
                }
            }
            if buffers.points.len() < 3 {
                return None;
            }
            let found = buffers.points.len();
            let first = fit_line(&buffers.points)?;
            // One pass of outlier rejection: drop points far beyond the typical residual.
            let residuals = &mut buffers.residuals;
            residuals.clear();
            residuals.extend(buffers.points.iter().map(|p| distance_to(&first, p)));
            residuals.sort_unstable_by(f64::total_cmp);
            let limit = (3.0 * residuals[residuals.len() / 2]).max(0.3);
            buffers.points.retain(|p| distance_to(&first, p) <= limit);
            lines[k] = fit_line(&buffers.points)?;
            if last {
                let on_edge = buffers.points.iter().filter(|p| distance_to(&lines[k], p) <= ON_EDGE_PX).count();
                if (on_edge as f64) < min_on_edge * found as f64 {
                    return None;
                }
                if min_on_edge > 0.0
                    && end_bend(&buffers.points, &lines[k]) > MAX_END_BEND_PX.max(MAX_END_BEND_CELLS * cell)
                {
                    return None;
                }
            }
        }
        for k in 0..4 {
            current[k] = intersect(&lines[(k + 3) % 4], &lines[k])?;
        }
    }
    let limit = if rough { 2.0 * cell } else { cell }.max(3.0);
    let moved_ok =
        current.iter().zip(corners).all(|(c, o)| ((c[0] - o[0]).powi(2) + (c[1] - o[1]).powi(2)).sqrt() <= limit);
    moved_ok.then_some(current)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reach_follows_the_cells_across_each_side() {
        // A square of 8 cells of 4 px: 0.6 of a cell on every side.
        let square = [[0.0, 0.0], [32.0, 0.0], [32.0, 32.0], [0.0, 32.0]];
        let outward = |q: &[Pt; 4], k: usize| {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            let len = distance(a, b);
            [(b[1] - a[1]) / len, -(b[0] - a[0]) / len]
        };
        for k in 0..4 {
            assert!((side_reach(4.0, &square, k, outward(&square, k), 32.0) - 2.4).abs() < 1e-12);
        }
        // A rhombus with diagonals 48 and 16 px (a square seen steeply along
        // a diagonal): sides of 25.3 px, a height of 15.2 px over each, so
        // the cells across a side are 1.9 px, not the 3.2 px along it.
        let rhombus = [[0.0, 0.0], [24.0, -8.0], [48.0, 0.0], [24.0, 8.0]];
        let side = distance(rhombus[0], rhombus[1]);
        let cell = side / 8.0;
        let height = 48.0 * 16.0 / 2.0 / side;
        for k in 0..4 {
            let reach = side_reach(cell, &rhombus, k, outward(&rhombus, k), side);
            assert!((reach - 0.6 * height / 8.0).abs() < 1e-9, "{reach}");
        }
        // Never below a pixel, never above five.
        assert_eq!(side_reach(0.5, &square, 0, outward(&square, 0), 32.0), 1.0);
        assert_eq!(side_reach(20.0, &square, 0, outward(&square, 0), 32.0), 5.0);
    }

    #[test]
    fn lines_intersect_and_fit() {
        let h = fit_line(&[[0.0, 1.0], [1.0, 1.0], [2.0, 1.0]]).unwrap();
        let v = fit_line(&[[3.0, 0.0], [3.0, 1.0], [3.0, 5.0]]).unwrap();
        let p = intersect(&h, &v).unwrap();
        assert!((p[0] - 3.0).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12);
        assert!(intersect(&h, &h).is_none());
    }

    #[test]
    fn a_straight_noisy_side_does_not_bend_and_one_following_an_occluder_at_its_end_does() {
        // Edge points along y = 10 every 1.5 px, with a deterministic
        // scatter of ±0.15 px.
        let scatter = |i: usize| 0.15 * (((i * 7919) % 13) as f64 / 6.0 - 1.0);
        let straight: Vec<Pt> = (0..30).map(|i| [1.5 * i as f64, 10.0 + scatter(i)]).collect();
        let line = fit_line(&straight).unwrap();
        assert!(end_bend(&straight, &line) < 0.1, "{}", end_bend(&straight, &line));
        // The last third follows an occluder's outline, curving 0.4–4 px off
        // (the corner then lands pixels off).
        let bent: Vec<Pt> = straight
            .iter()
            .enumerate()
            .map(|(i, p)| if i >= 20 { [p[0], p[1] + 0.4 * (i - 19) as f64] } else { *p })
            .collect();
        let line = fit_line(&bent).unwrap();
        let bend = end_bend(&bent, &line);
        assert!(bend > MAX_END_BEND_PX, "{bend}");
        // Most points still lie within a pixel of the line: the straightness
        // count alone lets this side through.
        let on_edge = bent.iter().filter(|p| distance_to(&line, p) <= ON_EDGE_PX).count();
        assert!(on_edge as f64 >= 0.6 * bent.len() as f64);
    }
}

#[cfg(test)]
mod edge_tests {
    use super::*;

    /// A marker-like frame (a dark square ring a cell wide on light paper,
    /// light inside) turned by 15°, smeared by a straight motion blur of
    /// `motion_px` at 35°: each pixel the mean of 6 × 6 sub-samples, each
    /// the mean over 25 points along the motion. Returns the image and the
    /// true outer corners, clockwise on screen.
    fn blurred_frame(motion_px: f64) -> (GrayImage, [Pt; 4]) {
        let (w, h) = (96usize, 96usize);
        let (c, half, cell) = ([47.3, 48.6], 30.0, 7.5);
        let (cos, sin) = (15f64.to_radians().cos(), 15f64.to_radians().sin());
        let local = |p: Pt| {
            let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
            (cos * dx + sin * dy, -sin * dx + cos * dy)
        };
        let dark = |p: Pt| {
            let (u, v) = local(p);
            let outer = u.abs().max(v.abs());
            outer <= half && outer > half - cell
        };
        let (mx, my) = (35f64.to_radians().cos(), 35f64.to_radians().sin());
        let mut data = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut sum = 0.0f64;
                for s in 0..36 {
                    let px = x as f64 - 0.5 + (f64::from(s % 6) + 0.5) / 6.0;
                    let py = y as f64 - 0.5 + (f64::from(s / 6) + 0.5) / 6.0;
                    for m in 0..25 {
                        let t = motion_px * (f64::from(m) / 24.0 - 0.5);
                        sum += if dark([px + t * mx, py + t * my]) { 30.0 } else { 220.0 };
                    }
                }
                data[y * w + x] = (sum / 900.0).round() as u8;
            }
        }
        let corner = |u: f64, v: f64| [c[0] + cos * u - sin * v, c[1] + sin * u + cos * v];
        let truth = [corner(-half, -half), corner(half, -half), corner(half, half), corner(-half, half)];
        (GrayImage::from_raw(w, h, data).expect("size"), truth)
    }

    fn worst_error(found: &[Pt; 4], truth: &[Pt; 4]) -> f64 {
        found.iter().zip(truth).map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()).fold(0.0, f64::max)
    }

    #[test]
    fn corners_of_a_sharp_and_a_motion_blurred_edge_are_within_five_hundredths_of_a_pixel() {
        for motion_px in [0.0, 3.0, 6.0] {
            let (image, truth) = blurred_frame(motion_px);
            // Start a pixel off, as the polygon's vertices are.
            let start = [0, 1, 2, 3]
                .map(|k| [truth[k][0] + [0.8, -0.6, -0.9, 0.7][k], truth[k][1] + [0.9, 0.7, -0.8, -0.6][k]]);
            let mut buffers = RefineBuffers::default();
            let found = refine_corners(&image, &start, 7.5, 10.0, 0.6, false, &mut buffers).expect("refines");
            let err = worst_error(&found, &truth);
            assert!(err < 0.05, "motion {motion_px} px: worst corner error {err} px, {found:?}");
            // Two cells off is only for the rough mode.
            let far =
                [0, 1, 2, 3].map(|k| [truth[k][0] + [9.0, 0.0, 0.0, 0.0][k], truth[k][1] + [9.0, 0.0, 0.0, 0.0][k]]);
            assert!(refine_corners(&image, &far, 7.5, 10.0, 0.6, false, &mut buffers).is_none());
            let rough = refine_corners(&image, &far, 7.5, 10.0, 0.6, true, &mut buffers).expect("rough refines");
            assert!(worst_error(&rough, &truth) < 0.05, "rough, motion {motion_px} px: {rough:?}");
        }
    }

    /// A small marker-like frame with cells of `cell` px: a dark ring one
    /// cell wide with light cells inside it, a light paper margin one cell
    /// wide, and a darker background beyond, turned by 20°, area-sampled
    /// (6 × 6 sub-samples per pixel). Returns the image and the true outer
    /// corners, clockwise on screen.
    fn small_frame(cell: f64) -> (GrayImage, [Pt; 4]) {
        let (w, h) = (64usize, 64usize);
        let (c, half) = ([31.4, 32.3], 4.0 * cell);
        let (cos, sin) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
        let level = |p: Pt| {
            let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
            let (u, v) = (cos * dx + sin * dy, -sin * dx + cos * dy);
            let r = u.abs().max(v.abs());
            if r > half + cell {
                60.0
            } else if r > half || r <= half - cell {
                220.0
            } else {
                30.0
            }
        };
        let mut data = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut sum = 0.0f64;
                for s in 0..36 {
                    let px = x as f64 - 0.5 + (f64::from(s % 6) + 0.5) / 6.0;
                    let py = y as f64 - 0.5 + (f64::from(s / 6) + 0.5) / 6.0;
                    sum += level([px, py]);
                }
                data[y * w + x] = (sum / 36.0).round() as u8;
            }
        }
        let corner = |u: f64, v: f64| [c[0] + cos * u - sin * v, c[1] + sin * u + cos * v];
        let truth = [corner(-half, -half), corner(half, -half), corner(half, half), corner(-half, half)];
        (GrayImage::from_raw(w, h, data).expect("size"), truth)
    }

    #[test]
    fn small_cells_refine_from_corners_inside_the_edge_by_searching_further_out() {
        let (image, truth) = small_frame(3.0);
        let centre = [truth.iter().map(|p| p[0]).sum::<f64>() / 4.0, truth.iter().map(|p| p[1]).sum::<f64>() / 4.0];
        let mut buffers = RefineBuffers::default();
        // Without the second search the sides of the last two find no edge
        // (measured: from 1.5 px inside on).
        for inset_px in [0.0, 0.8, 1.6, 1.9] {
            // Corners moved towards the centre, as contour pixels lie inside
            // the edge: by `inset_px` from each side.
            let start = truth.map(|p| {
                let (dx, dy) = (centre[0] - p[0], centre[1] - p[1]);
                let d = (dx * dx + dy * dy).sqrt();
                let along = inset_px * std::f64::consts::SQRT_2;
                [p[0] + along * dx / d, p[1] + along * dy / d]
            });
            let found = refine_corners(&image, &start, 3.0, 10.0, 0.6, false, &mut buffers);
            let err = found.map(|f| worst_error(&f, &truth));
            assert!(err.is_some_and(|e| e < 0.05), "{inset_px} px inside: worst corner error {err:?}");
        }
    }
}
