//! Marker images (as OpenCV's `generateImageMarker` draws them, and as SVG)
//! and a synthetic camera: markers on white paper seen through a
//! [`CameraModel`] with exact geometry, supersampled, then blurred and noised.
//! Used by the tests (render-and-detect round trips) and the simulator.

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::dictionary::Dictionary;
use crate::noise::{GreyNoise, NoiseDraw};
use crate::{CameraModel, GrayImage, VisionError};

/// The marker's cells including `border_bits` black cells on each side:
/// `cells[row][col]`, true = white.
pub fn marker_cells(dictionary: &Dictionary, id: u32, border_bits: usize) -> Result<Vec<Vec<bool>>, VisionError> {
    let bits = dictionary.bits(id)?;
    let n = dictionary.marker_size;
    let side = n + 2 * border_bits;
    Ok((0..side)
        .map(|r| {
            (0..side)
                .map(|c| {
                    let inner = r >= border_bits && c >= border_bits && r < border_bits + n && c < border_bits + n;
                    inner && bits[r - border_bits][c - border_bits]
                })
                .collect()
        })
        .collect())
}

/// The marker image OpenCV's `generateImageMarker(dictionary, id, pixels,
/// border_bits)` draws: no quiet zone, nearest-neighbour cells.
pub fn marker_image(
    dictionary: &Dictionary,
    id: u32,
    pixels: usize,
    border_bits: usize,
) -> Result<GrayImage, VisionError> {
    let cells = marker_cells(dictionary, id, border_bits.max(1))?;
    let side = cells.len();
    if pixels < side {
        return Err(VisionError::InvalidField {
            field: "pixels".into(),
            reason: format!("{pixels} is fewer than the marker's {side} cells"),
        });
    }
    let mut img = GrayImage::filled(pixels, pixels, 0);
    for y in 0..pixels {
        let row = &cells[y * side / pixels];
        for x in 0..pixels {
            img.data[y * pixels + x] = if row[x * side / pixels] { 255 } else { 0 };
        }
    }
    Ok(img)
}

/// The marker as an SVG document `size` user units wide (one black
/// background square, one white square per white cell), with an optional
/// white quiet zone of `margin_cells` cells.
pub fn marker_svg(
    dictionary: &Dictionary,
    id: u32,
    size: f64,
    border_bits: usize,
    margin_cells: usize,
) -> Result<String, VisionError> {
    let cells = marker_cells(dictionary, id, border_bits.max(1))?;
    let side = cells.len();
    let total = side + 2 * margin_cells;
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{size}\" height=\"{size}\" viewBox=\"0 0 {total} {total}\" shape-rendering=\"crispEdges\">\n\
         <title>{} id {id}</title>\n<rect width=\"{total}\" height=\"{total}\" fill=\"#fff\"/>\n<rect x=\"{margin_cells}\" y=\"{margin_cells}\" width=\"{side}\" height=\"{side}\" fill=\"#000\"/>\n",
        dictionary.name
    );
    for (r, row) in cells.iter().enumerate() {
        for (c, &white) in row.iter().enumerate() {
            if white {
                svg += &format!(
                    "<rect x=\"{}\" y=\"{}\" width=\"1\" height=\"1\" fill=\"#fff\"/>\n",
                    c + margin_cells,
                    r + margin_cells
                );
            }
        }
    }
    svg += "</svg>\n";
    Ok(svg)
}

/// One marker in the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneMarker {
    /// Marker id.
    pub id: u32,
    /// Side of the black square, metres.
    pub side: f64,
    /// Pose of the marker (its frame: origin at the centre, z out of the face).
    pub camera_from_marker: Isometry3<f64>,
    /// White paper around the marker, in cells on each side.
    pub margin_cells: f64,
}

/// How the synthetic camera renders.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Grey level of the background.
    pub background: u8,
    /// Grey level of white paper at full light.
    pub white: f64,
    /// Grey level of black ink at full light.
    pub black: f64,
    /// Relative change of light from the left to the right edge of the image
    /// (0 = uniform, 0.4 = the right edge 40 % brighter than the left).
    pub light_gradient: f64,
    /// Sub-samples per pixel side (anti-aliasing by area averaging).
    pub supersampling: usize,
    /// Gaussian blur sigma in pixels (0 = none).
    pub blur_sigma_px: f64,
    /// Gaussian noise sigma in grey levels (0 = none).
    pub noise_sigma: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// How the noise is drawn (the same law either way).
    pub noise_draw: NoiseDraw,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            background: 120,
            white: 235.0,
            black: 25.0,
            light_gradient: 0.0,
            supersampling: 4,
            blur_sigma_px: 0.0,
            noise_sigma: 0.0,
            seed: 1,
            noise_draw: NoiseDraw::Normal,
        }
    }
}

/// The exact pixel corners of a scene marker (OpenCV's order), None when a
/// corner is behind the camera.
pub fn projected_corners(camera: &CameraModel, marker: &SceneMarker) -> Option<[[f64; 2]; 4]> {
    let c = crate::pose::marker_corners(marker.side);
    let mut out = [[0.0; 2]; 4];
    for (o, p) in out.iter_mut().zip(&c) {
        *o = camera.project(&(marker.camera_from_marker * p))?;
    }
    Some(out)
}

