//! Adaptive mean thresholding (OpenCV's `ADAPTIVE_THRESH_MEAN_C` with
//! `THRESH_BINARY_INV`): a pixel is dark when it is at least `constant` below
//! the mean of the square window around it. Windows are clipped at the image
//! edges. Integer arithmetic, no division per pixel.
//!
//! The window sums come from a separable box filter: per-column sums over
//! the window's rows are updated by one added and one removed row per image
//! row, and a prefix sum over those column sums gives each window's sum as
//! one difference. The interior of each row (windows not clipped
//! horizontally) is one branch-free loop the compiler vectorises; the few
//! clipped columns at each end are done one by one. Windows up to 15 × 15
//! (whose sums fit in 16 bits) run in 16-bit lanes, twice as many per vector
//! instruction as in 32 bits, with the same decisions. Very large windows,
//! whose sums could overflow 32 bits, use an integral image in 64 bits.

use crate::GrayImage;

/// Reusable buffers for [`adaptive_threshold`].
#[derive(Debug, Default, Clone)]
pub struct ThresholdBuffers {
    integral: Vec<u64>,
    column_sums: Vec<u32>,
    prefix: Vec<u32>,
    column_sums_u16: Vec<u16>,
    prefix_u16: Vec<u16>,
}

/// Writes 1 for dark pixels and 0 for the others into `dark`
/// (`width × height`, resized as needed). `radius` is half the window
/// (window side `2·radius + 1`).
pub fn adaptive_threshold(
    image: &GrayImage,
    radius: usize,
    constant: f64,
    buffers: &mut ThresholdBuffers,
    dark: &mut Vec<u8>,
) {
    let (w, h) = (image.width, image.height);
    if dark.len() != w * h {
        dark.clear();
        dark.resize(w * h, 0);
    }
    if w == 0 || h == 0 {
        return;
    }
    // dark ⇔ p ≤ mean − C ⇔ p·area + C·area ≤ sum; C in 1/16 grey levels.
    let c16 = (constant * 16.0).round().max(0.0) as u64;
    let side = 2 * radius as u64 + 1;
    let largest_area = side.min(w as u64) * side.min(h as u64);
    if largest_area * 255 + (largest_area * c16).div_ceil(16) <= u64::from(u16::MAX) {
        box_filter_threshold_u16(image, radius, c16 as u32, buffers, dark);
    } else if largest_area.saturating_mul(255 * 16 + c16) <= u64::from(u32::MAX) {
        box_filter_threshold(image, radius, c16 as u32, buffers, dark);
    } else {
        integral_threshold(image, radius, c16, buffers, dark);
    }
}

/// The separable path: every product fits in 32 bits (checked by the caller).
fn box_filter_threshold(image: &GrayImage, radius: usize, c16: u32, buffers: &mut ThresholdBuffers, dark: &mut [u8]) {
    let (w, h) = (image.width, image.height);
    let data = &image.data;
    let column_sums = &mut buffers.column_sums;
    column_sums.clear();
    column_sums.resize(w, 0);
    let prefix = &mut buffers.prefix;
    prefix.clear();
    prefix.resize(w + 1, 0);
    for row in data.chunks_exact(w).take(radius + 1) {
        for (s, &p) in column_sums.iter_mut().zip(row) {
            *s += u32::from(p);
        }
    }
    // Interior columns: the window [x − r, x + r] lies inside the row.
    let interior = if w > 2 * radius { radius..w - radius } else { 0..0 };
    for y in 0..h {
        if y > 0 {
            if y + radius < h {
                let added = &data[(y + radius) * w..(y + radius + 1) * w];
                for (s, &p) in column_sums.iter_mut().zip(added) {
                    *s += u32::from(p);
                }
            }
            if y > radius {
                let removed = &data[(y - radius - 1) * w..(y - radius) * w];
                for (s, &p) in column_sums.iter_mut().zip(removed) {
                    *s -= u32::from(p);
                }
            }
        }
        let rows = (y + radius + 1).min(h) - y.saturating_sub(radius);
        // Prefix sums wrap: a difference of two is still the exact window
        // sum, which fits in 32 bits.
        let mut run = 0u32;
        for (p, &s) in prefix[1..].iter_mut().zip(column_sums.iter()) {
            run = run.wrapping_add(s);
            *p = run;
        }
        let src = &data[y * w..(y + 1) * w];
        let out = &mut dark[y * w..(y + 1) * w];
        let decide = |x: usize| {
            let (x0, x1) = (x.saturating_sub(radius), (x + radius + 1).min(w));
            let sum = prefix[x1].wrapping_sub(prefix[x0]);
            let area = (rows * (x1 - x0)) as u32;
            u8::from((u32::from(src[x]) * 16 + c16) * area <= sum * 16)
        };
        for x in (0..interior.start.min(w)).chain(interior.end.max(interior.start.min(w))..w) {
            out[x] = decide(x);
        }
        if !interior.is_empty() {
            let area = (rows * (2 * radius + 1)) as u32;
            let n = interior.len();
            let ends = &prefix[2 * radius + 1..2 * radius + 1 + n];
            let starts = &prefix[..n];
            let pixels = &src[interior.clone()];
            for (((o, &p), &e), &s) in out[interior.clone()].iter_mut().zip(pixels).zip(ends).zip(starts) {
                *o = u8::from((u32::from(p) * 16 + c16) * area <= e.wrapping_sub(s) * 16);
            }
        }
    }
}

