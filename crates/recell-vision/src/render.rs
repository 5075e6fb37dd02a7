//! Marker images (as OpenCV's `generateImageMarker` draws them, and as SVG)
//! and a synthetic camera: markers on white paper seen through a
//! [`CameraModel`] with exact geometry, supersampled, then blurred and noised.
//! Used by the tests (render-and-detect round trips) and the simulator.

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::dictionary::Dictionary;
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
pub fn render_scene_occluded(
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
    for marker in order {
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
        let mut visible = true;
        for p in &paper {
            match camera.project(&(marker.camera_from_marker * p)) {
                Some(px) => {
                    bbox[0] = bbox[0].min(px[0]);
                    bbox[1] = bbox[1].min(px[1]);
                    bbox[2] = bbox[2].max(px[0]);
                    bbox[3] = bbox[3].max(px[1]);
                }
                None => visible = false,
            }
        }
        if !visible {
            continue;
        }
        let slack = 3.0 + 0.02 * (bbox[2] - bbox[0]).max(bbox[3] - bbox[1]);
        let x0 = (bbox[0] - slack).floor().max(0.0) as usize;
        let y0 = (bbox[1] - slack).floor().max(0.0) as usize;
        let x1 = ((bbox[2] + slack).ceil().max(0.0) as usize).min(w);
        let y1 = ((bbox[3] + slack).ceil().max(0.0) as usize).min(h);
        // Plane (X, Y) → normalised image: columns r1, r2, t; and its inverse.
        let r = marker.camera_from_marker.rotation.to_rotation_matrix().into_inner();
        let t = marker.camera_from_marker.translation.vector;
        let plane_to_image = Matrix3::from_columns(&[r.column(0).into_owned(), r.column(1).into_owned(), t]);
        let Some(image_to_plane) = plane_to_image.try_inverse() else { continue };
        let k = options.supersampling.max(1);
        let inv_k = 1.0 / k as f64;
        for y in y0..y1 {
            for x in x0..x1 {
                let mut hits = 0usize;
                let mut sum = 0.0;
                for sy in 0..k {
                    for sx in 0..k {
                        let n = camera.undistort(sub_sample(x, y, sx, sy, inv_k));
                        let q = image_to_plane * Vector3::new(n[0], n[1], 1.0);
                        // The ray must meet the plane in front of the camera.
                        if q.z.abs() < 1e-15 || (plane_to_image * Vector3::new(q.x / q.z, q.y / q.z, 1.0)).z <= 0.0 {
                            continue;
                        }
                        let (mx, my) = (q.x / q.z, q.y / q.z);
                        if mx.abs() > half_paper || my.abs() > half_paper {
                            continue;
                        }
                        hits += 1;
                        if !paper_depth.is_empty() {
                            let z = r[(2, 0)] * mx + r[(2, 1)] * my + t.z;
                            let d = &mut paper_depth[y * w + x];
                            *d = d.min(z);
                        }
                        let half = 0.5 * marker.side;
                        let white = if mx.abs() < half && my.abs() < half {
                            let col = (((mx + half) / marker.side * n_cells) as usize).min(cells.len() - 1);
                            let row = (((half - my) / marker.side * n_cells) as usize).min(cells.len() - 1);
                            cells[row][col]
                        } else {
                            true
                        };
                        sum += if white { options.white } else { options.black };
                    }
                }
                if hits > 0 {
                    let idx = y * w + x;
                    let old = f64::from(img.data[idx]);
                    let lit = sum * light(options, x, w);
                    let total = k * k;
                    let value = (lit + old * (total - hits) as f64) / total as f64;
                    img.data[idx] = value.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    }
    for o in occluders {
        draw_occluder(camera, o, &paper_depth, options, &mut img);
    }
    if options.blur_sigma_px > 0.0 {
        gaussian_blur(&mut img, options.blur_sigma_px);
    }
    if options.noise_sigma > 0.0 {
        add_noise(&mut img, options.noise_sigma, options.seed);
    }
    Ok(img)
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
/// sub-samples like the markers.
fn draw_occluder(
    camera: &CameraModel,
    o: &Occluder,
    paper_depth: &[f64],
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
    let k = options.supersampling.max(1);
    let inv_k = 1.0 / k as f64;
    for y in y0..y1 {
        for x in x0..x1 {
            // Only the markers' paper is in the scene: where there is none,
            // nothing is hidden (and no time is spent).
            let behind = paper_depth[y * w + x];
            if behind == f64::INFINITY {
                continue;
            }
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
            if hits > 0 {
                let idx = y * w + x;
                let total = (k * k) as f64;
                let old = f64::from(img.data[idx]);
                let lit = o.grey * light(options, x, w);
                let value = (lit * hits as f64 + old * (total - hits as f64)) / total;
                img.data[idx] = value.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// Separable Gaussian blur, edges clamped.
pub fn gaussian_blur(img: &mut GrayImage, sigma: f64) {
    let radius = (3.0 * sigma).ceil() as i64;
    let kernel: Vec<f64> = (-radius..=radius).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let norm: f64 = kernel.iter().sum();
    let (w, h) = (img.width as i64, img.height as i64);
    let mut tmp = vec![0.0f64; img.data.len()];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (i, kv) in kernel.iter().enumerate() {
                let xx = (x + i as i64 - radius).clamp(0, w - 1);
                acc += kv * f64::from(img.data[(y * w + xx) as usize]);
            }
            tmp[(y * w + x) as usize] = acc / norm;
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (i, kv) in kernel.iter().enumerate() {
                let yy = (y + i as i64 - radius).clamp(0, h - 1);
                acc += kv * tmp[(yy * w + x) as usize];
            }
            img.data[(y * w + x) as usize] = (acc / norm).round().clamp(0.0, 255.0) as u8;
        }
    }
}

/// Adds seeded Gaussian noise.
pub fn add_noise(img: &mut GrayImage, sigma: f64, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let Ok(normal) = Normal::new(0.0, sigma) else { return };
    for v in img.data.iter_mut() {
        *v = (f64::from(*v) + normal.sample(&mut rng)).round().clamp(0.0, 255.0) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DictionaryName;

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
