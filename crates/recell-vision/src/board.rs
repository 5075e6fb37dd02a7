//! Marker boards as OpenCV defines them: `aruco::GridBoard` and
//! `aruco::CharucoBoard` (with its legacy pattern flag), read from TOML,
//! drawn as images or SVG, and their pose from all visible markers at once.
//!
//! ```toml
//! # cv2.aruco.CharucoBoard((5, 7), 0.04, 0.02, DICT_6X6_250)
//! type = "charuco"
//! columns = 5             # squares along x (OpenCV's size.width)
//! rows = 7                # squares along y
//! square_length = 0.04    # metres
//! marker_length = 0.02    # metres
//! dictionary = "6x6_250"  # a predefined name, or an OpenCV dictionary file
//! first_id = 0            # ids first_id, first_id + 1, … row by row
//! legacy_pattern = false  # OpenCV < 4.6 layout (differs for an even row count)
//! ```
//!
//! A grid board has `type = "grid"`, `columns`/`rows` count markers, and
//! `marker_separation` (metres) replaces `square_length`.
//!
//! The board frame is OpenCV's: origin at the printed top-left corner of the
//! board, x along the columns, y down the rows, z into the board. Marker
//! corners and ChArUco corners are where OpenCV's `getObjPoints` and
//! `getChessboardCorners` put them.

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use recell_core::limits::{Range, check_count};
use serde::Deserialize;

use crate::detect::Detection;
use crate::dictionary::Dictionary;
use crate::map::{MapMarker, MapPose, MapPoseParams, estimate_markers_pose};
use crate::render::{RenderOptions, apply_noise, gaussian_blur, light, marker_cells, sub_sample};
use crate::{CameraModel, GrayImage, VisionError};

/// Which board.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoardKind {
    /// Markers in a grid, `separation` metres apart (`aruco::GridBoard`).
    Grid {
        /// Gap between neighbouring markers, metres.
        separation: f64,
    },
    /// A chessboard with a marker in each white square (`aruco::CharucoBoard`).
    Charuco {
        /// Side of a chessboard square, metres.
        square_length: f64,
        /// OpenCV's `setLegacyPattern(true)`: with an even number of rows the
        /// top-left square is white (the layout before OpenCV 4.6).
        legacy_pattern: bool,
    },
}

/// A board file's contents, before its dictionary is resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardSpec {
    /// Grid or ChArUco, with the kind's own lengths.
    pub kind: BoardKind,
    /// Markers (grid) or squares (ChArUco) along x.
    pub columns: usize,
    /// Markers (grid) or squares (ChArUco) along y.
    pub rows: usize,
    /// Side of a marker's black square, metres.
    pub marker_length: f64,
    /// Id of the first marker.
    pub first_id: u32,
    /// The dictionary as the file names it (a predefined name or a file path).
    pub dictionary: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoardFile {
    #[serde(rename = "type")]
    kind: String,
    columns: usize,
    rows: usize,
    marker_length: f64,
    square_length: Option<f64>,
    marker_separation: Option<f64>,
    dictionary: String,
    #[serde(default)]
    first_id: u32,
    #[serde(default)]
    legacy_pattern: bool,
}

fn invalid(field: &str, reason: impl Into<String>) -> VisionError {
    VisionError::InvalidField { field: field.into(), reason: reason.into() }
}

/// A board's lengths (markers, squares, separations), m: up to 10 m.
pub const BOARD_LENGTH_M: Range = Range::above(0.0, 10.0, "m");

/// The most columns, and the most rows, of a board.
pub const MAX_BOARD_SIDE: u64 = 1000;

/// The most squares (ChArUco) or markers (grid) of a board: more than any
/// dictionary holds markers, and a bound on the work of laying it out.
pub const MAX_BOARD_CELLS: u64 = 10_000;

fn positive(field: &str, v: f64) -> Result<f64, VisionError> {
    BOARD_LENGTH_M.check(field, v).map_err(|e| invalid(field, e.to_string()))
}