/// Renders the markers (farthest first) over a plain background.
pub fn render_scene(
    camera: &CameraModel,
    dictionary: &Dictionary,
    markers: &[SceneMarker],
    options: &RenderOptions,
) -> Result<GrayImage, VisionError> {
    render_scene_occluded(camera, dictionary, markers, &[], options)
}

/// A solid ball between the camera and the markers (a link of the robot's
/// arm, a limb of the operator), in the camera frame; it hides what lies
/// behind it from the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Occluder {
    /// Centre in the camera frame, m.
    pub center: Point3<f64>,
    /// Radius, m.
    pub radius: f64,
    /// Its grey level at full light.
    pub grey: f64,
}

/// [`render_scene`] with `occluders` drawn over the markers' paper where
/// they are nearer to the camera than the paper a pixel shows (each
/// sub-sample's ray is tested against each ball; the paper's depth is
/// taken at the pixel). The scene has nothing but the markers, so a ball
/// shows only where it hides paper; a ball that holds the camera is
/// ignored. With no occluders the image is bitwise [`render_scene`]'s.
///
/// Every pixel is the mean of its `k × k` sub-samples, but only pixels
/// whose sub-samples can differ are sampled: the pixel corners are
/// undistorted once (each shared by four pixels), and a pixel whose
/// corners bound a region of one colour of one marker, or lie wholly off
/// its paper, takes that colour (or keeps what is below) without
/// sampling; likewise a pixel wholly inside or outside a ball's
/// silhouette. The sub-samples lie an eighth of a pixel or more inside
/// their pixel, far more than a lens bends a pixel's edges, so none can
/// cross a boundary that the corners do not straddle. Blur and noise
/// follow as in [`gaussian_blur`] and [`add_noise`].
pub fn render_scene_occluded(
    camera: &CameraModel,
    dictionary: &Dictionary,
    markers: &[SceneMarker],
    occluders: &[Occluder],
    options: &RenderOptions,
) -> Result<GrayImage, VisionError> {
    render(None, camera, dictionary, markers, occluders, options)
}

/// [`render_scene_occluded`] with the pixel corners' rays taken from (and
/// added to) `cache`: bitwise the same image, without undistorting again
/// the corners earlier images of the same camera needed.
pub fn render_scene_occluded_cached(
    cache: &mut RayCache,
    camera: &CameraModel,
    dictionary: &Dictionary,
    markers: &[SceneMarker],
    occluders: &[Occluder],
    options: &RenderOptions,
) -> Result<GrayImage, VisionError> {
    render(Some(cache), camera, dictionary, markers, occluders, options)
}

/// The undistorted rays (normalised image points) of one camera's pixel
/// corners, kept from image to image: each corner is undistorted when an
/// image first needs it, then reused (a different camera starts afresh).
/// For a camera that renders many images, such as a simulated robot's.
#[derive(Debug, Clone, Default)]
pub struct RayCache {
    camera: Option<CameraModel>,
    /// Corner (gx − ½, gy − ½) at `gy * (width + 1) + gx`; NaN until worked out.
    rays: Vec<[f64; 2]>,
}

impl RayCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// The corners of the pixels in `bbox` (`[x0, y0, x1, y1)`, within the
    /// image) for `camera`, working out those not yet known.
    fn grid(&mut self, camera: &CameraModel, bbox: [usize; 4]) -> CornerRays<'_> {
        let columns = camera.width as usize + 1;
        if self.camera.as_ref() != Some(camera) {
            self.camera = Some(*camera);
            self.rays.clear();
            self.rays.resize(columns * (camera.height as usize + 1), [f64::NAN; 2]);
        }
        let [x0, y0, x1, y1] = bbox;
        if x0 < x1 && y0 < y1 {
            for gy in y0..=y1 {
                for (gx, ray) in self.rays[gy * columns + x0..=gy * columns + x1].iter_mut().enumerate() {
                    if ray[0].is_nan() {
                        *ray = camera.undistort([(x0 + gx) as f64 - 0.5, gy as f64 - 0.5]);
                    }
                }
            }
        }
        CornerRays { x0: 0, y0: 0, columns, rays: &self.rays }
    }
}

