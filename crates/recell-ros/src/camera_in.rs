//! The marker camera as camera drivers publish it: compressed images
//! (`sensor_msgs/CompressedImage`, JPEG or PNG, image_transport's
//! `compressed` transport on `<camera_topic>/compressed`) and the
//! intrinsics of `sensor_msgs/CameraInfo` on the `camera_info` topic next
//! to the image.

use std::io::Cursor;

use image::{ImageFormat, ImageReader, Limits};
use recell_vision::camera::Distortion;
use recell_vision::{CameraModel, GrayImage};

use crate::msg::{CameraInfo, CompressedImage};

/// The image format a `CompressedImage`'s `format` names: `jpeg`, `png`, or
/// image_transport's longer forms (`rgb8; jpeg compressed bgr8`).
fn format_of(format: &str) -> Result<ImageFormat, String> {
    let f = format.to_ascii_lowercase();
    if f.contains("jpeg") || f.contains("jpg") {
        Ok(ImageFormat::Jpeg)
    } else if f.contains("png") {
        Ok(ImageFormat::Png)
    } else {
        Err(format!("format '{format}' is neither jpeg nor png"))
    }
}

/// Decodes a compressed image into grey levels (colour images by the
/// `image` crate's luma), refusing one larger than `max_width` ×
/// `max_height` before it is decoded.
pub fn decode(message: &CompressedImage, max_width: u32, max_height: u32) -> Result<GrayImage, String> {
    let format = format_of(&message.format)?;
    let mut limits = Limits::default();
    limits.max_image_width = Some(max_width);
    limits.max_image_height = Some(max_height);
    limits.max_alloc = Some(u64::from(max_width) * u64::from(max_height) * 8);
    let mut reader = ImageReader::with_format(Cursor::new(&message.data), format);
    reader.limits(limits);
    let decoded = reader.decode().map_err(|e| format!("{format:?} does not decode: {e}"))?;
    let gray = decoded.to_luma8();
    let (width, height) = (gray.width() as usize, gray.height() as usize);
    Ok(GrayImage { width, height, data: gray.into_raw() })
}