impl BoardSpec {
    /// Parses and checks a board file (see the module docs).
    pub fn from_toml_str(text: &str) -> Result<Self, VisionError> {
        let f: BoardFile =
            toml::from_str(text).map_err(|e| VisionError::Parse { what: "board", reason: e.to_string() })?;
        let marker_length = positive("marker_length", f.marker_length)?;
        let kind = match f.kind.as_str() {
            "grid" => {
                if f.square_length.is_some() || f.legacy_pattern {
                    return Err(invalid(
                        "square_length",
                        "a grid board has marker_separation, not square_length or legacy_pattern",
                    ));
                }
                let separation =
                    f.marker_separation.ok_or_else(|| invalid("marker_separation", "missing (grid board)"))?;
                Range::closed(0.0, 10.0, "m")
                    .check("marker_separation", separation)
                    .map_err(|e| invalid("marker_separation", e.to_string()))?;
                BoardKind::Grid { separation }
            }
            "charuco" => {
                if f.marker_separation.is_some() {
                    return Err(invalid(
                        "marker_separation",
                        "a ChArUco board has square_length, not marker_separation",
                    ));
                }
                let square = positive(
                    "square_length",
                    f.square_length.ok_or_else(|| invalid("square_length", "missing (ChArUco board)"))?,
                )?;
                if marker_length >= square {
                    return Err(invalid(
                        "marker_length",
                        format!("{marker_length} m must be smaller than square_length {square} m"),
                    ));
                }
                if f.columns < 2 || f.rows < 2 {
                    return Err(invalid("columns", "a ChArUco board needs at least 2 x 2 squares"));
                }
                BoardKind::Charuco { square_length: square, legacy_pattern: f.legacy_pattern }
            }
            other => return Err(invalid("type", format!("'{other}', expected \"grid\" or \"charuco\""))),
        };
        if f.columns == 0 || f.rows == 0 {
            return Err(invalid("columns", "columns and rows must be at least 1"));
        }
        for (field, n) in [("columns", f.columns), ("rows", f.rows)] {
            check_count(field, n as u64, 1, MAX_BOARD_SIDE, None).map_err(|e| invalid(field, e.to_string()))?;
        }
        check_count("columns × rows", (f.columns * f.rows) as u64, 1, MAX_BOARD_CELLS, None)
            .map_err(|e| invalid("columns", e.to_string()))?;
        Ok(Self {
            kind,
            columns: f.columns,
            rows: f.rows,
            marker_length,
            first_id: f.first_id,
            dictionary: f.dictionary,
        })
    }
}

/// A board with its dictionary and its markers' poses in the board frame.
#[derive(Debug, Clone)]
pub struct Board {
    /// What the board is.
    pub spec: BoardSpec,
    /// The markers' dictionary.
    pub dictionary: Arc<Dictionary>,
    /// Each marker's id, side and pose `board_from_marker` (stored in the
    /// map type's `pack_from_marker` field).
    markers: Vec<MapMarker>,
}

impl Board {
    /// The board, checking that its ids are in the dictionary.
    pub fn new(spec: BoardSpec, dictionary: Arc<Dictionary>) -> Result<Self, VisionError> {
        let top_lefts = marker_top_lefts(&spec);
        let last = u64::from(spec.first_id) + top_lefts.len() as u64;
        if last > dictionary.len() as u64 {
            return Err(invalid(
                "first_id",
                format!(
                    "the board's {} markers need ids {}..{} but {} has {} markers",
                    top_lefts.len(),
                    spec.first_id,
                    last - 1,
                    dictionary.name,
                    dictionary.len()
                ),
            ));
        }
        let half = 0.5 * spec.marker_length;
        // Marker frame: x right, y to the printed top, z out of the face;
        // board frame: x right, y down, z into the board.
        let flip = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let markers = top_lefts
            .iter()
            .enumerate()
            .map(|(i, [x, y])| MapMarker {
                id: spec.first_id + i as u32,
                side: spec.marker_length,
                pack_from_marker: Isometry3::from_parts(Translation3::new(x + half, y + half, 0.0), flip),
            })
            .collect();
        Ok(Self { spec, dictionary, markers })
    }

    /// The markers: id, side, and `board_from_marker` in `pack_from_marker`.
    pub fn markers(&self) -> &[MapMarker] {
        &self.markers
    }

    /// The board's corners (top-left, top-right, bottom-right,
    /// bottom-left) of marker `id`, as OpenCV's `getObjPoints` gives them.
    pub fn marker_object_corners(&self, id: u32) -> Option<[Point3<f64>; 4]> {
        let m = self.markers.iter().find(|m| m.id == id)?;
        Some(crate::pose::marker_corners(m.side).map(|p| m.pack_from_marker * p))
    }