/// [`render_scene_occluded`], with or without a [`RayCache`].
fn render(
    cache: Option<&mut RayCache>,
    camera: &CameraModel,
    dictionary: &Dictionary,
    markers: &[SceneMarker],
    occluders: &[Occluder],
    options: &RenderOptions,
) -> Result<GrayImage, VisionError> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut img = GrayImage::filled(w, h, options.background);
    // Depth of the nearest paper each pixel shows (only kept when needed).
    let mut paper_depth = if occluders.is_empty() { Vec::new() } else { vec![f64::INFINITY; w * h] };
    let mut order: Vec<&SceneMarker> = markers.iter().collect();
    order.sort_by(|a, b| {
        b.camera_from_marker.translation.vector.norm().total_cmp(&a.camera_from_marker.translation.vector.norm())
    });
    let mut views = Vec::with_capacity(order.len());
    for marker in order {
        if let Some(view) = MarkerView::new(camera, dictionary, marker)? {
            views.push(view);
        }
    }
    // The rays of the pixel corners of all the markers' boxes.
    let mut scene = [w, h, 0, 0];
    for v in &views {
        scene = [scene[0].min(v.bbox[0]), scene[1].min(v.bbox[1]), scene[2].max(v.bbox[2]), scene[3].max(v.bbox[3])];
    }
    let local;
    let grid = match cache {
        Some(cache) => cache.grid(camera, scene),
        None => {
            local = box_rays(camera, scene);
            CornerRays { x0: scene[0], y0: scene[1], columns: scene[2].saturating_sub(scene[0]) + 1, rays: &local }
        }
    };
    // The pixels drawn: [x0, y0, x1, y1), empty when x0 >= x1.
    let mut drawn = [w, h, 0, 0];
    let mut on_plane = Vec::new();
    for view in &views {
        view.draw(camera, &grid, options, &mut on_plane, &mut img, &mut paper_depth, &mut drawn);
    }
    if drawn[0] < drawn[2] {
        for o in occluders {
            draw_occluder(camera, o, &paper_depth, &grid, drawn, options, &mut img);
        }
        if options.blur_sigma_px > 0.0 {
            // Outside the drawn box (and the blur's reach around it) the
            // image is the plain background, which the blur leaves as it is.
            blur_region(&mut img, options.blur_sigma_px, drawn);
        }
    }
    apply_noise(&mut img, options);
    Ok(img)
}

/// The undistorted rays (normalised image points) of the pixel corners
/// (x − ½, y − ½) of a box of pixels, one row and one column more than
/// the box.
struct CornerRays<'a> {
    x0: usize,
    y0: usize,
    columns: usize,
    rays: &'a [[f64; 2]],
}

/// The rays of the corners of the pixels in `[x0, y0, x1, y1)` (none if
/// empty), row by row.
fn box_rays(camera: &CameraModel, bbox: [usize; 4]) -> Vec<[f64; 2]> {
    let [x0, y0, x1, y1] = bbox;
    if x0 >= x1 || y0 >= y1 {
        return Vec::new();
    }
    let mut rays = Vec::with_capacity((x1 - x0 + 1) * (y1 - y0 + 1));
    for gy in y0..=y1 {
        for gx in x0..=x1 {
            rays.push(camera.undistort([gx as f64 - 0.5, gy as f64 - 0.5]));
        }
    }
    rays
}

impl CornerRays<'_> {
    /// The ray of corner (`gx` − ½, `gy` − ½), which must lie in the box.
    fn at(&self, gx: usize, gy: usize) -> [f64; 2] {
        self.rays[(gy - self.y0) * self.columns + gx - self.x0]
    }

    /// The four corner rays of pixel (`x`, `y`): top left, top right,
    /// bottom left, bottom right.
    fn pixel(&self, x: usize, y: usize) -> [[f64; 2]; 4] {
        [self.at(x, y), self.at(x + 1, y), self.at(x, y + 1), self.at(x + 1, y + 1)]
    }
}

/// One marker as the camera sees it: its cells, its paper, the image box
/// it may cover, and the map between its plane and the image.
struct MarkerView {
    cells: Vec<Vec<bool>>,
    side: f64,
    half_paper: f64,
    bbox: [usize; 4],
    rotation: Matrix3<f64>,
    translation: Vector3<f64>,
    plane_to_image: Matrix3<f64>,
    image_to_plane: Matrix3<f64>,
}

impl MarkerView {
    /// None when the marker's paper reaches behind the camera or misses the image.
    fn new(camera: &CameraModel, dictionary: &Dictionary, marker: &SceneMarker) -> Result<Option<Self>, VisionError> {
        let cells = marker_cells(dictionary, marker.id, 1)?;
        let n_cells = cells.len() as f64;
        let half_paper = 0.5 * marker.side * (1.0 + 2.0 * marker.margin_cells / n_cells);
        // Bounding box of the paper in the image (with a little slack for distortion).
        let paper = [
            Point3::new(-half_paper, half_paper, 0.0),
            Point3::new(half_paper, half_paper, 0.0),
            Point3::new(half_paper, -half_paper, 0.0),
            Point3::new(-half_paper, -half_paper, 0.0),
        ];
        let mut bbox = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        for p in &paper {
            let Some(px) = camera.project(&(marker.camera_from_marker * p)) else { return Ok(None) };
            bbox = [bbox[0].min(px[0]), bbox[1].min(px[1]), bbox[2].max(px[0]), bbox[3].max(px[1])];
        }
        let (w, h) = (camera.width as usize, camera.height as usize);
        let slack = 3.0 + 0.02 * (bbox[2] - bbox[0]).max(bbox[3] - bbox[1]);
        let x0 = (bbox[0] - slack).floor().max(0.0) as usize;
        let y0 = (bbox[1] - slack).floor().max(0.0) as usize;
        let x1 = ((bbox[2] + slack).ceil().max(0.0) as usize).min(w);
        let y1 = ((bbox[3] + slack).ceil().max(0.0) as usize).min(h);
        if x0 >= x1 || y0 >= y1 {
            return Ok(None);
        }
        // Plane (X, Y) → normalised image: columns r1, r2, t; and its inverse.
        let rotation = marker.camera_from_marker.rotation.to_rotation_matrix().into_inner();
        let translation = marker.camera_from_marker.translation.vector;
        let plane_to_image =
            Matrix3::from_columns(&[rotation.column(0).into_owned(), rotation.column(1).into_owned(), translation]);
        let Some(image_to_plane) = plane_to_image.try_inverse() else { return Ok(None) };
        Ok(Some(Self {
            cells,
            side: marker.side,
            half_paper,
            bbox: [x0, y0, x1, y1],
            rotation,
            translation,
            plane_to_image,
            image_to_plane,
        }))
    }

