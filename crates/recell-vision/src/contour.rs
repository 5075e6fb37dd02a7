//! Connected dark regions, their outer borders and polygon approximation.
//!
//! Dark pixels are grouped into 8-connected components through their
//! horizontal runs (union–find over runs of consecutive rows). The outer
//! border of a component is then followed with Moore-neighbour tracing from
//! its top-left pixel (stopping when the first step would repeat), visually clockwise in
//! image coordinates, and simplified with Douglas–Peucker.

use std::ops::Range;

/// A horizontal run of dark pixels `[x0, x1)` on row `y`.
#[derive(Debug, Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32,
}

/// Bounding box and top-left pixel of one component.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Component {
    pub min_x: u32,
    pub max_x: u32,
    pub min_y: u32,
    pub max_y: u32,
    /// The first pixel in scan order: nothing dark left of it or above it.
    pub start: (i32, i32),
}

/// Reusable buffers for component labelling and tracing.
#[derive(Debug, Default, Clone)]
pub(crate) struct ContourBuffers {
    runs: Vec<Run>,
    parent: Vec<u32>,
    boxes: Vec<Component>,
    /// The light runs between the dark runs, for [`holes`].
    gaps: Vec<Run>,
    gap_parent: Vec<u32>,
    /// Per light component root: whether it touches the image border.
    gap_open: Vec<bool>,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        // Keep the smaller index (earlier in scan order) as the root.
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi as usize] = lo;
    }
}

/// The first index from `x` on where `row` is not `value` (or its length);
/// eight bytes at a time while they all equal `value`.
#[inline]
fn skip_while_byte(row: &[u8], mut x: usize, value: u8) -> usize {
    let word = u64::from_ne_bytes([value; 8]);
    while let Some(chunk) = row.get(x..x + 8) {
        let bytes: [u8; 8] = chunk.try_into().unwrap_or([!value; 8]);
        if u64::from_ne_bytes(bytes) != word {
            break;
        }
        x += 8;
    }
    while x < row.len() && row[x] == value {
        x += 1;
    }
    x
}

/// Joins each run of the row starting at `row_start` with the runs of the
/// previous row (`prev`) that touch it: sharing a column (4-connectivity) or
/// also at a corner (`diagonal`, 8-connectivity). Both rows are sorted by x.
fn merge_rows(runs: &[Run], parent: &mut [u32], prev: Range<usize>, row_start: usize, diagonal: bool) {
    // With diagonal contact a run ending at column x1 - 1 touches one that
    // starts at x1: the ends compare with `<` instead of `<=`.
    let slack = u32::from(diagonal);
    let mut p = prev.start;
    for c in row_start..runs.len() {
        let cur = runs[c];
        while p < prev.end && runs[p].x1 + slack <= cur.x0 {
            p += 1;
        }
        let mut q = p;
        while q < prev.end && runs[q].x0 < cur.x1 + slack {
            union(parent, q as u32, c as u32);
            q += 1;
        }
    }
}

/// Each component's bounding box, at its root's index (the smallest index
/// of its runs, so already initialised when its later runs come), with the
/// first run's first pixel as `start`. `joined(root, i)` is called for
/// every run `i` merged into another root.
fn component_boxes(runs: &[Run], parent: &mut [u32], boxes: &mut Vec<Component>, mut joined: impl FnMut(usize, usize)) {
    boxes.clear();
    boxes.extend(runs.iter().map(|r| Component {
        min_x: r.x0,
        max_x: r.x1 - 1,
        min_y: r.y,
        max_y: r.y,
        start: (r.x0 as i32, r.y as i32),
    }));
    for (i, &r) in runs.iter().enumerate() {
        let root = find(parent, i as u32) as usize;
        if root != i {
            let b = &mut boxes[root];
            b.min_x = b.min_x.min(r.x0);
            b.max_x = b.max_x.max(r.x1 - 1);
            b.max_y = b.max_y.max(r.y);
            joined(root, i);
        }
    }
}

