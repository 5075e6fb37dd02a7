//! The marker detector.
//!
//! 1. Adaptive mean threshold (dark = below the local mean by a constant).
//! 2. 8-connected dark components, filtered by size; outer border traced.
//! 3. Douglas–Peucker polygon; keep convex quadrilaterals with long enough
//!    sides, away from the image border. A contour whose polygon is not one
//!    (an occluder crossing the border, corners smeared by motion blur) is
//!    tried again as its convex hull reduced to four corners. A contour that
//!    still gives no marker (a marker joined to other dark regions by an
//!    occluder) has every four consecutive polygon vertices tried as a
//!    marker's corners; optionally the borders of holes too (the paper
//!    margin when the marker is joined to the dark rim around the paper).
//! 4. A cheap plausibility test on the unrefined corners (the cell centres
//!    split into dark and light, the border mostly dark), then sub-pixel
//!    corners by edge-line fitting (see `refine`).
//! 5. Perspective removal: a homography from the marker grid to the image;
//!    each cell's centre region (a margin ignored) is averaged.
//! 6. Two-class threshold of the cell means; a mostly black border; the inner
//!    bits looked up in the dictionary with four rotations and error
//!    correction. Corners reordered so the first is the printed top-left.
//!    When that gives no marker, the cells are read again sharpened against
//!    the blur that mixes each with its neighbours (see [`SHARPEN`]).
//! 7. Nested or overlapping detections: the larger one wins.

use std::sync::Arc;

use crate::contour::{self, Component, ContourBuffers};
use crate::dictionary::{Dictionary, DictionaryName};
use crate::homography;
use crate::refine::{self, RefineBuffers};
use crate::threshold::{ThresholdBuffers, adaptive_threshold};
use crate::{GrayImage, VisionError};

/// With `require_refinement`: the least fraction of the edge points found
/// along each side that must lie on its fitted straight line.
const MIN_ON_EDGE: f64 = 0.6;

/// For the hull fallback: the least share of the quadrilateral's perimeter
/// the contour must run along (within 1.5 px or 1 % of the perimeter). A
/// marker's outline with a spike or a cut keeps most of it; the hull of a
/// rounded blob, a letter or an L-shaped bit cluster does not, and is
/// dropped before refinement.
const MIN_HULL_SIDE_COVERAGE: f64 = 0.75;

/// For the hull fallback: the most area, as a share of the quadrilateral's,
/// that reducing the hull may cut off or add. A bar's spike a cell and a
/// half long cuts off up to 9 % (its tip's triangle with the two corners),
/// a rounded corner less; overlapping rectangles of clutter more.
const MAX_HULL_AREA_CHANGE: f64 = 0.12;

/// The finest polygon tolerance (pixels) tried for a contour whose polygon
/// has fewer than four vertices: a digitised straight edge strays up to
/// about half a pixel from its line, so a finer one would keep stair steps.
const THIN_MIN_EPSILON_PX: f64 = 1.0;

/// The hull fallback multiplies the candidates; it is used only with a
/// dictionary where a random code lands within the correction radius of a
/// marker (any rotation) with at most this chance (DICT_6X6_100: 4.5e-5;
/// DICT_4X4_50: 3e-3, so no fallback there).
const MAX_HULL_FALSE_MATCH: f64 = 1e-4;

/// The second reading of a candidate's cells that gave no marker: each cell
/// mean `v` becomes `v + SHARPEN · (v − m)`, `m` the mean of its four grid
/// neighbours. Blur (defocus, motion) mixes a cell with its neighbours, so a
/// white cell among black ones reads grey and flips; to first order the read
/// mean is `(1 − 4β)·v + 4β·m` for a mixing weight β per neighbour, which
/// this inverts to first order (up to a scale the two-class threshold does
/// not see) for β = SHARPEN / (4·(1 + SHARPEN)) = 1/6. On a grid blurred
/// with β = 1/8 the plain reading has more than three bits wrong on 22 of
/// the 100 DICT_6X6_100 markers and the sharpened one none. Chosen on the
/// development sets (seed 2024 sharp, seed 11 hard) among 0.5–3. The
/// second reading passes the same border test and the dictionary with one
/// correctable bit fewer (DICT_6X6_100: 2 instead of 3), so a random
/// pattern matches in it about 12 times less often than in the first.
const SHARPEN: f64 = 2.0;