/// The camera model of a `CameraInfo`: size, `K` (no skew), and `D` for
/// the `plumb_bob` model (k1 k2 p1 p2 k3; none for an empty model with no
/// coefficients; `rational_polynomial` only with its k4…k6 zero). Refuses
/// binning, a region of interest, and what the camera model's own check
/// refuses, naming the field.
pub fn camera_model(info: &CameraInfo) -> Result<CameraModel, String> {
    let k = &info.k;
    if !k.iter().all(|v| v.is_finite()) {
        return Err("k: not finite".into());
    }
    if k[1].abs() > 1e-9 * k[0].abs() || k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
        return Err(format!("k: {k:?} is not [fx 0 cx; 0 fy cy; 0 0 1]"));
    }
    let d = &info.d;
    let coefficient = |i: usize| d.get(i).copied().unwrap_or(0.0);
    match (info.distortion_model.as_str(), d.len()) {
        ("plumb_bob", 5) | ("", 0) => {}
        ("rational_polynomial", 8) if d[5..].iter().all(|v| *v == 0.0) => {}
        (model, n) => {
            return Err(format!(
                "distortion_model '{model}' with {n} coefficients: recell reads plumb_bob (k1 k2 p1 p2 k3)"
            ));
        }
    }
    if info.binning_x > 1 || info.binning_y > 1 {
        return Err(format!("binning {} x {}: recell reads full-resolution images", info.binning_x, info.binning_y));
    }
    let roi = &info.roi;
    let full = (roi.width == 0 || roi.width == info.width) && (roi.height == 0 || roi.height == info.height);
    if roi.x_offset != 0 || roi.y_offset != 0 || !full {
        return Err("roi: recell reads full images, not a region of interest".into());
    }
    let model = CameraModel {
        width: info.width,
        height: info.height,
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
        distortion: Distortion {
            k1: coefficient(0),
            k2: coefficient(1),
            p1: coefficient(2),
            p2: coefficient(3),
            k3: coefficient(4),
        },
    };
    model.validate().map_err(|e| e.to_string())?;
    Ok(model)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grey test pattern, `w` × `h`.
    fn pattern(w: u32, h: u32) -> image::GrayImage {
        image::GrayImage::from_fn(w, h, |x, y| image::Luma([if (x / 8 + y / 8) % 2 == 0 { 30 } else { 220 }]))
    }

    fn encoded(img: &image::GrayImage, format: ImageFormat) -> Vec<u8> {
        let mut bytes = Vec::new();
        img.write_to(&mut Cursor::new(&mut bytes), format).unwrap();
        bytes
    }

    #[test]
    fn png_and_jpeg_decode_to_the_grey_levels() {
        let img = pattern(64, 48);
        let png = CompressedImage { format: "png".into(), data: encoded(&img, ImageFormat::Png), ..Default::default() };
        let gray = decode(&png, 1920, 1080).unwrap();
        assert_eq!((gray.width, gray.height), (64, 48));
        assert_eq!(gray.data, img.as_raw().as_slice());
        let jpeg = CompressedImage {
            format: "mono8; jpeg compressed mono8".into(),
            data: encoded(&img, ImageFormat::Jpeg),
            ..Default::default()
        };
        let gray = decode(&jpeg, 1920, 1080).unwrap();
        assert_eq!((gray.width, gray.height), (64, 48));
        // JPEG is lossy: within a few grey levels on average.
        let error: f64 = gray.data.iter().zip(img.as_raw()).map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs()).sum();
        assert!(error / gray.data.len() as f64 <= 6.0, "{}", error / gray.data.len() as f64);
    }

    #[test]
    fn unreadable_or_oversized_images_are_refused() {
        let img = pattern(64, 48);
        let png = CompressedImage { format: "png".into(), data: encoded(&img, ImageFormat::Png), ..Default::default() };
        assert!(decode(&png, 32, 1080).is_err());
        let tiff = CompressedImage { format: "tiff".into(), ..png.clone() };
        assert!(decode(&tiff, 1920, 1080).unwrap_err().contains("tiff"));
        let mut cut = png.clone();
        cut.data.truncate(cut.data.len() / 2);
        assert!(decode(&cut, 1920, 1080).unwrap_err().contains("does not decode"));
        let wrong = CompressedImage { format: "jpeg".into(), ..png };
        assert!(decode(&wrong, 1920, 1080).is_err());
    }

    fn info() -> CameraInfo {
        CameraInfo {
            width: 1280,
            height: 720,
            distortion_model: "plumb_bob".into(),
            d: vec![0.1, -0.05, 0.001, -0.002, 0.01],
            k: [910.0, 0.0, 640.5, 0.0, 905.0, 360.25, 0.0, 0.0, 1.0],
            ..Default::default()
        }
    }

    #[test]
    fn camera_info_becomes_the_camera_model() {
        let m = camera_model(&info()).unwrap();
        assert_eq!((m.width, m.height, m.fx, m.fy, m.cx, m.cy), (1280, 720, 910.0, 905.0, 640.5, 360.25));
        assert_eq!(
            (m.distortion.k1, m.distortion.k2, m.distortion.p1, m.distortion.p2, m.distortion.k3),
            (0.1, -0.05, 0.001, -0.002, 0.01)
        );
        let none = CameraInfo { distortion_model: String::new(), d: vec![], ..info() };
        assert!(camera_model(&none).unwrap().distortion.is_zero());
        let mut rational = CameraInfo { distortion_model: "rational_polynomial".into(), ..info() };
        rational.d.extend([0.0; 3]);
        assert_eq!(camera_model(&rational).unwrap().distortion.k3, 0.01);
    }

    #[test]
    fn camera_info_that_does_not_fit_is_refused_by_field() {
        let e = camera_model(&CameraInfo { d: vec![0.1; 4], ..info() }).unwrap_err();
        assert!(e.contains("plumb_bob") && e.contains("4 coefficients"), "{e}");
        let e = camera_model(&CameraInfo { distortion_model: "equidistant".into(), d: vec![0.0; 4], ..info() });
        assert!(e.unwrap_err().contains("equidistant"));
        let mut skew = info();
        skew.k[1] = 3.0;
        assert!(camera_model(&skew).unwrap_err().starts_with("k:"));
        let mut nan = info();
        nan.k[0] = f64::NAN;
        assert!(camera_model(&nan).unwrap_err().starts_with("k:"));
        assert!(camera_model(&CameraInfo { binning_x: 2, ..info() }).unwrap_err().contains("binning"));
        let mut roi = info();
        roi.roi.width = 640;
        assert!(camera_model(&roi).unwrap_err().starts_with("roi"));
        let mut zero = info();
        zero.k[0] = 0.0;
        assert!(camera_model(&zero).is_err());
        let mut rational = CameraInfo { distortion_model: "rational_polynomial".into(), ..info() };
        rational.d.extend([0.2, 0.0, 0.0]);
        assert!(camera_model(&rational).is_err());
    }
}
