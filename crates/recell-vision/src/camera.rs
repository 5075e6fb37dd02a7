//! Pinhole camera with Brown–Conrady distortion (OpenCV's five-coefficient
//! model `k1, k2, p1, p2, k3`), read from TOML.
//!
//! ```toml
//! # Intel RealSense D435 colour stream at 1280×720
//! width = 1280
//! height = 720
//! fx = 910.0
//! fy = 910.0
//! cx = 640.0
//! cy = 360.0
//! [distortion]   # optional, all default to 0
//! k1 = 0.0
//! k2 = 0.0
//! p1 = 0.0
//! p2 = 0.0
//! k3 = 0.0
//! ```

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::VisionError;

/// Brown–Conrady distortion coefficients in OpenCV's order.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Distortion {
    /// Radial r² coefficient.
    #[serde(default)]
    pub k1: f64,
    /// Radial r⁴ coefficient.
    #[serde(default)]
    pub k2: f64,
    /// First tangential coefficient.
    #[serde(default)]
    pub p1: f64,
    /// Second tangential coefficient.
    #[serde(default)]
    pub p2: f64,
    /// Radial r⁶ coefficient.
    #[serde(default)]
    pub k3: f64,
}

impl Distortion {
    /// Whether every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        [self.k1, self.k2, self.p1, self.p2, self.k3].iter().all(|&v| v == 0.0)
    }

    /// Distorts normalised image coordinates.
    #[inline]
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        (xd, yd)
    }
}

/// A calibrated camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraModel {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x in pixels.
    pub fx: f64,
    /// Focal length along y in pixels.
    pub fy: f64,
    /// Principal point x in pixels (OpenCV convention: pixel centres at integers).
    pub cx: f64,
    /// Principal point y in pixels.
    pub cy: f64,
    /// Lens distortion.
    #[serde(default)]
    pub distortion: Distortion,
}

impl CameraModel {
    /// An ideal camera with a horizontal field of view and square pixels,
    /// principal point at the image centre.
    pub fn ideal(width: u32, height: u32, horizontal_fov_rad: f64) -> Self {
        let fx = 0.5 * f64::from(width) / (0.5 * horizontal_fov_rad).tan();
        Self {
            width,
            height,
            fx,
            fy: fx,
            cx: 0.5 * f64::from(width) - 0.5,
            cy: 0.5 * f64::from(height) - 0.5,
            distortion: Distortion::default(),
        }
    }

    /// Parses and validates a camera file.
    pub fn from_toml_str(text: &str) -> Result<Self, VisionError> {
        let model: CameraModel =
            toml::from_str(text).map_err(|e| VisionError::Parse { what: "camera file", reason: e.to_string() })?;
        // Ranges of every number (recell_core::limits): a focal length of
        // 10⁶ px or a 16384-pixel side are beyond any real camera, and the
        // image size sets what rendering and detection allocate.
        use recell_core::limits::{Range, check_count};
        let bad = |e: recell_core::limits::OutOfRange| VisionError::InvalidField {
            field: e.field.clone(),
            reason: e.to_string(),
        };
        check_count("width", model.width.into(), 1, 16_384, None).map_err(bad)?;
        check_count("height", model.height.into(), 1, 16_384, None).map_err(bad)?;
        check_count("width × height", u64::from(model.width) * u64::from(model.height), 1, 100_000_000, None)
            .map_err(bad)?;
        let focal = Range::above(0.0, 1e6, "px");
        focal.check("fx", model.fx).map_err(bad)?;
        focal.check("fy", model.fy).map_err(bad)?;
        let d = model.distortion;
        Range::closed(-1e3, 1e3, "")
            .check_all("distortion [k1, k2, p1, p2, k3]", &[d.k1, d.k2, d.p1, d.p2, d.k3])
            .map_err(bad)?;
        model.validate()?;
        Ok(model)
    }