    /// Where the ray through normalised image point `n` meets the marker's
    /// plane (marker frame, m); None when it does not meet it in front.
    fn on_plane(&self, n: [f64; 2]) -> Option<[f64; 2]> {
        let q = self.image_to_plane * Vector3::new(n[0], n[1], 1.0);
        if q.z.abs() < 1e-15 || (self.plane_to_image * Vector3::new(q.x / q.z, q.y / q.z, 1.0)).z <= 0.0 {
            return None;
        }
        Some([q.x / q.z, q.y / q.z])
    }

    /// Depth along the optical axis of the plane point `m`.
    fn depth(&self, m: [f64; 2]) -> f64 {
        self.rotation[(2, 0)] * m[0] + self.rotation[(2, 1)] * m[1] + self.translation.z
    }

    /// The cell column of plane x `mx` (inside the black square).
    fn column(&self, mx: f64) -> usize {
        let half = 0.5 * self.side;
        (((mx + half) / self.side * self.cells.len() as f64) as usize).min(self.cells.len() - 1)
    }

    /// The cell row of plane y `my` (inside the black square; rows run down).
    fn row(&self, my: f64) -> usize {
        let half = 0.5 * self.side;
        (((half - my) / self.side * self.cells.len() as f64) as usize).min(self.cells.len() - 1)
    }

    /// Whether the paper is white at plane point (`mx`, `my`).
    fn is_white(&self, mx: f64, my: f64) -> bool {
        let half = 0.5 * self.side;
        if mx.abs() < half && my.abs() < half { self.cells[self.row(my)][self.column(mx)] } else { true }
    }

    /// What the marker covers of a pixel whose corners meet its plane at
    /// `quad`. The pixel's image on the plane lies in the corners'
    /// bounding box (a projective map keeps the pixel convex on the side of
    /// the horizon its corners are on).
    fn cover(&self, quad: &[Option<[f64; 2]>; 4]) -> Cover {
        let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        for c in quad {
            let Some(m) = c else { return Cover::Mixed };
            b = [b[0].min(m[0]), b[1].min(m[1]), b[2].max(m[0]), b[3].max(m[1])];
        }
        let [x_lo, y_lo, x_hi, y_hi] = b;
        let (hp, half) = (self.half_paper, 0.5 * self.side);
        if x_lo > hp || x_hi < -hp || y_lo > hp || y_hi < -hp {
            return Cover::Empty;
        }
        if x_lo <= -hp || x_hi >= hp || y_lo <= -hp || y_hi >= hp {
            return Cover::Mixed;
        }
        if x_hi < -half || x_lo > half || y_hi < -half || y_lo > half {
            return Cover::Full(true);
        }
        if x_lo <= -half || x_hi >= half || y_lo <= -half || y_hi >= half {
            return Cover::Mixed;
        }
        let (c0, c1, r0, r1) = (self.column(x_lo), self.column(x_hi), self.row(y_hi), self.row(y_lo));
        let first = self.cells[r0][c0];
        if self.cells[r0..=r1].iter().all(|row| row[c0..=c1].iter().all(|&v| v == first)) {
            Cover::Full(first)
        } else {
            Cover::Mixed
        }
    }