/// Finds the 8-connected dark components whose bounding box's larger side is
/// within `[min_extent, max_extent]` pixels.
/// `dark` holds 0 (light) or 1 (dark) per pixel.
pub(crate) fn components(
    dark: &[u8],
    width: usize,
    height: usize,
    min_extent: u32,
    max_extent: u32,
    buffers: &mut ContourBuffers,
    out: &mut Vec<Component>,
) {
    let runs = &mut buffers.runs;
    let parent = &mut buffers.parent;
    runs.clear();
    parent.clear();
    let mut prev = 0..0;
    for y in 0..height {
        let row = &dark[y * width..(y + 1) * width];
        let row_start = runs.len();
        let mut x = 0;
        while x < width {
            x = skip_while_byte(row, x, 0);
            if x == width {
                break;
            }
            let x0 = x;
            x = skip_while_byte(row, x, 1);
            runs.push(Run { y: y as u32, x0: x0 as u32, x1: x as u32 });
            parent.push((runs.len() - 1) as u32);
        }
        merge_rows(runs, parent, prev, row_start, true);
        prev = row_start..runs.len();
    }
    let boxes = &mut buffers.boxes;
    component_boxes(runs, parent, boxes, |_, _| {});
    out.clear();
    out.extend(boxes.iter().enumerate().filter(|&(i, _)| parent[i] == i as u32).map(|(_, b)| *b).filter(|b| {
        let extent = (b.max_x - b.min_x + 1).max(b.max_y - b.min_y + 1);
        (min_extent..=max_extent).contains(&extent)
    }));
}

/// Finds the holes of the dark image: the 4-connected light components that
/// do not touch the image border and whose bounding box's larger side is
/// within `[min_extent, max_extent]`. Each one's `start` is its first light
/// pixel in scan order, whose west neighbour is dark; [`trace_border`] from
/// that neighbour with `back = EAST` follows the hole's border.
///
/// Must follow [`components`] on the same image: the light runs are the gaps
/// between its dark runs, so no pixel is read again.
pub(crate) fn holes(
    width: usize,
    height: usize,
    min_extent: u32,
    max_extent: u32,
    buffers: &mut ContourBuffers,
    out: &mut Vec<Component>,
) {
    let (runs, gaps, parent) = (&buffers.runs, &mut buffers.gaps, &mut buffers.gap_parent);
    gaps.clear();
    parent.clear();
    let mut next_run = 0;
    let mut prev = 0..0;
    let mut open = std::mem::take(&mut buffers.gap_open);
    open.clear();
    for y in 0..height as u32 {
        let row_start = gaps.len();
        let mut x = 0u32;
        while next_run < runs.len() && runs[next_run].y == y {
            let r = runs[next_run];
            if r.x0 > x {
                gaps.push(Run { y, x0: x, x1: r.x0 });
            }
            x = r.x1;
            next_run += 1;
        }
        if x < width as u32 {
            gaps.push(Run { y, x0: x, x1: width as u32 });
        }
        for (g, r) in gaps.iter().enumerate().skip(row_start) {
            parent.push(g as u32);
            open.push(y == 0 || y + 1 == height as u32 || r.x0 == 0 || r.x1 == width as u32);
        }
        merge_rows(gaps, parent, prev, row_start, false);
        prev = row_start..gaps.len();
    }
    let boxes = &mut buffers.boxes;
    component_boxes(gaps, parent, boxes, |root, i| open[root] |= open[i]);
    out.clear();
    out.extend(boxes.iter().enumerate().filter(|&(i, _)| parent[i] == i as u32 && !open[i]).map(|(_, b)| *b).filter(
        |b| {
            let extent = (b.max_x - b.min_x + 1).max(b.max_y - b.min_y + 1);
            (min_extent..=max_extent).contains(&extent)
        },
    ));
    buffers.gap_open = open;
}

/// Neighbour offsets, clockwise on screen (y down) starting east.
const DIRS: [(i32, i32); 8] = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)];

fn dir_of(dx: i32, dy: i32) -> usize {
    const TABLE: [usize; 9] = [5, 6, 7, 4, 0, 0, 3, 2, 1];
    TABLE[((dy + 1) * 3 + (dx + 1)) as usize]
}

/// The direction index of east in [`DIRS`]: a hole's border starts at the
/// dark pixel west of the hole's first pixel.
pub(crate) const EAST: usize = 0;