    /// The id of the marker in ChArUco square (`x`, `y`) (None for a black
    /// square, a square off the board, or a grid board).
    pub fn marker_in_square(&self, x: usize, y: usize) -> Option<u32> {
        if !matches!(self.spec.kind, BoardKind::Charuco { .. })
            || x >= self.spec.columns
            || y >= self.spec.rows
            || square_is_black(&self.spec, x, y)
        {
            return None;
        }
        // White squares before (x, y), row by row.
        let before = (0..y * self.spec.columns + x)
            .filter(|&k| !square_is_black(&self.spec, k % self.spec.columns, k / self.spec.columns))
            .count();
        Some(self.spec.first_id + before as u32)
    }

    /// Width and height of the board (markers' or squares' extent), metres.
    pub fn size(&self) -> [f64; 2] {
        let (c, r) = (self.spec.columns as f64, self.spec.rows as f64);
        match self.spec.kind {
            BoardKind::Grid { separation } => {
                let ml = self.spec.marker_length;
                [c * ml + (c - 1.0) * separation, r * ml + (r - 1.0) * separation]
            }
            BoardKind::Charuco { square_length, .. } => [c * square_length, r * square_length],
        }
    }

    /// ChArUco corners (the chessboard's inner corners) row by row, as
    /// OpenCV's `getChessboardCorners`; empty for a grid board.
    pub fn chessboard_corners(&self) -> Vec<Point3<f64>> {
        let BoardKind::Charuco { square_length, .. } = self.spec.kind else { return Vec::new() };
        let mut out = Vec::with_capacity((self.spec.columns - 1) * (self.spec.rows - 1));
        for y in 1..self.spec.rows {
            for x in 1..self.spec.columns {
                out.push(Point3::new(x as f64 * square_length, y as f64 * square_length, 0.0));
            }
        }
        out
    }

    /// The board's pose in the camera from the detected markers it holds
    /// (others are ignored), robust to a hidden or misread marker: see
    /// [`crate::map::estimate_map_pose`]. `camera_from_pack` is `camera_from_board`.
    pub fn estimate_pose(
        &self,
        camera: &CameraModel,
        detections: &[Detection],
        params: &MapPoseParams,
    ) -> Result<MapPose, VisionError> {
        estimate_markers_pose(&self.markers, camera, detections, params)
    }

    /// The board drawn as OpenCV's `Board::generateImage` does: `width` ×
    /// `height` pixels, the board scaled to fit inside `margin` white pixels
    /// and centred, markers with `border_bits` black cells.
    pub fn image(
        &self,
        width: usize,
        height: usize,
        margin: usize,
        border_bits: usize,
    ) -> Result<GrayImage, VisionError> {
        let [bw, bh] = self.size();
        if width <= 2 * margin || height <= 2 * margin {
            return Err(invalid("pixels", format!("{width}x{height} leaves no room inside a {margin}-pixel margin")));
        }
        let scale = ((width - 2 * margin) as f64 / bw).min((height - 2 * margin) as f64 / bh);
        let (ox, oy) = (0.5 * (width as f64 - bw * scale), 0.5 * (height as f64 - bh * scale));
        let cells: Vec<Vec<Vec<bool>>> = self
            .markers
            .iter()
            .map(|m| marker_cells(&self.dictionary, m.id, border_bits.max(1)))
            .collect::<Result<_, _>>()?;
        let tops = marker_top_lefts(&self.spec);
        let mut img = GrayImage::filled(width, height, 255);
        for py in 0..height {
            let v = (py as f64 + 0.5 - oy) / scale;
            for px in 0..width {
                let u = (px as f64 + 0.5 - ox) / scale;
                if !(0.0..bw).contains(&u) || !(0.0..bh).contains(&v) {
                    continue;
                }
                img.data[py * width + px] = if self.is_white(u, v, &tops, &cells) { 255 } else { 0 };
            }
        }
        Ok(img)
    }