/// Detector thresholds. The defaults follow OpenCV's `DetectorParameters`
/// where the meaning is the same, and are stricter where a false positive
/// would cost more than a missed far marker.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorParams {
    /// Side of the adaptive-threshold windows in pixels (odd, ≥ 3). Each
    /// window is one thresholding pass; candidates of all passes are merged.
    pub threshold_windows: Vec<usize>,
    /// A pixel is dark when this many grey levels below its window's mean.
    pub threshold_constant: f64,
    /// Smallest marker perimeter as a fraction of the image's larger side.
    pub min_perimeter_rate: f64,
    /// Largest marker perimeter as a fraction of the image's larger side.
    pub max_perimeter_rate: f64,
    /// Douglas–Peucker tolerance as a fraction of the contour length.
    pub polygon_accuracy_rate: f64,
    /// A second, coarser tolerance (fraction of the contour length) tried
    /// when the first gives five or six vertices: on small blurred markers a
    /// corner is rounded into a short extra side. 0 disables the retry.
    pub polygon_retry_accuracy_rate: f64,
    /// Shortest quadrilateral side as a fraction of its perimeter.
    pub min_corner_distance_rate: f64,
    /// Corners closer than this to the image border (pixels) are rejected.
    pub min_distance_to_border: f64,
    /// Fraction of the border cells allowed to read white.
    pub max_border_error_rate: f64,
    /// Fraction of the dictionary's correction bits used for correction
    /// (OpenCV's `errorCorrectionRate`).
    pub error_correction_rate: f64,
    /// Least difference between the mean white and black cell (grey levels).
    pub min_contrast: f64,
    /// Fraction of a cell's side ignored on each side when sampling bits.
    pub cell_margin: f64,
    /// Refine corners to sub-pixel accuracy.
    pub refine_corners: bool,
    /// With `refine_corners`, drop a candidate whose four edges cannot be
    /// fitted, or whose edge points do not lie on a straight line (at least
    /// 60 % of them within a pixel of it: an occluder cutting a corner or an
    /// edge bends the side), instead of keeping corners
    /// that are then off by up to a cell.
    pub require_refinement: bool,
    /// When a contour's polygon is not a convex quadrilateral, try its
    /// convex hull reduced to four corners: first by cutting off the
    /// smallest triangles (a spike), and if that does not decode, also by
    /// extending sides over cut-off corners. The candidate must pass the same
    /// refinement and dictionary checks. Used only with dictionaries whose
    /// codes a random pattern matches rarely (see [`Detector::uses_hull_fallback`]).
    pub hull_fallback: bool,
    /// Find markers whose outline is part of a larger one: a dark occluder
    /// joins the black border to the dark rim around the paper or to other
    /// dark regions, so the marker is no component of its own. Candidates
    /// are then any four consecutive polygon vertices of an outer border
    /// that gave no marker (and, with `hole_borders`, of hole borders),
    /// refined with a wider reach. Runs only where the hull fallback does
    /// (a dictionary random codes rarely match).
    pub merged_outlines: bool,
    /// With `merged_outlines`, also take the candidates from the borders of
    /// holes (light regions enclosed by one dark component: the paper margin
    /// when an occluder joins the marker to the dark rim around the paper).
    /// Off by default: on the development hard set it found 2 more of 228
    /// markers for about 18 % more instructions per frame.
    pub hole_borders: bool,
}

impl Default for DetectorParams {
    fn default() -> Self {
        Self {
            threshold_windows: vec![15],
            threshold_constant: 7.0,
            min_perimeter_rate: 0.03,
            max_perimeter_rate: 4.0,
            polygon_accuracy_rate: 0.03,
            polygon_retry_accuracy_rate: 0.06,
            min_corner_distance_rate: 0.05,
            min_distance_to_border: 3.0,
            max_border_error_rate: 0.2,
            error_correction_rate: 0.6,
            min_contrast: 20.0,
            cell_margin: 0.13,
            refine_corners: true,
            require_refinement: true,
            hull_fallback: true,
            merged_outlines: true,
            hole_borders: false,
        }
    }
}

impl DetectorParams {
    /// Checks every threshold for a usable value.
    pub fn validate(&self) -> Result<(), VisionError> {
        let bad =
            |field: &str, reason: &str| Err(VisionError::InvalidField { field: field.into(), reason: reason.into() });
        if self.threshold_windows.is_empty() || self.threshold_windows.iter().any(|&w| w < 3 || w % 2 == 0) {
            return bad("threshold_windows", "each window must be odd and at least 3");
        }
        let rates = [
            ("min_perimeter_rate", self.min_perimeter_rate),
            ("max_perimeter_rate", self.max_perimeter_rate),
            ("polygon_accuracy_rate", self.polygon_accuracy_rate),
            ("polygon_retry_accuracy_rate", self.polygon_retry_accuracy_rate),
            ("min_corner_distance_rate", self.min_corner_distance_rate),
            ("min_distance_to_border", self.min_distance_to_border),
            ("max_border_error_rate", self.max_border_error_rate),
            ("error_correction_rate", self.error_correction_rate),
            ("min_contrast", self.min_contrast),
            ("threshold_constant", self.threshold_constant),
        ];
        for (name, v) in rates {
            if !v.is_finite() || v < 0.0 {
                return bad(name, "must be a finite non-negative number");
            }
        }
        if !(0.0..0.5).contains(&self.cell_margin) {
            return bad("cell_margin", "must be in [0, 0.5)");
        }
        if self.error_correction_rate > 1.0 {
            return bad("error_correction_rate", "must be at most 1");
        }
        if self.min_perimeter_rate >= self.max_perimeter_rate {
            return bad("min_perimeter_rate", "must be below max_perimeter_rate");
        }
        Ok(())
    }
}

/// One detected marker.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Marker id in the dictionary.
    pub id: u32,
    /// Corners in pixels: printed top-left, top-right, bottom-right, bottom-left.
    pub corners: [[f64; 2]; 4],
    /// Inner bits that were wrong and corrected.
    pub bit_errors: u32,
}

/// Counts of what each stage kept, for tuning and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DetectStats {
    /// Components within the size limits.
    pub components: usize,
    /// Holes (light regions inside a dark component) within the size limits.
    pub holes: usize,
    /// Convex quadrilaterals passing the geometric filters.
    pub quads: usize,
    /// Quadrilaterals whose bits decoded to a marker.
    pub decoded: usize,
}

/// A detector for one dictionary with reusable buffers: after the first
/// frame of a given size, detection allocates only for its results.
#[derive(Debug, Clone)]
pub struct Detector {
    dictionary: Arc<Dictionary>,
    params: DetectorParams,
    threshold: ThresholdBuffers,
    dark: Vec<u8>,
    contours: ContourBuffers,
    components: Vec<Component>,
    contour: Vec<(i32, i32)>,
    stack: Vec<(usize, usize)>,
    keep: Vec<usize>,
    sorted_points: Vec<(i32, i32)>,
    hull: Vec<[f64; 2]>,
    holes: Vec<Component>,
    windows: Vec<[[f64; 2]; 4]>,
    refine: RefineBuffers,
    cells: Vec<f64>,
    sorted_cells: Vec<f64>,
    sharpened: Vec<f64>,
    /// `hull_fallback`, and the dictionary strong enough for it.
    hull_enabled: bool,
    /// `merged_outlines`, and the dictionary strong enough for it.
    merged_enabled: bool,
    /// What the last call found at each stage.
    pub stats: DetectStats,
}