    /// Draws the marker over `img`, lowers `paper_depth` where it shows
    /// paper (when kept) and widens `drawn` to the pixels it changed;
    /// `on_plane` is scratch space.
    #[allow(clippy::too_many_arguments)]
    fn draw(
        &self,
        camera: &CameraModel,
        grid: &CornerRays,
        options: &RenderOptions,
        on_plane: &mut Vec<Option<[f64; 2]>>,
        img: &mut GrayImage,
        paper_depth: &mut [f64],
        drawn: &mut [usize; 4],
    ) {
        let w = img.width;
        let [x0, y0, x1, y1] = self.bbox;
        let columns = x1 - x0 + 1;
        on_plane.clear();
        for gy in y0..=y1 {
            for gx in x0..=x1 {
                on_plane.push(self.on_plane(grid.at(gx, gy)));
            }
        }
        let k = options.supersampling.max(1);
        let inv_k = 1.0 / k as f64;
        let total = k * k;
        // A pixel of one colour sums its sub-samples' colour `total` times,
        // one after the other: the same sum for every such pixel.
        let full_sum = |colour: f64| (0..total).fold(0.0, |sum, _| sum + colour);
        let (white_sum, black_sum) = (full_sum(options.white), full_sum(options.black));
        let depth_kept = !paper_depth.is_empty();
        for y in y0..y1 {
            for x in x0..x1 {
                let at = (y - y0) * columns + (x - x0);
                let quad = [on_plane[at], on_plane[at + 1], on_plane[at + columns], on_plane[at + columns + 1]];
                let (hits, sum, depth) = match self.cover(&quad) {
                    Cover::Empty => continue,
                    Cover::Full(white) => {
                        let sum = if white { white_sum } else { black_sum };
                        let depth = if depth_kept {
                            quad.iter().flatten().map(|m| self.depth(*m)).fold(f64::INFINITY, f64::min)
                        } else {
                            f64::INFINITY
                        };
                        (total, sum, depth)
                    }
                    Cover::Mixed => {
                        let (mut hits, mut sum, mut depth) = (0usize, 0.0, f64::INFINITY);
                        for sy in 0..k {
                            for sx in 0..k {
                                let Some(m) = self.on_plane(camera.undistort(sub_sample(x, y, sx, sy, inv_k))) else {
                                    continue;
                                };
                                if m[0].abs() > self.half_paper || m[1].abs() > self.half_paper {
                                    continue;
                                }
                                hits += 1;
                                depth = depth.min(self.depth(m));
                                sum += if self.is_white(m[0], m[1]) { options.white } else { options.black };
                            }
                        }
                        (hits, sum, depth)
                    }
                };
                if hits > 0 {
                    let idx = y * w + x;
                    if depth_kept {
                        paper_depth[idx] = paper_depth[idx].min(depth);
                    }
                    let old = f64::from(img.data[idx]);
                    let lit = sum * light(options, x, w);
                    let value = (lit + old * (total - hits) as f64) / total as f64;
                    img.data[idx] = grey_level(value);
                    *drawn = [drawn[0].min(x), drawn[1].min(y), drawn[2].max(x + 1), drawn[3].max(y + 1)];
                }
            }
        }
    }
}

/// What one marker covers of a pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Cover {
    /// None of the paper: the pixel keeps what is below.
    Empty,
    /// Only paper or ink of one colour (true = white).
    Full(bool),
    /// Possibly several: sample it.
    Mixed,
}

/// The light's relative strength at column `x` of an image `w` wide.
pub(crate) fn light(options: &RenderOptions, x: usize, w: usize) -> f64 {
    1.0 + options.light_gradient * (x as f64 / w as f64 - 0.5)
}

/// Sub-sample (`sx`, `sy`) of pixel (`x`, `y`), with `1/k` for `k` per side.
pub(crate) fn sub_sample(x: usize, y: usize, sx: usize, sy: usize, inv_k: f64) -> [f64; 2] {
    [x as f64 - 0.5 + (sx as f64 + 0.5) * inv_k, y as f64 - 0.5 + (sy as f64 + 0.5) * inv_k]
}