    /// The board printed on paper reaching `paper_m` metres past its edges,
    /// seen by `camera` from `camera_from_board`, rendered like
    /// [`crate::render::render_scene`] (supersampled, lit, blurred, noised).
    pub fn render_view(
        &self,
        camera: &CameraModel,
        camera_from_board: &Isometry3<f64>,
        paper_m: f64,
        options: &RenderOptions,
    ) -> Result<GrayImage, VisionError> {
        let (w, h) = (camera.width as usize, camera.height as usize);
        let [bw, bh] = self.size();
        let cells: Vec<Vec<Vec<bool>>> =
            self.markers.iter().map(|m| marker_cells(&self.dictionary, m.id, 1)).collect::<Result<_, _>>()?;
        let tops = marker_top_lefts(&self.spec);
        let r = camera_from_board.rotation.to_rotation_matrix().into_inner();
        let t = camera_from_board.translation.vector;
        let normal = r.column(2).into_owned();
        let offset = normal.dot(&t);
        let board_from_camera = camera_from_board.inverse();
        let k = options.supersampling.max(1);
        let inv_k = 1.0 / k as f64;
        let mut img = GrayImage::filled(w, h, options.background);
        // Only the paper's bounding box in the image (with slack for distortion)
        // when all of it is in front of the camera.
        let paper =
            [[-paper_m, -paper_m], [bw + paper_m, -paper_m], [bw + paper_m, bh + paper_m], [-paper_m, bh + paper_m]];
        let mut bbox = [0.0, 0.0, w as f64, h as f64];
        let projected: Option<Vec<[f64; 2]>> =
            paper.iter().map(|[u, v]| camera.project(&(camera_from_board * Point3::new(*u, *v, 0.0)))).collect();
        if let Some(px) = projected {
            let slack = 3.0 + 0.05 * w.max(h) as f64;
            bbox = [
                px.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min) - slack,
                px.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min) - slack,
                px.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max) + slack,
                px.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max) + slack,
            ];
        }
        let (x0, y0) = (bbox[0].clamp(0.0, w as f64) as usize, bbox[1].clamp(0.0, h as f64) as usize);
        let (x1, y1) = (bbox[2].ceil().clamp(0.0, w as f64) as usize, bbox[3].ceil().clamp(0.0, h as f64) as usize);
        for y in y0..y1 {
            for x in x0..x1 {
                let mut hits = 0usize;
                let mut sum = 0.0;
                for sy in 0..k {
                    for sx in 0..k {
                        let n = camera.undistort(sub_sample(x, y, sx, sy, inv_k));
                        let ray = Vector3::new(n[0], n[1], 1.0);
                        let along = normal.dot(&ray);
                        if along.abs() < 1e-12 {
                            continue;
                        }
                        let s = offset / along;
                        if s <= 0.0 {
                            continue;
                        }
                        let p = board_from_camera * Point3::from(ray * s);
                        let (u, v) = (p.x, p.y);
                        if u < -paper_m || v < -paper_m || u > bw + paper_m || v > bh + paper_m {
                            continue;
                        }
                        hits += 1;
                        let white =
                            !(0.0..bw).contains(&u) || !(0.0..bh).contains(&v) || self.is_white(u, v, &tops, &cells);
                        sum += if white { options.white } else { options.black };
                    }
                }
                if hits > 0 {
                    let total = k * k;
                    let old = f64::from(img.data[y * w + x]);
                    let value = (sum * light(options, x, w) + old * (total - hits) as f64) / total as f64;
                    img.data[y * w + x] = crate::render::grey_level(value);
                }
            }
        }
        if options.blur_sigma_px > 0.0 {
            gaussian_blur(&mut img, options.blur_sigma_px);
        }
        apply_noise(&mut img, options);
        Ok(img)
    }

    /// The colour of the board at (u, v) metres in the board frame.
    fn is_white(&self, u: f64, v: f64, tops: &[[f64; 2]], cells: &[Vec<Vec<bool>>]) -> bool {
        let ml = self.spec.marker_length;
        for (t, c) in tops.iter().zip(cells) {
            let (du, dv) = (u - t[0], v - t[1]);
            if (0.0..ml).contains(&du) && (0.0..ml).contains(&dv) {
                let n = c.len() as f64;
                let (col, row) = ((du / ml * n) as usize, (dv / ml * n) as usize);
                return c[row.min(c.len() - 1)][col.min(c.len() - 1)];
            }
        }
        match self.spec.kind {
            BoardKind::Grid { .. } => true,
            BoardKind::Charuco { square_length, .. } => {
                let (x, y) = ((u / square_length) as usize, (v / square_length) as usize);
                !square_is_black(&self.spec, x, y)
            }
        }
    }

    /// The board as SVG, sized in millimetres (print at 100 % for the true size),
    /// with `margin_m` metres of white around it.
    pub fn svg(&self, margin_m: f64) -> Result<String, VisionError> {
        let [bw, bh] = self.size();
        let mm = |v: f64| v * 1000.0;
        let (w, h) = (bw + 2.0 * margin_m, bh + 2.0 * margin_m);
        let mut svg = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}mm\" height=\"{}mm\" viewBox=\"0 0 {} {}\" shape-rendering=\"crispEdges\">\n<title>{} board, {} id {}..</title>\n<rect width=\"{}\" height=\"{}\" fill=\"#fff\"/>\n",
            mm(w),
            mm(h),
            mm(w),
            mm(h),
            match self.spec.kind {
                BoardKind::Grid { .. } => "grid",
                BoardKind::Charuco { .. } => "ChArUco",
            },
            self.dictionary.name,
            self.spec.first_id,
            mm(w),
            mm(h)
        );
        let rect = |x: f64, y: f64, s: f64, fill: &str| {
            format!(
                "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{fill}\"/>\n",
                mm(x + margin_m),
                mm(y + margin_m),
                mm(s),
                mm(s)
            )
        };
        if let BoardKind::Charuco { square_length, .. } = self.spec.kind {
            for y in 0..self.spec.rows {
                for x in 0..self.spec.columns {
                    if square_is_black(&self.spec, x, y) {
                        svg += &rect(x as f64 * square_length, y as f64 * square_length, square_length, "#000");
                    }
                }
            }
        }
        for (m, t) in self.markers.iter().zip(marker_top_lefts(&self.spec)) {
            let cells = marker_cells(&self.dictionary, m.id, 1)?;
            let cell = self.spec.marker_length / cells.len() as f64;
            svg += &rect(t[0], t[1], self.spec.marker_length, "#000");
            for (r, row) in cells.iter().enumerate() {
                for (c, &white) in row.iter().enumerate() {
                    if white {
                        svg += &rect(t[0] + c as f64 * cell, t[1] + r as f64 * cell, cell, "#fff");
                    }
                }
            }
        }
        svg += "</svg>\n";
        Ok(svg)
    }
}