impl Detector {
    /// A detector for a predefined dictionary with checked parameters.
    pub fn new(dictionary: DictionaryName, params: DetectorParams) -> Result<Self, VisionError> {
        Self::with_dictionary(Arc::new(dictionary.dictionary().clone()), params)
    }

    /// A detector for any dictionary (one read from a file, say) with checked parameters.
    pub fn with_dictionary(dictionary: Arc<Dictionary>, params: DetectorParams) -> Result<Self, VisionError> {
        params.validate()?;
        let max_errors = (f64::from(dictionary.max_correction_bits) * params.error_correction_rate).floor() as u32;
        let strong = false_match_chance(&dictionary, max_errors) <= MAX_HULL_FALSE_MATCH;
        let (hull_enabled, merged_enabled) = (params.hull_fallback && strong, params.merged_outlines && strong);
        Ok(Self {
            dictionary,
            params,
            threshold: ThresholdBuffers::default(),
            dark: Vec::new(),
            contours: ContourBuffers::default(),
            components: Vec::new(),
            contour: Vec::new(),
            stack: Vec::new(),
            keep: Vec::new(),
            sorted_points: Vec::new(),
            hull: Vec::new(),
            holes: Vec::new(),
            windows: Vec::new(),
            refine: RefineBuffers::default(),
            cells: Vec::new(),
            sorted_cells: Vec::new(),
            sharpened: Vec::new(),
            hull_enabled,
            merged_enabled,
            stats: DetectStats::default(),
        })
    }

    /// The dictionary markers are looked up in.
    pub fn dictionary(&self) -> &Dictionary {
        &self.dictionary
    }

    /// The detector's thresholds.
    pub fn params(&self) -> &DetectorParams {
        &self.params
    }

    /// Whether the hull fallback runs: asked for, and the dictionary's codes
    /// are far enough apart that a random pattern matches one with a chance
    /// of at most 1e-4.
    pub fn uses_hull_fallback(&self) -> bool {
        self.hull_enabled
    }

    /// Detects markers, sorted by id.
    pub fn detect(&mut self, image: &GrayImage) -> Vec<Detection> {
        self.stats = DetectStats::default();
        let mut found: Vec<(f64, Detection)> = Vec::new();
        if image.width < 8 || image.height < 8 {
            return Vec::new();
        }
        let longest = image.width.max(image.height) as f64;
        let min_perimeter = (self.params.min_perimeter_rate * longest).max(16.0);
        let max_perimeter = self.params.max_perimeter_rate * longest;
        for pass in 0..self.params.threshold_windows.len() {
            let window = self.params.threshold_windows[pass];
            adaptive_threshold(image, window / 2, self.params.threshold_constant, &mut self.threshold, &mut self.dark);
            // A quadrilateral's bounding box side is at least a quarter of its
            // perimeter divided by √2; at most half of it.
            let min_extent = (min_perimeter / (4.0 * std::f64::consts::SQRT_2)).floor() as u32;
            let max_extent = (max_perimeter / 2.0).ceil() as u32;
            contour::components(
                &self.dark,
                image.width,
                image.height,
                min_extent,
                max_extent,
                &mut self.contours,
                &mut self.components,
            );
            self.stats.components += self.components.len();
            for ci in 0..self.components.len() {
                let start = self.components[ci].start;
                if !contour::trace_outer(
                    &self.dark,
                    image.width,
                    image.height,
                    start,
                    max_perimeter as usize + 8,
                    &mut self.contour,
                ) {
                    continue;
                }
                let length = self.contour.len() as f64;
                if length < min_perimeter || length > max_perimeter {
                    continue;
                }
                let mut decoded = None;
                if let Some((quad, from_hull)) = self.quad_from_contour(image, length) {
                    self.stats.quads += 1;
                    decoded = self.decode(image, &quad, false);
                    if decoded.is_none() && from_hull {
                        // The hull again, now with cut-off corners restored.
                        decoded = self.hull_quad(image, length, true).and_then(|q| self.decode(image, &q, false));
                    }
                }
                if let Some((perimeter, det)) = decoded {
                    self.stats.decoded += 1;
                    found.push((perimeter, det));
                } else if self.merged_enabled && self.keep.len() > 4 {
                    // A marker joined to other dark pixels: its corners are
                    // four consecutive vertices of the larger outline.
                    self.decode_windows(image, min_perimeter, max_perimeter, &mut found);
                }
            }
            if self.merged_enabled && self.params.hole_borders {
                self.hole_candidates(image, min_perimeter, max_perimeter, &mut found);
            }
        }
        resolve_overlaps(found)
    }