/// Draws one ball over `img` where its surface is nearer than
/// `paper_depth` (depth along the optical axis), area-averaged over the
/// sub-samples like the markers, within the `drawn` box (the only pixels
/// with paper). A pixel whose centre ray is farther from the ball's
/// silhouette than the pixel is wide (as an angle seen from the camera,
/// from its corner rays in `grid`) is wholly in or out of it.
fn draw_occluder(
    camera: &CameraModel,
    o: &Occluder,
    paper_depth: &[f64],
    grid: &CornerRays,
    drawn: [usize; 4],
    options: &RenderOptions,
    img: &mut GrayImage,
) {
    let (w, h) = (img.width, img.height);
    let c = o.center.coords;
    let r2 = o.radius * o.radius;
    // Holding the camera, or wholly behind it: nothing to draw.
    if c.norm_squared() <= r2 || c.z <= -o.radius {
        return;
    }
    // Bounding box: the ball lies in the cube c ± r, whose image (when the
    // cube is in front of the camera) is the hull of its projected corners;
    // a ball reaching behind the image plane may cover anything.
    let (mut x0, mut y0, mut x1, mut y1) = (0, 0, w, h);
    if c.z - o.radius > 1e-3 {
        let mut bbox = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        for corner in 0..8 {
            let sign = |bit: usize| if corner & bit == 0 { -1.0 } else { 1.0 };
            let p = o.center + Vector3::new(sign(1), sign(2), sign(4)) * o.radius;
            let Some(px) = camera.project(&p) else { return };
            bbox = [bbox[0].min(px[0]), bbox[1].min(px[1]), bbox[2].max(px[0]), bbox[3].max(px[1])];
        }
        let slack = 2.0 + 0.02 * (bbox[2] - bbox[0]).max(bbox[3] - bbox[1]);
        x0 = (bbox[0] - slack).floor().clamp(0.0, w as f64) as usize;
        y0 = (bbox[1] - slack).floor().clamp(0.0, h as f64) as usize;
        x1 = (bbox[2] + slack).ceil().clamp(0.0, w as f64) as usize;
        y1 = (bbox[3] + slack).ceil().clamp(0.0, h as f64) as usize;
    }
    let (x0, y0, x1, y1) = (x0.max(drawn[0]), y0.max(drawn[1]), x1.min(drawn[2]), y1.min(drawn[3]));
    // The silhouette: rays within `alpha` of the centre's direction meet
    // the ball; where they meet it, its depth lies in [near, far].
    let alpha = (o.radius / c.norm()).asin();
    let cone = Cone::new(o.radius / c.norm());
    let c_norm2 = c.norm_squared();
    let (near, far) = (c.z - o.radius, c.z + o.radius);
    let k = options.supersampling.max(1);
    let inv_k = 1.0 / k as f64;
    let total = k * k;
    for y in y0..y1 {
        for x in x0..x1 {
            // Only the markers' paper is in the scene: where there is none,
            // nothing is hidden (and no time is spent).
            let behind = paper_depth[y * w + x];
            if behind == f64::INFINITY || near >= behind {
                continue;
            }
            let corners = grid.pixel(x, y);
            let centre = [
                0.25 * (corners[0][0] + corners[1][0] + corners[2][0] + corners[3][0]),
                0.25 * (corners[0][1] + corners[1][1] + corners[2][1] + corners[3][1]),
            ];
            // The pixel's half width as an angle: its rays lie within
            // `spread` of the centre ray (a ray's direction (n, 1) turns by
            // at most |Δn|, here bounded by |Δx| + |Δy|; the factor covers
            // the lens bending the edges).
            let spread =
                1.5 * corners.iter().map(|q| (q[0] - centre[0]).abs() + (q[1] - centre[1]).abs()).fold(0.0, f64::max);
            let d = Vector3::new(centre[0], centre[1], 1.0);
            // The angle between the centre ray and the ball's centre, from
            // its cosine where that settles the side, else exactly.
            let side = cone.side(d.dot(&c) / (d.norm_squared() * c_norm2).sqrt(), spread);
            let off_centre = match side {
                Some(true) => f64::INFINITY,
                Some(false) => f64::NEG_INFINITY,
                None => d.cross(&c).norm().atan2(d.dot(&c)),
            };
            let hits = if off_centre > alpha + spread {
                continue;
            } else if off_centre < alpha - spread && near > 0.0 && far < behind {
                total
            } else {
                let mut hits = 0usize;
                for sy in 0..k {
                    for sx in 0..k {
                        let n = camera.undistort(sub_sample(x, y, sx, sy, inv_k));
                        // The ray p = s (n, 1), s > 0, meets the ball at the
                        // smaller root of |s d − c|² = r², d = (n, 1).
                        let d = Vector3::new(n[0], n[1], 1.0);
                        let (a, b, cc) = (d.norm_squared(), d.dot(&c), c.norm_squared() - r2);
                        let disc = b * b - a * cc;
                        if disc < 0.0 {
                            continue;
                        }
                        let s_near = (b - disc.sqrt()) / a;
                        // s is the depth along the optical axis (d.z = 1).
                        if s_near > 0.0 && s_near < behind {
                            hits += 1;
                        }
                    }
                }
                hits
            };
            if hits > 0 {
                let idx = y * w + x;
                let total = total as f64;
                let old = f64::from(img.data[idx]);
                let lit = o.grey * light(options, x, w);
                let value = (lit * hits as f64 + old * (total - hits as f64)) / total;
                img.data[idx] = grey_level(value);
            }
        }
    }
}

/// The cone of rays that meet a ball, seen from the camera: half-angle α
/// with `sin α = r / |c|`, for deciding without an `atan2` on which side of
/// the silhouette a pixel lies.
#[derive(Debug, Clone, Copy)]
struct Cone {
    sin_alpha: f64,
    cos_alpha: f64,
}

/// How far a cosine test keeps from its threshold: the angle found from it
/// is then more than 1e-9 rad from α ± spread, far beyond the rounding of
/// `atan2` and of the cosine (about 1e-15), so the exact test agrees.
const CONE_MARGIN: f64 = 1e-9;

impl Cone {
    fn new(sin_alpha: f64) -> Self {
        Self { sin_alpha, cos_alpha: (1.0 - sin_alpha * sin_alpha).max(0.0).sqrt() }
    }

    /// Given the cosine of a ray's angle θ to the ball's centre and a
    /// spread s ≥ 0: `Some(true)` when θ > α + s for certain, `Some(false)`
    /// when θ < α − s for certain, `None` when only the exact angle tells.
    /// With α ≤ π/2 and s ≥ 0, cos(α + s) ≥ cos α (1 − s²/2) − s sin α and
    /// cos(α − s) ≤ cos α + s sin α (sin s ≤ s, cos s ≥ 1 − s²/2), and the
    /// cosine falls with the angle on [0, π].
    /// Spreads of a radian or more (α + s could pass π) are left to the
    /// exact test; for α ≤ s the inside bound is at least 1, so it never
    /// claims a ray inside.
    #[inline]
    fn side(&self, cos_theta: f64, spread: f64) -> Option<bool> {
        if !(0.0..1.0).contains(&spread) {
            None
        } else if cos_theta < self.cos_alpha * (1.0 - 0.5 * spread * spread) - spread * self.sin_alpha - CONE_MARGIN {
            Some(true)
        } else if cos_theta > self.cos_alpha + spread * self.sin_alpha + CONE_MARGIN {
            Some(false)
        } else {
            None
        }
    }
}

/// Separable Gaussian blur, edges clamped.
pub fn gaussian_blur(img: &mut GrayImage, sigma: f64) {
    let all = [0, 0, img.width, img.height];
    blur_region(img, sigma, all);
}