/// Whether ChArUco square (x, y) is black: the top-left one is, except in the
/// legacy pattern with an even number of rows.
fn square_is_black(spec: &BoardSpec, x: usize, y: usize) -> bool {
    let legacy_flip =
        matches!(spec.kind, BoardKind::Charuco { legacy_pattern: true, .. }) && spec.rows.is_multiple_of(2);
    (x + y).is_multiple_of(2) != legacy_flip
}

/// Each marker's top-left corner in the board frame, in id order.
fn marker_top_lefts(spec: &BoardSpec) -> Vec<[f64; 2]> {
    let ml = spec.marker_length;
    let mut out = Vec::new();
    match spec.kind {
        BoardKind::Grid { separation } => {
            for y in 0..spec.rows {
                for x in 0..spec.columns {
                    out.push([x as f64 * (ml + separation), y as f64 * (ml + separation)]);
                }
            }
        }
        BoardKind::Charuco { square_length, .. } => {
            let inset = 0.5 * (square_length - ml);
            for y in 0..spec.rows {
                for x in 0..spec.columns {
                    if !square_is_black(spec, x, y) {
                        out.push([x as f64 * square_length + inset, y as f64 * square_length + inset]);
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DictionaryName;

    #[test]
    fn huge_boards_and_lengths_are_refused_before_anything_is_laid_out() {
        // Regression (found reading the fuzz targets): columns = rows = 10⁹
        // laid out 5 × 10¹⁷ squares in `Board::new` before the dictionary
        // check; 2⁶³ − 1 overflowed the product.
        let grid = |c: &str, r: &str| {
            format!(
                "type = \"grid\"\ncolumns = {c}\nrows = {r}\nmarker_length = 0.04\nmarker_separation = 0.01\ndictionary = \"4x4_50\"\n"
            )
        };
        let e = BoardSpec::from_toml_str(&grid("1000000000", "1000000000")).unwrap_err().to_string();
        assert!(e.contains("columns = 1000000000: expected a count in [1, 1000]"), "{e}");
        let e = BoardSpec::from_toml_str(&grid("3", "9223372036854775807")).unwrap_err().to_string();
        assert!(e.contains("rows = 9223372036854775807"), "{e}");
        let e = BoardSpec::from_toml_str(&grid("200", "200")).unwrap_err().to_string();
        assert!(e.contains("columns × rows = 40000: expected a count in [1, 10000]"), "{e}");
        let e = BoardSpec::from_toml_str(&grid("3", "2").replace("0.04", "1e308")).unwrap_err().to_string();
        assert!(e.contains("marker_length = 1e308: expected a finite number in (0, 10] m"), "{e}");
        let e = BoardSpec::from_toml_str(&grid("3", "2").replace("0.01", "-inf")).unwrap_err().to_string();
        assert!(e.contains("marker_separation = -inf"), "{e}");
        assert!(BoardSpec::from_toml_str(&grid("100", "100")).is_ok());
    }

    fn board(text: &str) -> Board {
        let spec = BoardSpec::from_toml_str(text).unwrap();
        Board::new(spec, Arc::new(DictionaryName::Dict4x4_50.dictionary().clone())).unwrap()
    }

    /// The object points printed by OpenCV 5.1 for the same boards
    /// (`GridBoard((3, 2), 0.04, 0.01)`, `CharucoBoard((4, 4), 0.05, 0.03)`).
    #[test]
    fn object_points_are_opencvs() {
        let g = board(
            "type = \"grid\"\ncolumns = 3\nrows = 2\nmarker_length = 0.04\nmarker_separation = 0.01\ndictionary = \"4x4_50\"\nfirst_id = 5\n",
        );
        let c = g.marker_object_corners(6).unwrap();
        let expect = [[0.05, 0.0], [0.09, 0.0], [0.09, 0.04], [0.05, 0.04]];
        for (p, e) in c.iter().zip(expect) {
            assert!((p.x - e[0]).abs() < 1e-12 && (p.y - e[1]).abs() < 1e-12 && p.z.abs() < 1e-12, "{p:?} vs {e:?}");
        }
        assert_eq!(g.markers().iter().map(|m| m.id).collect::<Vec<_>>(), vec![5, 6, 7, 8, 9, 10]);
        let text = "type = \"charuco\"\ncolumns = 4\nrows = 4\nmarker_length = 0.03\nsquare_length = 0.05\ndictionary = \"4x4_50\"\n";
        let new = board(text);
        let legacy = board(&(text.to_string() + "legacy_pattern = true\n"));
        assert_eq!(new.markers().len(), 8);
        let first = |b: &Board| b.marker_object_corners(0).unwrap()[0];
        assert!((first(&new).x - 0.06).abs() < 1e-12 && (first(&new).y - 0.01).abs() < 1e-12);
        assert!((first(&legacy).x - 0.01).abs() < 1e-12 && (first(&legacy).y - 0.01).abs() < 1e-12);
        let second = legacy.marker_object_corners(1).unwrap()[0];
        assert!((second.x - 0.11).abs() < 1e-12);
        let corners = new.chessboard_corners();
        assert_eq!(corners.len(), 9);
        assert!((corners[3].x - 0.05).abs() < 1e-12 && (corners[3].y - 0.10).abs() < 1e-12);
    }

    #[test]
    fn bad_board_files_name_the_field() {
        let ok = "columns = 4\nrows = 4\nmarker_length = 0.03\ndictionary = \"4x4_50\"\n";
        for (text, words) in [
            (format!("type = \"charuco\"\n{ok}"), "square_length: missing"),
            (format!("type = \"grid\"\n{ok}"), "marker_separation: missing"),
            (format!("type = \"round\"\n{ok}"), "type: 'round'"),
            (format!("type = \"charuco\"\nsquare_length = 0.02\n{ok}"), "marker_length: 0.03 m must be smaller"),
            (format!("type = \"grid\"\nmarker_separation = 0.01\ncolor = 1\n{ok}"), "unknown field `color`"),
            (
                ok.replace("0.03", "-1").replace("columns", "type = \"grid\"\nmarker_separation = 0.0\ncolumns"),
                "marker_length = -1: expected a finite number in (0, 10] m",
            ),
        ] {
            let e = BoardSpec::from_toml_str(&text).unwrap_err().to_string();
            assert!(e.contains(words), "{text:?}: {e}");
        }
        let spec = BoardSpec::from_toml_str("type = \"grid\"\ncolumns = 10\nrows = 6\nmarker_length = 0.03\nmarker_separation = 0.01\ndictionary = \"4x4_50\"\n").unwrap();
        let e = Board::new(spec, Arc::new(DictionaryName::Dict4x4_50.dictionary().clone())).unwrap_err().to_string();
        assert!(e.contains("first_id") && e.contains("ids 0..59"), "{e}");
    }
}
