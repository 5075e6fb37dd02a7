//! ChArUco corners: the chessboard corners between detected markers,
//! predicted through the local homography of the markers around each corner
//! and refined to sub-pixel on the image's saddle point.
//!
//! Each inner corner of the chessboard touches two white squares, each
//! holding a marker. With at least [`CharucoParams::min_markers`] of the two
//! detected (OpenCV's `minMarkers`, 2 by default) the board-to-image
//! homography of their corners predicts the corner. The prediction is
//! then refined as OpenCV's `cornerSubPix` does: the point where every image
//! gradient in a window is orthogonal to the line to the point, solved
//! iteratively. A corner whose refinement leaves the window, or whose window
//! holds too little contrast (hidden by a hand, say), is dropped.

use nalgebra::{Matrix2, Vector2};

use crate::board::{Board, BoardKind};
use crate::detect::Detection;
use crate::homography;
use crate::{GrayImage, VisionError};

/// One ChArUco corner found in an image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CharucoCorner {
    /// Its id: the index in [`Board::chessboard_corners`] (row by row).
    pub id: u32,
    /// Its sub-pixel position (OpenCV's pixel convention).
    pub pixel: [f64; 2],
}

/// Thresholds of the corner search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CharucoParams {
    /// Least number of the corner's neighbouring markers that must be seen
    /// (1 or 2; OpenCV's default is 2).
    pub min_markers: usize,
    /// Refinement stops when the corner moves less than this, pixels.
    pub epsilon_px: f64,
    /// Most refinement iterations.
    pub max_iterations: usize,
    /// Least mean gradient magnitude in the window, grey levels per pixel:
    /// below it there is no chessboard corner to refine onto.
    pub min_gradient: f64,
    /// Largest RMS cosine (gradient-weighted) between the window's
    /// gradients and the lines to the refined corner: at a chessboard corner
    /// every edge runs through the corner (cosine 0 but for the blur); an
    /// edge that does not (a hand's, a shadow's) pulls the corner off and
    /// the corner is refused.
    pub max_edge_alignment: f64,
}

impl Default for CharucoParams {
    fn default() -> Self {
        Self { min_markers: 2, epsilon_px: 1e-4, max_iterations: 50, min_gradient: 4.0, max_edge_alignment: 0.3 }
    }
}

/// The ChArUco corners of `board` around the `detections` in `image`,
/// sorted by id. A grid board has none.
pub fn interpolate_corners(
    board: &Board,
    image: &GrayImage,
    detections: &[Detection],
    params: &CharucoParams,
) -> Result<Vec<CharucoCorner>, VisionError> {
    let BoardKind::Charuco { square_length, .. } = board.spec.kind else { return Ok(Vec::new()) };
    if !(1..=2).contains(&params.min_markers) {
        return Err(VisionError::InvalidField { field: "min_markers".into(), reason: "must be 1 or 2".into() });
    }
    let columns = board.spec.columns;
    let gap = 0.5 * (square_length - board.spec.marker_length);
    let corners = board.chessboard_corners();
    let mut out = Vec::new();
    for (k, corner) in corners.iter().enumerate() {
        let (cx, cy) = (k % (columns - 1) + 1, k / (columns - 1) + 1);
        // The four squares round the corner; the white ones hold markers.
        let mut src = Vec::with_capacity(8);
        let mut dst = Vec::with_capacity(8);
        let mut touching = 0;
        for (sx, sy) in [(cx - 1, cy - 1), (cx, cy - 1), (cx - 1, cy), (cx, cy)] {
            let Some(id) = board.marker_in_square(sx, sy) else { continue };
            touching += 1;
            if let Some(d) = detections.iter().find(|d| d.id == id) {
                let object = board.marker_object_corners(id).expect("the board's own marker");
                for (p, c) in object.iter().zip(&d.corners) {
                    src.push([p.x, p.y]);
                    dst.push(*c);
                }
            }
        }
        let seen = src.len() / 4;
        if seen == 0 || seen < params.min_markers.min(touching) {
            continue;
        }
        let Some(h) = homography::from_points(&src, &dst) else { continue };
        let predicted = homography::apply(&h, [corner.x, corner.y]);
        // The window reaches most of the way to the markers, never onto them.
        let reach = |du: f64, dv: f64| {
            let q = homography::apply(&h, [corner.x + du, corner.y + dv]);
            (q[0] - predicted[0]).hypot(q[1] - predicted[1])
        };
        let gap_px = [reach(gap, 0.0), reach(-gap, 0.0), reach(0.0, gap), reach(0.0, -gap)]
            .into_iter()
            .fold(f64::INFINITY, f64::min);
        let half = (0.7 * gap_px).floor().clamp(2.0, 15.0) as i64;
        if let Some(pixel) = refine_saddle(image, predicted, half, params) {
            out.push(CharucoCorner { id: k as u32, pixel });
        }
    }
    Ok(out)
}

/// Smoothing of the image before its gradients are taken, pixels: it
/// removes the bias a pixel-sampled edge gives the gradient criterion
/// (about 0.1 px, depending on where the edge falls in its pixel).
const PRE_BLUR_SIGMA_PX: f64 = 1.0;