/// The direction index of west in [`DIRS`]: a component's outer border
/// starts at its top-left pixel, whose west neighbour is light.
const WEST: usize = 4;

/// Follows the outer border of the component whose top-left pixel is
/// `start`. Returns false (and a partial contour) when the border is longer
/// than `max_len` pixels.
pub(crate) fn trace_outer(
    dark: &[u8],
    width: usize,
    height: usize,
    start: (i32, i32),
    max_len: usize,
    contour: &mut Vec<(i32, i32)>,
) -> bool {
    trace_border(dark, width, height, start, WEST, max_len, contour)
}

/// Moore-neighbour tracing of the border between the dark component of
/// `start` and the light component of its neighbour in direction `back`
/// (an index into the clockwise neighbour offsets: [`EAST`] for a hole whose
/// first pixel is east of `start`). The outer border and each hole's border
/// are traced the same way; only the light side differs. Returns false (and
/// a partial contour) when the border is longer than `max_len` pixels.
pub(crate) fn trace_border(
    dark: &[u8],
    width: usize,
    height: usize,
    start: (i32, i32),
    back: usize,
    max_len: usize,
    contour: &mut Vec<(i32, i32)>,
) -> bool {
    let is_dark = |x: i32, y: i32| {
        x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height && dark[y as usize * width + x as usize] != 0
    };
    contour.clear();
    contour.push(start);
    let mut cur = start;
    let mut back = back;
    let mut second = None;
    loop {
        let mut next = None;
        for k in 1..=8 {
            let d = (back + k) % 8;
            let (nx, ny) = (cur.0 + DIRS[d].0, cur.1 + DIRS[d].1);
            if is_dark(nx, ny) {
                next = Some((d, (nx, ny)));
                break;
            }
        }
        let Some((d, n)) = next else { return true };
        // Back at the start about to repeat the first step: the border is closed.
        if cur == start && second == Some(n) {
            return true;
        }
        second.get_or_insert(n);
        let b = DIRS[(d + 7) % 8];
        let b_abs = (cur.0 + b.0, cur.1 + b.1);
        if cur == start && contour.len() > 1 {
            // Passing through the start towards a new branch: keep it once more.
            contour.push(cur);
        }
        cur = n;
        back = dir_of(b_abs.0 - cur.0, b_abs.1 - cur.1);
        if contour.len() >= max_len {
            return false;
        }
        if cur != start {
            contour.push(cur);
        }
    }
}

fn point_line_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len = (dx * dx + dy * dy).sqrt();
    if len < 1e-12 {
        return ((p.0 - a.0).powi(2) + (p.1 - a.1).powi(2)).sqrt();
    }
    ((p.0 - a.0) * dy - (p.1 - a.1) * dx).abs() / len
}

/// Douglas–Peucker on the open chain `points[lo..=hi]` (indices into the
/// closed contour, taken modulo its length); pushes kept interior indices.
fn simplify(
    points: &[(i32, i32)],
    lo: usize,
    hi: usize,
    epsilon: f64,
    stack: &mut Vec<(usize, usize)>,
    keep: &mut Vec<usize>,
) {
    let n = points.len();
    let at = |i: usize| {
        let p = points[i % n];
        (f64::from(p.0), f64::from(p.1))
    };
    stack.clear();
    stack.push((lo, hi));
    while let Some((a, b)) = stack.pop() {
        let (pa, pb) = (at(a), at(b));
        let mut best = (0.0, a);
        for i in a + 1..b {
            let d = point_line_distance(at(i), pa, pb);
            if d > best.0 {
                best = (d, i);
            }
        }
        if best.0 > epsilon {
            keep.push(best.1 % n);
            stack.push((a, best.1));
            stack.push((best.1, b));
        }
    }
}