    /// Checks that the intrinsics describe a camera that can exist.
    pub fn validate(&self) -> Result<(), VisionError> {
        let bad = |field: &str, reason: String| Err(VisionError::InvalidField { field: field.into(), reason });
        if self.width == 0 || self.height == 0 {
            return bad("width/height", format!("image size {}x{} must be positive", self.width, self.height));
        }
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !v.is_finite() || v <= 0.0 {
                return bad(name, format!("focal length {v} must be a positive number of pixels"));
            }
        }
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        if !self.cx.is_finite() || self.cx < 0.0 || self.cx > w {
            return bad("cx", format!("principal point {} must lie inside the image width 0..{w}", self.cx));
        }
        if !self.cy.is_finite() || self.cy < 0.0 || self.cy > h {
            return bad("cy", format!("principal point {} must lie inside the image height 0..{h}", self.cy));
        }
        let d = self.distortion;
        for (name, v) in [
            ("distortion.k1", d.k1),
            ("distortion.k2", d.k2),
            ("distortion.p1", d.p1),
            ("distortion.p2", d.p2),
            ("distortion.k3", d.k3),
        ] {
            if !v.is_finite() {
                return bad(name, format!("{v} is not a finite number"));
            }
        }
        // The radial mapping must grow monotonically out to the image corners,
        // otherwise two rays land on one pixel and undistortion is ambiguous.
        let corner_x = (self.cx.max(w - self.cx)) / self.fx;
        let corner_y = (self.cy.max(h - self.cy)) / self.fy;
        let r_max = (corner_x * corner_x + corner_y * corner_y).sqrt();
        let mut previous = 0.0;
        for i in 1..=200 {
            let r = r_max * f64::from(i) / 200.0;
            let r2 = r * r;
            let rd = r * (1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3)));
            if rd <= previous {
                return bad(
                    "distortion",
                    format!(
                        "the radial distortion folds back at {:.0} px from the principal point (inside the image)",
                        r * self.fx
                    ),
                );
            }
            previous = rd;
        }
        Ok(())
    }

    /// Projects a point in the camera frame (z forward) to pixels; None
    /// behind the camera.
    #[inline]
    pub fn project(&self, p: &Point3<f64>) -> Option<[f64; 2]> {
        if p.z <= 1e-9 {
            return None;
        }
        let (xd, yd) = self.distortion.apply(p.x / p.z, p.y / p.z);
        Some([self.fx * xd + self.cx, self.fy * yd + self.cy])
    }

    /// Normalised undistorted coordinates (x/z, y/z) of a pixel, by
    /// fixed-point iteration as OpenCV's `undistortPoints`.
    pub fn undistort(&self, pixel: [f64; 2]) -> [f64; 2] {
        let xd = (pixel[0] - self.cx) / self.fx;
        let yd = (pixel[1] - self.cy) / self.fy;
        if self.distortion.is_zero() {
            return [xd, yd];
        }
        let d = self.distortion;
        let (mut x, mut y) = (xd, yd);
        for _ in 0..30 {
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
            let dx = 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x);
            let dy = d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y;
            let (nx, ny) = ((xd - dx) / radial, (yd - dy) / radial);
            let change = (nx - x).abs() + (ny - y).abs();
            x = nx;
            y = ny;
            if change < 1e-14 {
                break;
            }
        }
        [x, y]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const D435: &str = "width = 1280\nheight = 720\nfx = 910.0\nfy = 908.0\ncx = 641.5\ncy = 362.0\n[distortion]\nk1 = 0.12\nk2 = -0.25\np1 = 0.001\np2 = -0.0005\nk3 = 0.1\n";

    #[test]
    fn project_then_undistort_round_trips() {
        let cam = CameraModel::from_toml_str(D435).unwrap();
        for p in [Point3::new(0.3, -0.2, 1.0), Point3::new(-0.5, 0.25, 0.9), Point3::new(0.0, 0.0, 2.0)] {
            let px = cam.project(&p).unwrap();
            let n = cam.undistort(px);
            assert!((n[0] - p.x / p.z).abs() < 1e-10 && (n[1] - p.y / p.z).abs() < 1e-10);
        }
        assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn impossible_cameras_are_rejected_with_the_field_named() {
        let cases = [
            ("width = 1280\nheight = 720\nfx = -910.0\nfy = 910.0\ncx = 640.0\ncy = 360.0\n", "fx"),
            ("width = 1280\nheight = 720\nfx = 910.0\nfy = 910.0\ncx = 1640.0\ncy = 360.0\n", "cx"),
            ("width = 0\nheight = 720\nfx = 910.0\nfy = 910.0\ncx = 640.0\ncy = 360.0\n", "width"),
            (
                "width = 1280\nheight = 720\nfx = 910.0\nfy = 910.0\ncx = 640.0\ncy = 360.0\n[distortion]\nk1 = -2.0\n",
                "distortion",
            ),
        ];
        for (text, field) in cases {
            let err = CameraModel::from_toml_str(text).unwrap_err();
            assert!(err.to_string().contains(field), "{err} should name {field}");
        }
        let err = CameraModel::from_toml_str("width = 1280\nfx = 1.0").unwrap_err();
        assert!(matches!(err, VisionError::Parse { .. }), "{err}");
        let err = CameraModel::from_toml_str(&format!("{D435}focal = 3\n")).unwrap_err();
        assert!(err.to_string().contains("focal"), "{err}");
    }
}
