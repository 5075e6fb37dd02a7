//! Adaptive mean thresholding (OpenCV's `ADAPTIVE_THRESH_MEAN_C` with
//! `THRESH_BINARY_INV`): a pixel is dark when it is at least `constant` below
//! the mean of the square window around it. Windows are clipped at the image
//! edges. Integer arithmetic on an integral image, no division per pixel.

use crate::GrayImage;

/// Reusable buffers for [`adaptive_threshold`].
#[derive(Debug, Default, Clone)]
pub struct ThresholdBuffers {
    integral: Vec<u32>,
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
    let stride = w + 1;
    buffers.integral.clear();
    buffers.integral.resize(stride * (h + 1), 0);
    let integral = &mut buffers.integral;
    for y in 0..h {
        let row = &image.data[y * w..(y + 1) * w];
        let mut run = 0u32;
        let (above, current) = integral.split_at_mut((y + 1) * stride);
        let above = &above[y * stride..];
        let current = &mut current[..stride];
        for x in 0..w {
            run += u32::from(row[x]);
            current[x + 1] = above[x + 1] + run;
        }
    }
    dark.clear();
    dark.resize(w * h, 0);
    // dark ⇔ p ≤ mean − C ⇔ p·area + C·area ≤ sum; C in 1/16 grey levels.
    let c16 = (constant * 16.0).round().max(0.0) as u64;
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
            let sum = u64::from(bottom[x1] + top[x0] - bottom[x0] - top[x1]);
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
}