/// Approximates a closed contour by a polygon whose vertices are contour
/// points no farther than `epsilon` from it; vertices in contour order.
///
/// The curve is split at two points far apart (the point farthest from the
/// first contour point, and the point farthest from that one), both halves
/// are simplified with Douglas–Peucker, and vertices that lie within
/// `epsilon` of the chord between their neighbours are then dropped (as
/// OpenCV's `approxPolyDP` does in its clean-up pass). Without that last
/// step the contour's first point, which is the component's top-left pixel
/// and lies in the middle of an edge when a square is slightly rotated,
/// would stay a vertex and turn the square into a pentagon.
pub(crate) fn approx_polygon(
    points: &[(i32, i32)],
    epsilon: f64,
    stack: &mut Vec<(usize, usize)>,
    keep: &mut Vec<usize>,
) {
    keep.clear();
    let n = points.len();
    if n < 3 {
        keep.extend(0..n);
        return;
    }
    let farthest_from = |from: usize| {
        let p0 = points[from];
        (0..n)
            .max_by_key(|&i| {
                let (dx, dy) = (points[i].0 - p0.0, points[i].1 - p0.1);
                dx * dx + dy * dy
            })
            .unwrap_or(from)
    };
    let a = farthest_from(0);
    let b = farthest_from(a);
    if a == b {
        keep.push(a);
        return;
    }
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    keep.push(lo);
    keep.push(hi);
    simplify(points, lo, hi, epsilon, stack, keep);
    simplify(points, hi, lo + n, epsilon, stack, keep);
    keep.sort_unstable();
    keep.dedup();
    // Clean-up: drop vertices on an (almost) straight run between their neighbours.
    let at = |i: usize| (f64::from(points[i].0), f64::from(points[i].1));
    let mut changed = true;
    while changed && keep.len() > 3 {
        changed = false;
        let mut k = 0;
        while k < keep.len() && keep.len() > 3 {
            let m = keep.len();
            let (prev, cur, next) = (at(keep[(k + m - 1) % m]), at(keep[k]), at(keep[(k + 1) % m]));
            let between = (cur.0 - prev.0) * (next.0 - cur.0) + (cur.1 - prev.1) * (next.1 - cur.1) >= 0.0;
            if between && point_line_distance(cur, prev, next) <= epsilon {
                keep.remove(k);
                changed = true;
            } else {
                k += 1;
            }
        }
    }
}

/// Convex hull of `points` (Andrew's monotone chain; sorts them), clockwise
/// on screen (y down), without collinear points.
pub(crate) fn convex_hull(sorted: &mut Vec<(i32, i32)>, hull: &mut Vec<[f64; 2]>) {
    sorted.sort_unstable();
    sorted.dedup();
    hull.clear();
    if sorted.len() < 3 {
        return;
    }
    let to_f = |p: &(i32, i32)| [f64::from(p.0), f64::from(p.1)];
    // Upper chain left to right, then lower chain right to left: clockwise on screen.
    for pass in 0..2 {
        let floor = hull.len();
        let push = |p: [f64; 2], hull: &mut Vec<[f64; 2]>| {
            while hull.len() >= floor + 2 && area2(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        };
        if pass == 0 {
            sorted.iter().for_each(|p| push(to_f(p), hull));
        } else {
            sorted.iter().rev().for_each(|p| push(to_f(p), hull));
        }
        hull.pop();
    }
}

/// Twice the signed area of the triangle `a b c` (positive clockwise on screen).
fn area2(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
}

/// Where the line through `a`, `b` meets the line through `c`, `d`, when the
/// meeting point lies beyond `b` (seen from `a`) and beyond `c` (seen from `d`).
fn extend_to_meet(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> Option<[f64; 2]> {
    let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - d[0], c[1] - d[1]]);
    let det = u[0] * v[1] - u[1] * v[0];
    if det.abs() < 1e-12 {
        return None;
    }
    // b + s·u = c + t·v
    let (wx, wy) = (c[0] - b[0], c[1] - b[1]);
    let s = (wx * v[1] - wy * v[0]) / det;
    let t = (wx * u[1] - wy * u[0]) / det;
    (s >= 0.0 && t >= 0.0).then(|| [b[0] + s * u[0], b[1] + s * u[1]])
}