/// [`gaussian_blur`] of the pixels within the blur's reach of `region`
/// (`[x0, y0, x1, y1)`), bit for bit as the whole image's blur there; the
/// pixels beyond are left alone (right when the image is one grey there).
fn blur_region(img: &mut GrayImage, sigma: f64, region: [usize; 4]) {
    let radius = (3.0 * sigma).ceil() as i64;
    let kernel: Vec<f64> = (-radius..=radius).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let norm: f64 = kernel.iter().sum();
    let (w, h) = (img.width as i64, img.height as i64);
    let [rx0, ry0, rx1, ry1] = region.map(|v| v as i64);
    // Output box, and the rows of the first pass it reads.
    let (x0, x1) = ((rx0 - radius).max(0), (rx1 + radius).min(w));
    let (y0, y1) = ((ry0 - radius).max(0), (ry1 + radius).min(h));
    let (t0, t1) = ((y0 - radius).max(0), (y1 + radius).min(h));
    if x0 >= x1 || y0 >= y1 {
        return;
    }
    // Each output sums its taps in kernel order, from 0, as a plain loop
    // over the taps would; the loops run over a row at a time instead.
    let (tw, r) = ((x1 - x0) as usize, radius as usize);
    let mut tmp = vec![0.0f64; tw * (t1 - t0) as usize];
    let mut padded = vec![0.0f64; tw + 2 * r];
    let mut acc = vec![0.0f64; tw];
    for (y, out) in (t0..t1).zip(tmp.chunks_exact_mut(tw)) {
        for (j, p) in padded.iter_mut().enumerate() {
            let xx = (x0 - radius + j as i64).clamp(0, w - 1);
            *p = f64::from(img.data[(y * w + xx) as usize]);
        }
        acc.fill(0.0);
        for (i, kv) in kernel.iter().enumerate() {
            for (a, p) in acc.iter_mut().zip(&padded[i..i + tw]) {
                *a += kv * p;
            }
        }
        for (o, a) in out.iter_mut().zip(&acc) {
            *o = a / norm;
        }
    }
    for y in y0..y1 {
        acc.fill(0.0);
        for (i, kv) in kernel.iter().enumerate() {
            let yy = (y + i as i64 - radius).clamp(0, h - 1);
            let row = &tmp[(yy - t0) as usize * tw..][..tw];
            for (a, t) in acc.iter_mut().zip(row) {
                *a += kv * t;
            }
        }
        let start = (y * w + x0) as usize;
        for (v, a) in img.data[start..start + tw].iter_mut().zip(&acc) {
            *v = grey_level(a / norm);
        }
    }
}

/// `value` rounded to the nearest grey level, halves away from zero, within
/// 0–255 (NaN is 0): bit for bit `value.round().clamp(0.0, 255.0) as u8`,
/// without the call that `round` costs on a plain x86-64 target (it runs
/// for every pixel of every noised image).
#[inline]
pub(crate) fn grey_level(value: f64) -> u8 {
    if value.is_nan() || value < 0.5 {
        // Below one half (or NaN) rounds to 0 or less, which clamps to 0.
        return 0;
    }
    if value >= 254.5 {
        return 255;
    }
    // 0.5 <= value < 254.5: truncation and the fraction are exact.
    let whole = value as u8;
    whole + u8::from(value - f64::from(whole) >= 0.5)
}

/// Adds the noise `options` ask for (none when its sigma is not
/// positive), drawn as `options.noise_draw` says.
pub fn apply_noise(img: &mut GrayImage, options: &RenderOptions) {
    if options.noise_sigma > 0.0 {
        match options.noise_draw {
            NoiseDraw::Normal => add_noise(img, options.noise_sigma, options.seed),
            NoiseDraw::Table => {
                if let Some(table) = GreyNoise::new(options.noise_sigma) {
                    table.apply(img, options.seed);
                }
            }
        }
    }
}