/// The separable path in 16 bits for small windows (up to 15 × 15 with the
/// default constant), twice as many lanes per vector instruction. With
/// `k = ⌈C·area⌉` (C in 1/16 grey levels: `⌈c16·area/16⌉`), `p·area + C·area
/// ≤ sum ⇔ p·area + k ≤ sum` because `p·area` and `sum` are integers, and
/// the caller checks that `255·area + k` fits in 16 bits, so every term and
/// every window sum does (prefix sums wrap; their differences are exact).
/// Clipped windows at the row ends are decided in 32 bits as above.
fn box_filter_threshold_u16(
    image: &GrayImage,
    radius: usize,
    c16: u32,
    buffers: &mut ThresholdBuffers,
    dark: &mut [u8],
) {
    let (w, h) = (image.width, image.height);
    let data = &image.data;
    let column_sums = &mut buffers.column_sums_u16;
    column_sums.clear();
    column_sums.resize(w, 0);
    let prefix = &mut buffers.prefix_u16;
    prefix.clear();
    prefix.resize(w + 1, 0);
    for row in data.chunks_exact(w).take(radius + 1) {
        for (s, &p) in column_sums.iter_mut().zip(row) {
            *s += u16::from(p);
        }
    }
    let interior = if w > 2 * radius { radius..w - radius } else { 0..0 };
    for y in 0..h {
        if y > 0 {
            if y + radius < h {
                let added = &data[(y + radius) * w..(y + radius + 1) * w];
                for (s, &p) in column_sums.iter_mut().zip(added) {
                    *s += u16::from(p);
                }
            }
            if y > radius {
                let removed = &data[(y - radius - 1) * w..(y - radius) * w];
                for (s, &p) in column_sums.iter_mut().zip(removed) {
                    *s -= u16::from(p);
                }
            }
        }
        let rows = (y + radius + 1).min(h) - y.saturating_sub(radius);
        let mut run = 0u16;
        for (p, &s) in prefix[1..].iter_mut().zip(column_sums.iter()) {
            run = run.wrapping_add(s);
            *p = run;
        }
        let src = &data[y * w..(y + 1) * w];
        let out = &mut dark[y * w..(y + 1) * w];
        let decide = |x: usize| {
            let (x0, x1) = (x.saturating_sub(radius), (x + radius + 1).min(w));
            let sum = u32::from(prefix[x1].wrapping_sub(prefix[x0]));
            let area = (rows * (x1 - x0)) as u32;
            u8::from((u32::from(src[x]) * 16 + c16) * area <= sum * 16)
        };
        for x in (0..interior.start.min(w)).chain(interior.end.max(interior.start.min(w))..w) {
            out[x] = decide(x);
        }
        if !interior.is_empty() {
            let area32 = (rows * (2 * radius + 1)) as u32;
            let area = area32 as u16;
            let k = (c16 * area32).div_ceil(16) as u16;
            let n = interior.len();
            let ends = &prefix[2 * radius + 1..2 * radius + 1 + n];
            let starts = &prefix[..n];
            let pixels = &src[interior.clone()];
            for (((o, &p), &e), &s) in out[interior.clone()].iter_mut().zip(pixels).zip(ends).zip(starts) {
                *o = u8::from(u16::from(p) * area + k <= e.wrapping_sub(s));
            }
        }
    }
}