/// Reduces a convex polygon, clockwise on screen, to a quadrilateral, one
/// vertex at a time, taking the step that changes the area least. A step
/// drops a vertex (cuts off a spike, as a dark occluder joined to the border
/// makes) or, with `extend_sides`, drops a side by extending its two
/// neighbours until they meet (restores a corner that an occluder or blur
/// cut off). Returns the corners and the area the steps cut off or added,
/// in all; None when no step is possible.
pub(crate) fn reduce_to_quad(poly: &mut Vec<[f64; 2]>, extend_sides: bool) -> Option<([[f64; 2]; 4], f64)> {
    let mut changed = 0.0;
    while poly.len() > 4 {
        let n = poly.len();
        // (area change, index, the meeting point when side i → i + 1 is dropped)
        let mut best: Option<(f64, usize, Option<[f64; 2]>)> = None;
        for i in 0..n {
            let (prev, here, next, after) = (poly[(i + n - 1) % n], poly[i], poly[(i + 1) % n], poly[(i + 2) % n]);
            let cut = area2(prev, here, next).abs();
            if best.is_none_or(|b| cut < b.0) {
                best = Some((cut, i, None));
            }
            if let Some(q) = extend_to_meet(prev, here, next, after).filter(|_| extend_sides) {
                let added = area2(here, q, next).abs();
                if best.is_none_or(|b| added < b.0) {
                    best = Some((added, i, Some(q)));
                }
            }
        }
        let (change, i, meet) = best?;
        changed += 0.5 * change;
        if let Some(q) = meet {
            poly[i] = q;
            poly.remove((i + 1) % n);
        } else {
            poly.remove(i);
        }
    }
    (poly.len() == 4).then(|| ([poly[0], poly[1], poly[2], poly[3]], changed))
}