    /// Candidates from the borders of holes (light regions enclosed by one
    /// dark component). A marker whose black border a dark occluder joins to
    /// the dark rim around its paper is no component of its own: its outline
    /// is part of the border of the hole that the white paper margin makes.
    /// Holes inside a marker already found are skipped.
    fn hole_candidates(
        &mut self,
        image: &GrayImage,
        min_perimeter: f64,
        max_perimeter: f64,
        found: &mut Vec<(f64, Detection)>,
    ) {
        let min_extent = (min_perimeter / (4.0 * std::f64::consts::SQRT_2)).floor() as u32;
        let max_extent = (max_perimeter / 2.0).ceil() as u32;
        contour::holes(image.width, image.height, min_extent, max_extent, &mut self.contours, &mut self.holes);
        self.stats.holes += self.holes.len();
        for hi in 0..self.holes.len() {
            let hole = self.holes[hi];
            let c = [0.5 * f64::from(hole.min_x + hole.max_x), 0.5 * f64::from(hole.min_y + hole.max_y)];
            if found.iter().any(|(_, d)| {
                inside(&d.corners, c) || inside(&[d.corners[3], d.corners[2], d.corners[1], d.corners[0]], c)
            }) {
                continue;
            }
            let start = (hole.start.0 - 1, hole.start.1);
            let traced = contour::trace_border(
                &self.dark,
                image.width,
                image.height,
                start,
                contour::EAST,
                2 * max_perimeter as usize + 8,
                &mut self.contour,
            );
            let length = self.contour.len() as f64;
            if !traced || length < min_perimeter {
                continue;
            }
            // The tolerance from the hole's size, not its border's length: the
            // border runs around the paper margin and along the occluder too.
            let box_sum = f64::from(hole.max_x - hole.min_x + hole.max_y - hole.min_y + 2);
            let epsilon = self.params.polygon_accuracy_rate * box_sum.min(length);
            contour::approx_polygon(&self.contour, epsilon, &mut self.stack, &mut self.keep);
            self.decode_windows(image, min_perimeter, max_perimeter, found);
        }
    }

    /// Tries every four consecutive vertices of the current polygon
    /// (`self.keep` on `self.contour`, either winding) as a marker's corners:
    /// the quadrilateral must be convex, within the perimeter limits, with
    /// sides of at least `min_corner_distance_rate` of its perimeter, and
    /// then decode. Pushes what decodes into `found`.
    fn decode_windows(
        &mut self,
        image: &GrayImage,
        min_perimeter: f64,
        max_perimeter: f64,
        found: &mut Vec<(f64, Detection)>,
    ) {
        let m = self.keep.len();
        if m < 4 {
            return;
        }
        self.windows.clear();
        for i in 0..m {
            let mut quad = [[0.0; 2]; 4];
            for (k, q) in quad.iter_mut().enumerate() {
                let p = self.contour[self.keep[(i + k) % m]];
                *q = [f64::from(p.0), f64::from(p.1)];
            }
            let signed = (0..4).map(|k| contour_cross(quad[k], quad[(k + 1) % 4])).sum::<f64>();
            if signed < 0.0 {
                quad.reverse();
            }
            let perimeter = quad_perimeter(&quad);
            if perimeter < min_perimeter
                || perimeter > max_perimeter
                || !self.quad_passes(image, &quad, perimeter)
                || !self.sides_dark_inside(image, &quad, perimeter)
            {
                continue;
            }
            self.windows.push(quad);
        }
        for wi in 0..self.windows.len() {
            let quad = self.windows[wi];
            self.stats.quads += 1;
            let dec = self.decode(image, &quad, true);
            if let Some((perimeter, det)) = dec {
                self.stats.decoded += 1;
                found.push((perimeter, det));
            }
        }
    }

    /// Polygon approximation and the geometric filters; true when the
    /// quadrilateral comes from the hull fallback.
    fn quad_from_contour(&mut self, image: &GrayImage, length: f64) -> Option<([[f64; 2]; 4], bool)> {
        let epsilon = self.params.polygon_accuracy_rate * length;
        contour::approx_polygon(&self.contour, epsilon, &mut self.stack, &mut self.keep);
        let retry = self.params.polygon_retry_accuracy_rate * length;
        if (5..=6).contains(&self.keep.len()) && retry > epsilon {
            contour::approx_polygon(&self.contour, retry, &mut self.stack, &mut self.keep);
        }
        // A marker seen steeply along a diagonal is a thin rhombus: its two
        // obtuse corners lie within the tolerance of the long diagonal, and
        // the polygon collapses to two or three vertices. Shrink the
        // tolerance by 0.7 at a time until four appear (not below
        // THIN_MIN_EPSILON_PX), and take them only if exactly four and the
        // contour runs along them (no hull fallback for such thin outlines).
        let mut thin = false;
        let mut finer = epsilon;
        while self.keep.len() < 4 && finer > THIN_MIN_EPSILON_PX {
            finer = (0.7 * finer).max(THIN_MIN_EPSILON_PX);
            contour::approx_polygon(&self.contour, finer, &mut self.stack, &mut self.keep);
            thin = true;
        }
        let mut quad = [[0.0; 2]; 4];
        if self.keep.len() == 4 {
            for (q, &i) in quad.iter_mut().zip(&self.keep) {
                let p = self.contour[i];
                *q = [f64::from(p.0), f64::from(p.1)];
            }
            if self.quad_passes(image, &quad, length)
                && (!thin || contour::side_coverage(&self.contour, &quad, 0.0, 1.0) >= MIN_HULL_SIDE_COVERAGE)
            {
                return Some((quad, false));
            }
        }
        if !self.hull_enabled || thin {
            return None;
        }
        self.hull_quad(image, length, false).map(|q| (q, true))
    }

    /// The convex hull of the polygon's vertices (within the tolerance of the
    /// contour's hull, and a few points instead of the whole contour),
    /// reduced to a quadrilateral that passes the geometric filters.
    fn hull_quad(&mut self, image: &GrayImage, length: f64, extend_sides: bool) -> Option<[[f64; 2]; 4]> {
        self.sorted_points.clear();
        self.sorted_points.extend(self.keep.iter().map(|&i| self.contour[i]));
        contour::convex_hull(&mut self.sorted_points, &mut self.hull);
        let (quad, changed) = contour::reduce_to_quad(&mut self.hull, extend_sides)?;
        let area = 0.5 * (0..4).map(|k| contour_cross(quad[k], quad[(k + 1) % 4])).sum::<f64>();
        (changed <= MAX_HULL_AREA_CHANGE * area
            && self.quad_passes(image, &quad, length)
            && contour::side_coverage(&self.contour, &quad, 0.01, 1.5) >= MIN_HULL_SIDE_COVERAGE)
            .then_some(quad)
    }