/// OpenCV's `cornerSubPix` criterion: the point p where
/// Σ_q w_q g_q g_qᵀ (q − p) = 0 over a Gaussian-weighted window of half side
/// `half` pixels round p, solved by fixed-point iteration from `start`; the
/// gradients g_q are those of the image smoothed by [`PRE_BLUR_SIGMA_PX`].
fn refine_saddle(image: &GrayImage, start: [f64; 2], half: i64, params: &CharucoParams) -> Option<[f64; 2]> {
    // A patch of pixels round the start that holds every window p may reach.
    let r = 2 * half + 2;
    let blur_r = (3.0 * PRE_BLUR_SIGMA_PX).ceil() as i64;
    let (cx, cy) = (start[0].round() as i64, start[1].round() as i64);
    let reach = r + blur_r + 1;
    if cx < reach || cy < reach || cx + reach >= image.width as i64 || cy + reach >= image.height as i64 {
        return None;
    }
    let kernel: Vec<f64> =
        (-blur_r..=blur_r).map(|i| (-((i * i) as f64) / (2.0 * PRE_BLUR_SIGMA_PX * PRE_BLUR_SIGMA_PX)).exp()).collect();
    let norm: f64 = kernel.iter().sum();
    // Separable blur of the patch (rows of the source, then columns).
    let side = (2 * (r + 1) + 1) as usize;
    let px = |x: i64, y: i64| f64::from(image.get(x as usize, y as usize));
    let tall = side + 2 * blur_r as usize;
    let mut rows = vec![0.0; tall * side];
    for (j, y) in (cy - r - 1 - blur_r..=cy + r + 1 + blur_r).enumerate() {
        for (i, x) in (cx - r - 1..=cx + r + 1).enumerate() {
            let acc: f64 = kernel.iter().zip(-blur_r..=blur_r).map(|(k, d)| k * px(x + d, y)).sum();
            rows[j * side + i] = acc / norm;
        }
    }
    let mut smooth = vec![0.0; side * side];
    for j in 0..side {
        for i in 0..side {
            let acc: f64 = kernel.iter().enumerate().map(|(d, k)| k * rows[(j + d) * side + i]).sum();
            smooth[j * side + i] = acc / norm;
        }
    }
    // Gradients at the patch's inner pixels, by central differences.
    let at = |i: usize, j: usize| smooth[j * side + i];
    let origin = (cx - r - 1, cy - r - 1);
    let sigma = 0.5 * half as f64 + 0.5;
    let mut p = start;
    for _ in 0..params.max_iterations {
        let mut a = Matrix2::zeros();
        let mut b = Vector2::zeros();
        let (mut grad_sum, mut count) = (0.0, 0.0);
        let (x0, y0) = (p[0].round() as i64, p[1].round() as i64);
        for qy in y0 - half..=y0 + half {
            for qx in x0 - half..=x0 + half {
                let (i, j) = ((qx - origin.0) as usize, (qy - origin.1) as usize);
                if i < 1 || j < 1 || i + 1 >= side || j + 1 >= side {
                    return None;
                }
                let g = Vector2::new(0.5 * (at(i + 1, j) - at(i - 1, j)), 0.5 * (at(i, j + 1) - at(i, j - 1)));
                let (dx, dy) = (qx as f64 - p[0], qy as f64 - p[1]);
                let weight = (-(dx * dx + dy * dy) / (2.0 * sigma * sigma)).exp();
                let gg = g * g.transpose() * weight;
                a += gg;
                b += gg * Vector2::new(qx as f64, qy as f64);
                grad_sum += g.norm();
                count += 1.0;
            }
        }
        if grad_sum / count < params.min_gradient {
            return None;
        }
        let next = a.try_inverse()? * b;
        let step = (next.x - p[0]).hypot(next.y - p[1]);
        p = [next.x, next.y];
        if !p.iter().all(|v| v.is_finite()) || (p[0] - start[0]).hypot(p[1] - start[1]) > half as f64 {
            return None;
        }
        if step < params.epsilon_px {
            break;
        }
    }
    // How far, on average, the window's edges pass from p: a chessboard
    // corner's edges all run through it; a hand's or a marker's do not.
    let (x0, y0) = (p[0].round() as i64, p[1].round() as i64);
    let (mut off, mut energy) = (0.0, 0.0);
    for qy in y0 - half..=y0 + half {
        for qx in x0 - half..=x0 + half {
            let (i, j) = ((qx - origin.0) as usize, (qy - origin.1) as usize);
            if i < 1 || j < 1 || i + 1 >= side || j + 1 >= side {
                return None;
            }
            let g = Vector2::new(0.5 * (at(i + 1, j) - at(i - 1, j)), 0.5 * (at(i, j + 1) - at(i, j - 1)));
            let (dx, dy) = (qx as f64 - p[0], qy as f64 - p[1]);
            let weight = (-(dx * dx + dy * dy) / (2.0 * sigma * sigma)).exp();
            off += weight * (g.x * dx + g.y * dy).powi(2);
            energy += weight * g.norm_squared() * (dx * dx + dy * dy);
        }
    }
    let spread = (off / energy).sqrt();
    if spread > params.max_edge_alignment {
        return None;
    }
    Some(p)
}