/// Adds seeded Gaussian noise.
pub fn add_noise(img: &mut GrayImage, sigma: f64, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let Ok(normal) = Normal::new(0.0, sigma) else { return };
    for v in img.data.iter_mut() {
        *v = grey_level(f64::from(*v) + normal.sample(&mut rng));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DictionaryName;

    /// The blur as one loop over the taps per pixel, edges clamped.
    fn plain_blur(img: &mut GrayImage, sigma: f64, region: [usize; 4]) {
        let radius = (3.0 * sigma).ceil() as i64;
        let kernel: Vec<f64> = (-radius..=radius).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp()).collect();
        let norm: f64 = kernel.iter().sum();
        let (w, h) = (img.width as i64, img.height as i64);
        let [rx0, ry0, rx1, ry1] = region.map(|v| v as i64);
        let (x0, x1) = ((rx0 - radius).max(0), (rx1 + radius).min(w));
        let (y0, y1) = ((ry0 - radius).max(0), (ry1 + radius).min(h));
        let src = img.data.clone();
        let at = |x: i64, y: i64| f64::from(src[(y.clamp(0, h - 1) * w + x.clamp(0, w - 1)) as usize]);
        for y in y0..y1 {
            for x in x0..x1 {
                let mut acc = 0.0;
                for (j, kj) in kernel.iter().enumerate() {
                    let yy = y + j as i64 - radius;
                    let mut row = 0.0;
                    for (i, ki) in kernel.iter().enumerate() {
                        row += ki * at(x + i as i64 - radius, yy);
                    }
                    acc += kj * (row / norm);
                }
                img.data[(y * w + x) as usize] = grey_level(acc / norm);
            }
        }
    }

    #[test]
    fn the_blur_is_the_plain_tap_loops_bit_for_bit() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |n: usize| {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            ((state >> 33) as usize) % n
        };
        for sigma in [0.3, 0.7, 1.3, 2.6] {
            for _ in 0..6 {
                let (w, h) = (20 + next(90), 15 + next(60));
                let mut img = GrayImage::filled(w, h, 0);
                for v in img.data.iter_mut() {
                    *v = next(256) as u8;
                }
                let (ax, ay) = (next(w), next(h));
                let region = [ax, ay, (ax + 1 + next(w)).min(w), (ay + 1 + next(h)).min(h)];
                let (mut fast, mut plain) = (img.clone(), img.clone());
                blur_region(&mut fast, sigma, region);
                plain_blur(&mut plain, sigma, region);
                assert_eq!(fast.data, plain.data, "σ {sigma}, {w}×{h}, region {region:?}");
                let (mut fast, mut plain) = (img.clone(), img);
                gaussian_blur(&mut fast, sigma);
                plain_blur(&mut plain, sigma, [0, 0, w, h]);
                assert_eq!(fast.data, plain.data, "σ {sigma}, {w}×{h}, whole image");
            }
        }
    }

    /// Where the cone's cosine test decides a side, the exact angle
    /// (`atan2`, as the renderer computes it) decides the same, on rays
    /// all around balls of every size and spreads from tiny to large.
    #[test]
    fn the_cone_test_agrees_with_the_exact_angle() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut outside, mut inside) = (0, 0);
        for _ in 0..200_000 {
            let c = Vector3::new(next() - 0.5, next() - 0.5, 0.2 + next()) * (0.3 + 3.0 * next());
            let radius = c.norm() * next().powi(3);
            let alpha = (radius / c.norm()).asin();
            let cone = Cone::new(radius / c.norm());
            let spread = [1e-4, 2e-3, 0.05, 0.7, 1.2][(next() * 5.0) as usize];
            let mut d = Vector3::new(2.0 * next() - 1.0, 2.0 * next() - 1.0, 1.0);
            if next() < 0.5 {
                // A ray just beside a threshold α ± spread.
                let towards = c.normalize();
                let across = towards.cross(&Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5)).normalize();
                let sign = if next() < 0.5 { -1.0 } else { 1.0 };
                let theta = alpha + sign * spread + (next() - 0.5) * [1e-12, 1e-9, 1e-7, 1e-4][(next() * 4.0) as usize];
                let dir = towards * theta.cos() + across * theta.sin();
                if dir.z > 0.05 {
                    d = dir / dir.z;
                }
            }
            let exact = d.cross(&c).norm().atan2(d.dot(&c));
            match cone.side(d.dot(&c) / (d.norm_squared() * c.norm_squared()).sqrt(), spread) {
                Some(true) => {
                    assert!(exact > alpha + spread, "{exact} {alpha} {spread}");
                    outside += 1;
                }
                Some(false) => {
                    assert!(exact < alpha - spread, "{exact} {alpha} {spread}");
                    inside += 1;
                }
                None => {}
            }
        }
        // Both sides are often settled without the exact angle.
        assert!(outside > 20_000 && inside > 5_000, "{outside} outside, {inside} inside");
    }

    /// The grey level is the plain rounding's on every kind of value:
    /// halves, their neighbours one ulp away, the ends of the range,
    /// negatives, infinities and NaN.
    #[test]
    fn grey_level_is_round_and_clamp() {
        let plain = |v: f64| v.round().clamp(0.0, 255.0) as u8;
        let mut values = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 0.0, f64::MIN_POSITIVE, 1e300, -1e300];
        for i in -2000..=2_800 {
            let v = i as f64 * 0.125;
            values.extend([v, v.next_up(), v.next_down()]);
        }
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..100_000 {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            values.push((state >> 11) as f64 / (1u64 << 53) as f64 * 300.0 - 20.0);
        }
        for v in values {
            assert_eq!(grey_level(v), plain(v), "{v:e}");
        }
    }

    #[test]
    fn marker_image_matches_opencv_layout() {
        let d = DictionaryName::Dict4x4_50.dictionary();
        // 6 cells drawn on 6 pixels: black border, bits of id 0 inside.
        let img = marker_image(d, 0, 6, 1).unwrap();
        let rows: Vec<String> =
            (0..6).map(|y| (0..6).map(|x| if img.get(x, y) > 0 { '1' } else { '0' }).collect()).collect();
        assert_eq!(rows, ["000000", "010110", "001010", "000110", "000100", "000000"]);
        assert!(marker_image(d, 50, 60, 1).is_err());
        assert!(marker_image(d, 0, 5, 1).is_err());
        let svg = marker_svg(d, 0, 100.0, 1, 1).unwrap();
        assert_eq!(svg.matches("fill=\"#fff\"").count(), 1 + 8);
    }
}