    /// A cheap test before refinement: at a third and two thirds along each
    /// side, half a cell inside (the black border) is darker than half a
    /// cell outside (the white margin) by `min_contrast`, at seven of the
    /// eight places (an occluder may cross one).
    fn sides_dark_inside(&self, image: &GrayImage, quad: &[[f64; 2]; 4], perimeter: f64) -> bool {
        let half_cell = 0.5 * perimeter / (4.0 * (self.dictionary.marker_size + 2) as f64);
        let mut failed = 0;
        for k in 0..4 {
            let (a, b) = (quad[k], quad[(k + 1) % 4]);
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt().max(1e-9);
            // Outward normal of a clockwise (on screen) side.
            let n = [(b[1] - a[1]) / len, -(b[0] - a[0]) / len];
            for t in [1.0 / 3.0, 2.0 / 3.0] {
                let m = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                let inner = image.sample(m[0] - half_cell * n[0], m[1] - half_cell * n[1]);
                let outer = image.sample(m[0] + half_cell * n[0], m[1] + half_cell * n[1]);
                if outer - inner < self.params.min_contrast {
                    failed += 1;
                    if failed > 1 {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// Convex, clockwise, long enough sides, away from the image border.
    fn quad_passes(&self, image: &GrayImage, quad: &[[f64; 2]; 4], length: f64) -> bool {
        // Convex and clockwise on screen (y down): every turn has a positive cross product.
        for k in 0..4 {
            let (a, b, c) = (quad[k], quad[(k + 1) % 4], quad[(k + 2) % 4]);
            let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
            if cross <= 0.0 {
                return false;
            }
        }
        let min_side = self.params.min_corner_distance_rate * length;
        for k in 0..4 {
            let (a, b) = (quad[k], quad[(k + 1) % 4]);
            if ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() < min_side {
                return false;
            }
        }
        let border = self.params.min_distance_to_border;
        let (w, h) = ((image.width - 1) as f64, (image.height - 1) as f64);
        !quad.iter().any(|p| p[0] < border || p[1] < border || p[0] > w - border || p[1] > h - border)
    }

    /// Refinement, bit sampling and lookup. Returns the perimeter and the detection.
    fn decode(&mut self, image: &GrayImage, quad: &[[f64; 2]; 4], rough: bool) -> Option<(f64, Detection)> {
        let n = self.dictionary.marker_size;
        let cells_per_side = n + 2;
        let perimeter: f64 = (0..4)
            .map(|k| {
                let (a, b) = (quad[k], quad[(k + 1) % 4]);
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
            })
            .sum();
        let cell_px = perimeter / (4.0 * cells_per_side as f64);
        if self.params.refine_corners && !rough && !self.plausible(image, quad, cells_per_side) {
            return None;
        }
        let corners = if self.params.refine_corners {
            let min_on_edge = if self.params.require_refinement { MIN_ON_EDGE } else { 0.0 };
            let refined = refine::refine_corners(
                image,
                quad,
                cell_px,
                self.params.min_contrast * 0.5,
                min_on_edge,
                rough,
                &mut self.refine,
            );
            match refined {
                Some(refined) => refined,
                None if self.params.require_refinement => return None,
                None => *quad,
            }
        } else {
            *quad
        };
        let s = cells_per_side as f64;
        let grid = [[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]];
        let h = homography::from_four_points(&grid, &corners)?;
        // Cell means over a small sample grid inside each cell.
        let per_cell = ((cell_px * (1.0 - 2.0 * self.params.cell_margin)).round() as usize).clamp(1, 4);
        let span = 1.0 - 2.0 * self.params.cell_margin;
        self.cells.clear();
        for row in 0..cells_per_side {
            for col in 0..cells_per_side {
                let mut sum = 0.0;
                for a in 0..per_cell {
                    for b in 0..per_cell {
                        let gx = col as f64 + self.params.cell_margin + span * (b as f64 + 0.5) / per_cell as f64;
                        let gy = row as f64 + self.params.cell_margin + span * (a as f64 + 0.5) / per_cell as f64;
                        let p = homography::apply(&h, [gx, gy]);
                        sum += image.sample(p[0], p[1]);
                    }
                }
                self.cells.push(sum / (per_cell * per_cell) as f64);
            }
        }
        let max_errors =
            (f64::from(self.dictionary.max_correction_bits) * self.params.error_correction_rate).floor() as u32;
        // As read, and if that gives no marker, with the cells sharpened
        // against the blur that mixes each with its neighbours; the second
        // reading may correct one bit fewer.
        let found =
            match self.read_code(cells_per_side, 0.0).and_then(|code| self.dictionary.identify(code, max_errors)) {
                Some(found) => found,
                None => self
                    .read_code(cells_per_side, SHARPEN)
                    .and_then(|code| self.dictionary.identify(code, max_errors.saturating_sub(1)))?,
            };
        let r = found.rotation as usize;
        let ordered = [corners[r % 4], corners[(r + 1) % 4], corners[(r + 2) % 4], corners[(r + 3) % 4]];
        Some((perimeter, Detection { id: found.id, corners: ordered, bit_errors: found.bit_errors }))
    }

    /// A cheap test before the refinement: the cell centres sampled on the
    /// unrefined quadrilateral must split into a dark and a light class at
    /// least `min_contrast / 2` apart, with at most half of the border cells
    /// light. A filled dark rectangle, a uniform blob or a light region in a
    /// dark frame fails; a marker passes even with its corners a pixel off.
    fn plausible(&mut self, image: &GrayImage, quad: &[[f64; 2]; 4], cells_per_side: usize) -> bool {
        let s = cells_per_side as f64;
        let grid = [[0.0, 0.0], [s, 0.0], [s, s], [0.0, s]];
        let Some(h) = homography::from_four_points(&grid, quad) else {
            return false;
        };
        self.cells.clear();
        for row in 0..cells_per_side {
            for col in 0..cells_per_side {
                let p = homography::apply(&h, [col as f64 + 0.5, row as f64 + 0.5]);
                self.cells.push(image.sample(p[0], p[1]));
            }
        }
        let Some(threshold) = two_class_threshold(&self.cells, &mut self.sorted_cells) else {
            return false;
        };
        let (dark_mean, light_mean) = class_means(&self.cells, threshold);
        if light_mean - dark_mean < 0.5 * self.params.min_contrast {
            return false;
        }
        let n = cells_per_side;
        let border_light = (0..n * n)
            .filter(|&i| {
                let (row, col) = (i / n, i % n);
                (row == 0 || col == 0 || row == n - 1 || col == n - 1) && self.cells[i] > threshold
            })
            .count();
        2 * border_light <= 4 * (n - 1)
    }

    /// The inner code from the cell means: a two-class threshold of the
    /// cells, enough contrast, and a mostly black border. With `alpha > 0`,
    /// each cell is first pushed away from the mean of its four neighbours
    /// in the grid (`cell + alpha · (cell − neighbours)`; see [`SHARPEN`]).
    fn read_code(&mut self, cells_per_side: usize, alpha: f64) -> Option<u64> {
        let n = cells_per_side;
        let values: &[f64] = if alpha > 0.0 {
            self.sharpened.clear();
            for row in 0..n {
                for col in 0..n {
                    let v = self.cells[row * n + col];
                    let (mut sum, mut count) = (0.0, 0.0);
                    for (dr, dc) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                        let (r, c) = (row as i64 + dr, col as i64 + dc);
                        if (0..n as i64).contains(&r) && (0..n as i64).contains(&c) {
                            sum += self.cells[r as usize * n + c as usize];
                            count += 1.0;
                        }
                    }
                    self.sharpened.push(v + alpha * (v - sum / count));
                }
            }
            &self.sharpened
        } else {
            &self.cells
        };
        let threshold = two_class_threshold(values, &mut self.sorted_cells)?;
        let (dark_mean, light_mean) = class_means(values, threshold);
        // Sharpening stretches the levels by about 1 + alpha.
        if (light_mean - dark_mean) / (1.0 + alpha) < self.params.min_contrast {
            return None;
        }
        let mut border_white = 0usize;
        let mut code = 0u64;
        for row in 0..n {
            for col in 0..n {
                let white = values[row * n + col] > threshold;
                let on_border = row == 0 || col == 0 || row == n - 1 || col == n - 1;
                if on_border {
                    border_white += usize::from(white);
                } else {
                    code = (code << 1) | u64::from(white);
                }
            }
        }
        let border_cells = 4 * (n - 1);
        (border_white as f64 <= self.params.max_border_error_rate * border_cells as f64).then_some(code)
    }
}

/// The chance that a uniformly random code of the dictionary's size lies
/// within `max_errors` bits of one of its markers in one of four rotations.
fn false_match_chance(dictionary: &Dictionary, max_errors: u32) -> f64 {
    let bits = (dictionary.marker_size * dictionary.marker_size) as u32;
    // Σ_{k ≤ max_errors} C(bits, k)
    let (mut ball, mut term) = (0.0, 1.0);
    for k in 0..=max_errors.min(bits) {
        ball += term;
        term *= f64::from(bits - k) / f64::from(k + 1);
    }
    (4 * dictionary.len()) as f64 * ball / 2f64.powi(bits as i32)
}

/// The sum of the four side lengths.
fn quad_perimeter(quad: &[[f64; 2]; 4]) -> f64 {
    (0..4)
        .map(|k| ((quad[k][0] - quad[(k + 1) % 4][0]).powi(2) + (quad[k][1] - quad[(k + 1) % 4][1]).powi(2)).sqrt())
        .sum()
}

/// The cross product `a × b`, a term of the shoelace area.
fn contour_cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Otsu's threshold over a small set of values (the cell means); `sorted`
/// is a reusable buffer.
fn two_class_threshold(values: &[f64], sorted: &mut Vec<f64>) -> Option<f64> {
    sorted.clear();
    sorted.extend_from_slice(values);
    sorted.sort_unstable_by(f64::total_cmp);
    let n = sorted.len();
    let total: f64 = sorted.iter().sum();
    let mut best = (f64::NEG_INFINITY, None);
    let mut left_sum = 0.0;
    for k in 1..n {
        left_sum += sorted[k - 1];
        if sorted[k] - sorted[k - 1] <= 0.0 {
            continue;
        }
        let (wl, wr) = (k as f64, (n - k) as f64);
        let (ml, mr) = (left_sum / wl, (total - left_sum) / wr);
        let between = wl * wr * (ml - mr).powi(2);
        if between > best.0 {
            best = (between, Some(0.5 * (sorted[k - 1] + sorted[k])));
        }
    }
    best.1
}

fn class_means(values: &[f64], threshold: f64) -> (f64, f64) {
    let (mut dark, mut nd, mut light, mut nl) = (0.0, 0usize, 0.0, 0usize);
    for &v in values {
        if v > threshold {
            light += v;
            nl += 1;
        } else {
            dark += v;
            nd += 1;
        }
    }
    (dark / nd.max(1) as f64, light / nl.max(1) as f64)
}

fn inside(quad: &[[f64; 2]; 4], p: [f64; 2]) -> bool {
    (0..4).all(|k| {
        let (a, b) = (quad[k], quad[(k + 1) % 4]);
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0
    })
}

fn centre(quad: &[[f64; 2]; 4]) -> [f64; 2] {
    [quad.iter().map(|p| p[0]).sum::<f64>() / 4.0, quad.iter().map(|p| p[1]).sum::<f64>() / 4.0]
}

/// Keeps the larger of two detections when one's centre lies in the other
/// (the same marker found by two threshold passes, or a quad inside a marker).
fn resolve_overlaps(mut found: Vec<(f64, Detection)>) -> Vec<Detection> {
    found.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut kept: Vec<Detection> = Vec::with_capacity(found.len());
    for (_, det) in found {
        let c = centre(&det.corners);
        let clockwise = |q: &[[f64; 2]; 4]| {
            // Corners are in printed order, which is clockwise on screen
            // unless the marker is seen mirrored; test both windings.
            inside(q, c) || inside(&[q[3], q[2], q[1], q[0]], c)
        };
        if kept.iter().any(|k| clockwise(&k.corners)) {
            continue;
        }
        kept.push(det);
    }
    kept.sort_by_key(|d| d.id);
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dark 26 × 26 square with its top-right corner cut by a 45° chamfer
    /// of `cut` pixels, as blur and thresholding round a small marker's corner.
    fn chamfered_square(cut: i32) -> (GrayImage, Vec<u8>) {
        let (w, h) = (60usize, 60usize);
        let mut dark = vec![0u8; w * h];
        for y in 15..41i32 {
            for x in 15..41i32 {
                // Pixels less than `cut` (L1) from the corner (40, 15) are cut away.
                dark[y as usize * w + x as usize] = u8::from((40 - x) + (y - 15) >= cut);
            }
        }
        (GrayImage::filled(w, h, 128), dark)
    }

    /// The quadrilateral of the first component and whether it came from the hull.
    fn quad_of(detector: &mut Detector, image: &GrayImage, dark: &[u8]) -> Option<([[f64; 2]; 4], bool)> {
        let start =
            (0..dark.len()).find(|&i| dark[i] != 0).map(|i| ((i % image.width) as i32, (i / image.width) as i32));
        assert!(contour::trace_outer(dark, image.width, image.height, start?, 1000, &mut detector.contour));
        let length = detector.contour.len() as f64;
        detector.quad_from_contour(image, length)
    }

    #[test]
    fn a_thin_rhombus_whose_polygon_collapses_is_retried_with_a_finer_tolerance() {
        // A rhombus 60 px long and 6 px across (its diagonals), as a marker
        // seen steeply along a diagonal: the obtuse corners lie 3 px from
        // the long diagonal, within the first tolerance (3 % of the contour).
        let (w, h) = (80usize, 60usize);
        let truth = [[10.0, 30.0], [40.0, 27.0], [70.0, 30.0], [40.0, 33.0]];
        let mut dark = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = ((x as f64 - 40.0).abs() / 30.0, (y as f64 - 30.0).abs() / 3.0);
                dark[y * w + x] = u8::from(dx + dy <= 1.0);
            }
        }
        let image = GrayImage::filled(w, h, 128);
        let mut detector = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).expect("detector");
        let (quad, from_hull) = quad_of(&mut detector, &image, &dark).expect("a quadrilateral");
        assert!(!from_hull);
        for t in truth {
            let nearest = quad.iter().map(|q| (q[0] - t[0]).hypot(q[1] - t[1])).fold(f64::INFINITY, f64::min);
            assert!(nearest < 1.5, "{quad:?}");
        }
        // At the first tolerance alone the polygon has fewer than four vertices.
        let length = detector.contour.len() as f64;
        contour::approx_polygon(&detector.contour, 0.03 * length, &mut detector.stack, &mut detector.keep);
        assert!(detector.keep.len() < 4, "{} vertices", detector.keep.len());
        // A bar 60 × 3 px collapses too, and the finer polygon finds its
        // four corners, but its short sides are under the least side
        // (5 % of the perimeter): no candidate.
        let mut bar = vec![0u8; w * h];
        for y in 29..32 {
            for x in 10..70 {
                bar[y * w + x] = 1;
            }
        }
        assert!(quad_of(&mut detector, &image, &bar).is_none());
    }

    #[test]
    fn a_rounded_corner_becomes_a_quadrilateral_only_with_the_coarser_retry() {
        let (image, dark) = chamfered_square(4);
        let mut without = Detector::new(
            DictionaryName::Dict6x6_100,
            DetectorParams { polygon_retry_accuracy_rate: 0.0, hull_fallback: false, ..DetectorParams::default() },
        )
        .unwrap();
        assert!(quad_of(&mut without, &image, &dark).is_none(), "the fine tolerance keeps the chamfer as a side");
        assert_eq!(without.keep.len(), 5);
        let no_hull = DetectorParams { hull_fallback: false, ..DetectorParams::default() };
        let mut with = Detector::new(DictionaryName::Dict6x6_100, no_hull).unwrap();
        let (quad, from_hull) = quad_of(&mut with, &image, &dark).expect("a quadrilateral");
        assert!(!from_hull);
        // Three corners exact, the cut one at an end of the chamfer.
        for (corner, want) in quad.iter().zip([[15.0, 15.0], [40.0, 15.0], [40.0, 40.0], [15.0, 40.0]]) {
            let err = ((corner[0] - want[0]).powi(2) + (corner[1] - want[1]).powi(2)).sqrt();
            assert!(err <= 4.0 + 1e-9, "{quad:?}");
        }
        // A large cut is a real fifth side: no quadrilateral from the polygon.
        let (image, dark) = chamfered_square(12);
        assert!(quad_of(&mut with, &image, &dark).is_none());
        // Nor from the hull: reducing it would change too much of the area.
        let mut fallback = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).unwrap();
        assert!(quad_of(&mut fallback, &image, &dark).is_none());
        // A small cut the hull fallback does restore.
        let (image, dark) = chamfered_square(3);
        let (_, from_hull) = quad_of(&mut fallback, &image, &dark).expect("a quadrilateral");
        assert!(!from_hull, "the polygon retry handles a small cut first");
    }