/// The general path for very large windows: a 64-bit integral image.
fn integral_threshold(image: &GrayImage, radius: usize, c16: u64, buffers: &mut ThresholdBuffers, dark: &mut [u8]) {
    let (w, h) = (image.width, image.height);
    let stride = w + 1;
    buffers.integral.clear();
    buffers.integral.resize(stride * (h + 1), 0);
    let integral = &mut buffers.integral;
    for y in 0..h {
        let row = &image.data[y * w..(y + 1) * w];
        let mut run = 0u64;
        let (above, current) = integral.split_at_mut((y + 1) * stride);
        let above = &above[y * stride..];
        let current = &mut current[..stride];
        for x in 0..w {
            run += u64::from(row[x]);
            current[x + 1] = above[x + 1] + run;
        }
    }
    for y in 0..h {
        let y0 = y.saturating_sub(radius);
        let y1 = (y + radius + 1).min(h);
        let top = &integral[y0 * stride..];
        let bottom = &integral[y1 * stride..];
        let rows = (y1 - y0) as u64;
        let out = &mut dark[y * w..(y + 1) * w];
        let src = &image.data[y * w..(y + 1) * w];
        for x in 0..w {
            let x0 = x.saturating_sub(radius);
            let x1 = (x + radius + 1).min(w);
            let sum = bottom[x1] + top[x0] - bottom[x0] - top[x1];
            let area = rows * (x1 - x0) as u64;
            out[x] = u8::from((u64::from(src[x]) * 16 + c16) * area <= sum * 16);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dark_square_on_white_is_dark_only_near_its_edges_and_inside_small_ones() {
        let mut img = GrayImage::filled(40, 40, 220);
        for y in 10..30 {
            for x in 10..30 {
                img.data[y * 40 + x] = 20;
            }
        }
        let mut buf = ThresholdBuffers::default();
        let mut dark = Vec::new();
        adaptive_threshold(&img, 3, 7.0, &mut buf, &mut dark);
        assert_eq!(dark[10 * 40 + 10], 1, "corner of the square");
        assert_eq!(dark[20 * 40 + 10], 1, "edge of the square");
        assert_eq!(dark[20 * 40 + 20], 0, "deep inside: window is uniform");
        assert_eq!(dark[5 * 40 + 5], 0, "background");
        assert_eq!(dark[20 * 40 + 9], 0, "white pixel next to the edge");
    }

    /// The definition, pixel by pixel: mean of the clipped window.
    fn by_definition(img: &GrayImage, radius: usize, constant: f64) -> Vec<u8> {
        let (w, h) = (img.width, img.height);
        let mut out = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let (y0, y1) = (y.saturating_sub(radius), (y + radius + 1).min(h));
                let (x0, x1) = (x.saturating_sub(radius), (x + radius + 1).min(w));
                let mut sum = 0.0;
                for yy in y0..y1 {
                    for xx in x0..x1 {
                        sum += f64::from(img.get(xx, yy));
                    }
                }
                let mean = sum / ((y1 - y0) * (x1 - x0)) as f64;
                out[y * w + x] = u8::from(f64::from(img.get(x, y)) <= mean - constant);
            }
        }
        out
    }

    #[test]
    fn box_filter_and_integral_paths_agree_with_the_definition_at_every_pixel() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut buf = ThresholdBuffers::default();
        let mut dark = Vec::new();
        // Sizes around the window (narrower, equal, wider), several radii
        // and constants, a reused buffer across sizes.
        for &(w, h) in &[(37, 23), (5, 40), (15, 15), (64, 9), (1, 1), (16, 3)] {
            let data: Vec<u8> =
                (0..w * h).map(|i| if rng.random_bool(0.3) { rng.random() } else { (i * 7 % 256) as u8 }).collect();
            let img = GrayImage::from_raw(w, h, data).unwrap();
            for &radius in &[0usize, 1, 3, 7, 20] {
                for &constant in &[0.0, 3.5, 7.0, 40.0] {
                    let expected = by_definition(&img, radius, constant);
                    adaptive_threshold(&img, radius, constant, &mut buf, &mut dark);
                    assert_eq!(dark, expected, "box filter, {w}x{h} r {radius} C {constant}");
                    let c16 = (constant * 16.0).round() as u64;
                    box_filter_threshold(&img, radius, c16 as u32, &mut buf, &mut dark);
                    assert_eq!(dark, expected, "32-bit box filter, {w}x{h} r {radius} C {constant}");
                    integral_threshold(&img, radius, c16, &mut buf, &mut dark);
                    assert_eq!(dark, expected, "integral, {w}x{h} r {radius} C {constant}");
                }
            }
        }
        // A window too large for 32-bit products takes the integral path.
        let img = GrayImage::filled(1100, 1100, 200);
        adaptive_threshold(&img, 600, 1.0, &mut buf, &mut dark);
        assert!(dark.iter().all(|&d| d == 0));
    }
}