/// The share of the quadrilateral's perimeter that the closed contour runs
/// along: the length of the contour steps with both ends within the
/// tolerance of a side (`tolerance_rate` of the perimeter, at least
/// `min_tolerance_px`), over the perimeter.
pub(crate) fn side_coverage(
    contour: &[(i32, i32)],
    quad: &[[f64; 2]; 4],
    tolerance_rate: f64,
    min_tolerance_px: f64,
) -> f64 {
    let perimeter: f64 = (0..4)
        .map(|k| ((quad[k][0] - quad[(k + 1) % 4][0]).powi(2) + (quad[k][1] - quad[(k + 1) % 4][1]).powi(2)).sqrt())
        .sum();
    let tolerance = (tolerance_rate * perimeter).max(min_tolerance_px);
    let near = |p: (i32, i32)| {
        let (x, y) = (f64::from(p.0), f64::from(p.1));
        (0..4).any(|k| {
            let (a, b) = (quad[k], quad[(k + 1) % 4]);
            let (ux, uy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = (ux * ux + uy * uy).max(1e-12);
            let t = (((x - a[0]) * ux + (y - a[1]) * uy) / len2).clamp(0.0, 1.0);
            (a[0] + t * ux - x).powi(2) + (a[1] + t * uy - y).powi(2) <= tolerance * tolerance
        })
    };
    let Some(&last) = contour.last() else { return 0.0 };
    let mut covered = 0.0;
    let (mut prev, mut prev_near) = (last, near(last));
    for &p in contour {
        let here = near(p);
        if here && prev_near {
            covered += if p.0 != prev.0 && p.1 != prev.1 { std::f64::consts::SQRT_2 } else { 1.0 };
        }
        (prev, prev_near) = (p, here);
    }
    covered / perimeter.max(1e-12)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_image(w: usize, h: usize, x0: usize, y0: usize, side: usize) -> Vec<u8> {
        let mut dark = vec![0u8; w * h];
        for y in y0..y0 + side {
            for x in x0..x0 + side {
                dark[y * w + x] = 1;
            }
        }
        dark
    }

    #[test]
    fn a_square_gives_one_component_and_a_four_vertex_polygon_clockwise() {
        let (w, h) = (50, 40);
        let mut dark = square_image(w, h, 10, 8, 20);
        // A hole must not matter for the outer border.
        for y in 14..20 {
            for x in 15..22 {
                dark[y * w + x] = 0;
            }
        }
        let mut buf = ContourBuffers::default();
        let mut comps = Vec::new();
        components(&dark, w, h, 5, 100, &mut buf, &mut comps);
        assert_eq!(comps.len(), 1);
        let c = comps[0];
        assert_eq!((c.min_x, c.max_x, c.min_y, c.max_y, c.start), (10, 29, 8, 27, (10, 8)));
        let mut contour = Vec::new();
        assert!(trace_outer(&dark, w, h, c.start, 1000, &mut contour));
        assert_eq!(contour.len(), 4 * 19);
        let (mut stack, mut keep) = (Vec::new(), Vec::new());
        approx_polygon(&contour, 2.0, &mut stack, &mut keep);
        let poly: Vec<_> = keep.iter().map(|&i| contour[i]).collect();
        assert_eq!(poly, vec![(10, 8), (29, 8), (29, 27), (10, 27)]);
    }

    #[test]
    fn a_slightly_rotated_square_whose_top_left_pixel_is_mid_edge_gives_four_vertices() {
        // The demo frame's frontal markers: the top edge rises by less than
        // a pixel over 125 px, so the component's first pixel in scan order
        // is in the middle of the top edge, not at a corner.
        let (w, h) = (200, 200);
        let corners = [(30.0, 30.5), (155.0, 29.7), (156.0, 154.0), (31.0, 155.0)];
        let mut dark = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let p = (x as f64, y as f64);
                let inside = (0..4).all(|k| {
                    let (a, b): ((f64, f64), (f64, f64)) = (corners[k], corners[(k + 1) % 4]);
                    (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0) >= 0.0
                });
                dark[y * w + x] = u8::from(inside);
            }
        }
        let mut buf = ContourBuffers::default();
        let mut comps = Vec::new();
        components(&dark, w, h, 5, 200, &mut buf, &mut comps);
        assert_eq!(comps.len(), 1);
        let start = comps[0].start;
        assert!(start.0 > 60 && start.0 < 150, "first pixel {start:?} should be mid-edge");
        let mut contour = Vec::new();
        assert!(trace_outer(&dark, w, h, start, 2000, &mut contour));
        let (mut stack, mut keep) = (Vec::new(), Vec::new());
        approx_polygon(&contour, 0.03 * contour.len() as f64, &mut stack, &mut keep);
        let poly: Vec<_> = keep.iter().map(|&i| contour[i]).collect();
        assert_eq!(poly.len(), 4, "{poly:?}");
        for (cx, cy) in corners {
            assert!(
                poly.iter().any(|&(x, y)| (f64::from(x) - cx).abs() <= 2.0 && (f64::from(y) - cy).abs() <= 2.0),
                "corner ({cx}, {cy}) missing from {poly:?}"
            );
        }
    }

    #[test]
    fn diagonal_touching_pixels_are_one_component_and_small_ones_are_filtered() {
        let (w, h) = (10, 10);
        let mut dark = vec![0u8; w * h];
        for (x, y) in [(1, 1), (2, 2), (3, 3), (8, 8)] {
            dark[y * w + x] = 1;
        }
        let mut buf = ContourBuffers::default();
        let mut comps = Vec::new();
        components(&dark, w, h, 1, 10, &mut buf, &mut comps);
        assert_eq!(comps.len(), 2);
        components(&dark, w, h, 2, 10, &mut buf, &mut comps);
        assert_eq!(comps.len(), 1);
        let mut contour = Vec::new();
        assert!(trace_outer(&dark, w, h, (1, 1), 100, &mut contour));
        assert_eq!(contour, vec![(1, 1), (2, 2), (3, 3), (2, 2)]);
        assert!(!trace_outer(&dark, w, h, (1, 1), 2, &mut contour));
    }

    #[test]
    fn a_hull_with_a_spike_reduces_to_its_square_and_a_cut_corner_is_restored() {
        // A 20 × 20 square with a thin spike out of its top side, and points inside.
        let mut points = vec![(0, 0), (20, 0), (20, 20), (0, 20), (9, -8), (11, -8), (5, 5), (15, 12)];
        let mut hull = Vec::new();
        convex_hull(&mut points, &mut hull);
        assert_eq!(hull.len(), 6, "{hull:?}");
        // Clockwise on screen: every turn positive.
        assert!((0..6).all(|i| area2(hull[i], hull[(i + 1) % 6], hull[(i + 2) % 6]) > 0.0));
        let (quad, changed) = reduce_to_quad(&mut hull, false).expect("four corners");
        // The spike's two triangles: (0,0)-(9,-8)-(11,-8) and (0,0)-(11,-8)-(20,0).
        assert!((changed - (8.0 + 80.0)).abs() < 1e-9, "{changed}");
        let mut corners: Vec<_> = quad.iter().map(|p| (p[0] as i32, p[1] as i32)).collect();
        corners.sort_unstable();
        assert_eq!(corners, [(0, 0), (0, 20), (20, 0), (20, 20)]);
        // The square with its top-right corner cut off by a 4-pixel chamfer.
        let mut points = vec![(0, 0), (16, 0), (20, 4), (20, 20), (0, 20)];
        convex_hull(&mut points, &mut hull);
        let (quad, changed) = reduce_to_quad(&mut hull, true).expect("four corners");
        assert!((changed - 8.0).abs() < 1e-9, "{changed}");
        assert!(quad.iter().any(|p| (p[0] - 20.0).abs() < 1e-9 && p[1].abs() < 1e-9), "{quad:?}");
        // Too few points for a hull.
        let mut points = vec![(0, 0), (3, 3)];
        convex_hull(&mut points, &mut hull);
        assert!(hull.is_empty() && reduce_to_quad(&mut hull, true).is_none());
    }

    #[test]
    fn a_square_outline_covers_its_quadrilateral_and_a_circle_does_not() {
        let quad = [[0.0, 0.0], [20.0, 0.0], [20.0, 20.0], [0.0, 20.0]];
        let mut square = Vec::new();
        square.extend((0..20).map(|x| (x, 0)));
        square.extend((0..20).map(|y| (20, y)));
        square.extend((0..20).map(|x| (20 - x, 20)));
        square.extend((0..20).map(|y| (0, 20 - y)));
        assert!(side_coverage(&square, &quad, 0.01, 1.5) > 0.99);
        // A circle through the four corners runs along the sides only near them.
        let circle: Vec<(i32, i32)> = (0..120)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 120.0;
                ((10.0 + 14.142 * a.cos()).round() as i32, (10.0 + 14.142 * a.sin()).round() as i32)
            })
            .collect();
        assert!(side_coverage(&circle, &quad, 0.01, 1.5) < 0.5);
        assert_eq!(side_coverage(&[], &quad, 0.01, 1.5), 0.0);
    }

    #[test]
    fn the_holes_of_a_ring_are_found_and_their_border_traced() {
        // A 20 × 20 square with a 7 × 6 hole.
        let (w, h) = (50, 40);
        let mut dark = square_image(w, h, 10, 8, 20);
        for y in 14..20 {
            for x in 15..22 {
                dark[y * w + x] = 0;
            }
        }
        let mut buf = ContourBuffers::default();
        let mut comps = Vec::new();
        components(&dark, w, h, 5, 100, &mut buf, &mut comps);
        let mut found = Vec::new();
        holes(w, h, 3, 100, &mut buf, &mut found);
        assert_eq!(found.len(), 1, "only the enclosed light region: {found:?}");
        let hole = found[0];
        assert_eq!((hole.min_x, hole.max_x, hole.min_y, hole.max_y, hole.start), (15, 21, 14, 19, (15, 14)));
        let mut contour = Vec::new();
        assert!(trace_border(&dark, w, h, (hole.start.0 - 1, hole.start.1), EAST, 1000, &mut contour));
        // The dark pixels around the hole: the ring x 14..=22, y 13..=20 without its corners.
        assert_eq!(contour.len(), 2 * (7 + 6));
        assert!(contour.iter().all(|&(x, y)| {
            let on_ring =
                (14..=22).contains(&x) && (13..=20).contains(&y) && !((15..22).contains(&x) && (14..20).contains(&y));
            on_ring && dark[y as usize * w + x as usize] == 1
        }));
        // Too small a hole is filtered; a light region open to the image border is no hole.
        holes(w, h, 8, 100, &mut buf, &mut found);
        assert!(found.is_empty());
        let open = square_image(w, h, 0, 0, 12);
        components(&open, w, h, 5, 100, &mut buf, &mut comps);
        holes(w, h, 1, 100, &mut buf, &mut found);
        assert!(found.is_empty());
    }
}