    #[test]
    fn the_hull_fallback_runs_only_with_a_dictionary_random_codes_rarely_match() {
        let strong = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).unwrap();
        assert!(strong.uses_hull_fallback());
        let weak = Detector::new(DictionaryName::Dict4x4_50, DetectorParams::default()).unwrap();
        assert!(!weak.uses_hull_fallback());
        let off = DetectorParams { hull_fallback: false, ..DetectorParams::default() };
        assert!(!Detector::new(DictionaryName::Dict6x6_100, off).unwrap().uses_hull_fallback());
        // 400 codes, balls of 1 + 36 + 630 + 7140 codes, in 2^36.
        let chance = false_match_chance(DictionaryName::Dict6x6_100.dictionary(), 3);
        assert!((chance - 400.0 * 7807.0 / 2f64.powi(36)).abs() < 1e-12, "{chance}");
    }

    /// The 8 × 8 cell means of marker `id` (black border) blurred on the
    /// grid: each cell keeps `1 − 4β` of its level and takes β from each of
    /// its four neighbours (black beyond the grid's edge is the border's
    /// own black), black 40 and white 200.
    fn blurred_cells(id: u32, beta: f64) -> Vec<f64> {
        let bits = DictionaryName::Dict6x6_100.dictionary().bits(id).unwrap();
        let n = 8usize;
        let level = |r: i64, c: i64| {
            let inner = (1..7).contains(&r) && (1..7).contains(&c);
            if inner && bits[r as usize - 1][c as usize - 1] { 200.0 } else { 40.0 }
        };
        let mut cells = Vec::new();
        for r in 0..n as i64 {
            for c in 0..n as i64 {
                let around = level(r - 1, c) + level(r + 1, c) + level(r, c - 1) + level(r, c + 1);
                cells.push((1.0 - 4.0 * beta) * level(r, c) + beta * around);
            }
        }
        cells
    }

    #[test]
    fn cells_blur_flips_are_read_right_only_by_the_sharpened_reading() {
        let mut detector = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).unwrap();
        let dict = DictionaryName::Dict6x6_100.dictionary().clone();
        let mut flipped_plain = 0;
        for id in 0..100 {
            // Light blur: both readings give the marker.
            detector.cells = blurred_cells(id, 0.05);
            for alpha in [0.0, SHARPEN] {
                let code = detector.read_code(8, alpha).expect("a black border");
                assert_eq!(dict.identify(code, 0).map(|f| f.id), Some(id), "id {id}, alpha {alpha}");
            }
            // Heavy blur (an eighth from each neighbour): the plain reading
            // flips more cells than the correction takes on some markers;
            // the sharpened one reads every bit right on all.
            detector.cells = blurred_cells(id, 0.125);
            let sharpened = detector.read_code(8, SHARPEN).expect("a black border");
            assert_eq!(dict.identify(sharpened, 0).map(|f| f.id), Some(id), "id {id} sharpened");
            let plain = detector.read_code(8, 0.0);
            flipped_plain += usize::from(plain.is_none_or(|code| dict.identify(code, 3).map(|f| f.id) != Some(id)));
        }
        // 22 of the 100 have more than three bits wrong in the plain reading.
        assert!(flipped_plain >= 15, "the plain reading should fail on many markers: {flipped_plain} of 100");
        // A grid without contrast is no code in either reading.
        detector.cells = vec![100.0; 64];
        detector.cells[27] = 110.0;
        assert!(detector.read_code(8, 0.0).is_none() && detector.read_code(8, SHARPEN).is_none());
    }

    #[test]
    fn a_filled_dark_quadrilateral_is_implausible_and_a_marker_with_corners_a_pixel_off_is_not() {
        let cam = crate::CameraModel::ideal(320, 240, 60f64.to_radians());
        let marker = crate::render::SceneMarker {
            id: 12,
            side: 0.067,
            camera_from_marker: nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(0.0, 0.0, 0.5),
                nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), std::f64::consts::PI + 0.3),
            ),
            margin_cells: 1.0,
        };
        let dict = DictionaryName::Dict6x6_100.dictionary();
        let options = crate::render::RenderOptions::default();
        let img = crate::render::render_scene(&cam, dict, std::slice::from_ref(&marker), &options).unwrap();
        let truth = crate::render::projected_corners(&cam, &marker).unwrap();
        let mut detector = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).unwrap();
        // Corners pulled a pixel towards the centre, as contour pixels are.
        let c = centre(&truth);
        let inset = truth.map(|p| {
            let (dx, dy) = (c[0] - p[0], c[1] - p[1]);
            let d = (dx * dx + dy * dy).sqrt();
            [p[0] + dx / d, p[1] + dy / d]
        });
        assert!(detector.plausible(&img, &inset, 8));
        assert!(detector.decode(&img, &inset, false).is_some_and(|(_, d)| d.id == 12));
        // The same quadrilateral over a filled dark square, and over plain paper.
        let mut filled = GrayImage::filled(320, 240, 200);
        let mut paper = filled.clone();
        for y in 0..240 {
            for x in 0..320 {
                if inside(&truth, [x as f64, y as f64]) {
                    filled.data[y * 320 + x] = 30;
                }
            }
        }
        assert!(!detector.plausible(&filled, &inset, 8));
        paper.data[120 * 320 + 160] = 0;
        assert!(!detector.plausible(&paper, &inset, 8));
    }
}
