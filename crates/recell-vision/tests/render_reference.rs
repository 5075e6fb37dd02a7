//! The synthetic camera against a brute-force reference: every pixel
//! sampled `k × k` times, every sub-sample undistorted on its own and
//! tested against every marker and every ball over the whole image (the
//! renderer samples only the pixels whose sub-samples can differ). On
//! scenes with lens distortion, tilted, overlapping, near and far markers
//! and balls in front of, across and behind the paper, the images must
//! agree pixel for pixel within one grey level, and the detector must find
//! the same markers at the same corners (within 0.02 px).

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use recell_vision::dictionary::Dictionary;
use recell_vision::render::{
    Occluder, RayCache, RenderOptions, SceneMarker, add_noise, gaussian_blur, marker_cells, render_scene_occluded,
    render_scene_occluded_cached,
};
use recell_vision::{CameraModel, Detector, DetectorParams, DictionaryName, GrayImage};

/// The light's strength at column `x` (as the renderer's).
fn light(options: &RenderOptions, x: usize, w: usize) -> f64 {
    1.0 + options.light_gradient * (x as f64 / w as f64 - 0.5)
}

/// Sub-sample (`sx`, `sy`) of pixel (`x`, `y`).
fn sub_sample(x: usize, y: usize, sx: usize, sy: usize, inv_k: f64) -> [f64; 2] {
    [x as f64 - 0.5 + (sx as f64 + 0.5) * inv_k, y as f64 - 0.5 + (sy as f64 + 0.5) * inv_k]
}

/// Every pixel of the image, every sub-sample, every marker, every ball
/// (blur and noise, applied to the whole image, come after);
/// `rays` holds the undistorted ray of every sub-sample (see [`rays`]).
fn reference(
    rays: &[[f64; 2]],
    camera: &CameraModel,
    dictionary: &Dictionary,
    markers: &[SceneMarker],
    occluders: &[Occluder],
    options: &RenderOptions,
) -> GrayImage {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut img = GrayImage::filled(w, h, options.background);
    let mut paper_depth = vec![f64::INFINITY; w * h];
    let mut order: Vec<&SceneMarker> = markers.iter().collect();
    order.sort_by(|a, b| {
        b.camera_from_marker.translation.vector.norm().total_cmp(&a.camera_from_marker.translation.vector.norm())
    });
    let k = options.supersampling.max(1);
    let total = (k * k) as f64;
    for marker in order {
        let cells = marker_cells(dictionary, marker.id, 1).unwrap();
        let n_cells = cells.len() as f64;
        let half_paper = 0.5 * marker.side * (1.0 + 2.0 * marker.margin_cells / n_cells);
        let corners_in_front = [[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]]
            .iter()
            .all(|[u, v]| (marker.camera_from_marker * Point3::new(u * half_paper, v * half_paper, 0.0)).z > 1e-9);
        if !corners_in_front {
            continue;
        }
        let r = marker.camera_from_marker.rotation.to_rotation_matrix().into_inner();
        let t = marker.camera_from_marker.translation.vector;
        let plane_to_image = Matrix3::from_columns(&[r.column(0).into_owned(), r.column(1).into_owned(), t]);
        let image_to_plane = plane_to_image.try_inverse().unwrap();
        let half = 0.5 * marker.side;
        for y in 0..h {
            for x in 0..w {
                let (mut hits, mut sum) = (0usize, 0.0);
                for sy in 0..k {
                    for sx in 0..k {
                        let n = rays[((y * w + x) * k + sy) * k + sx];
                        let q = image_to_plane * Vector3::new(n[0], n[1], 1.0);
                        if q.z.abs() < 1e-15 || (plane_to_image * Vector3::new(q.x / q.z, q.y / q.z, 1.0)).z <= 0.0 {
                            continue;
                        }
                        let (mx, my) = (q.x / q.z, q.y / q.z);
                        if mx.abs() > half_paper || my.abs() > half_paper {
                            continue;
                        }
                        hits += 1;
                        let d = &mut paper_depth[y * w + x];
                        *d = d.min(r[(2, 0)] * mx + r[(2, 1)] * my + t.z);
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
                    let value = (sum * light(options, x, w) + old * (total - hits as f64)) / total;
                    img.data[idx] = value.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    }
    for o in occluders {
        let c = o.center.coords;
        let cc = c.norm_squared() - o.radius * o.radius;
        if cc <= 0.0 {
            continue;
        }
        for y in 0..h {
            for x in 0..w {
                // Only the paper is in the scene: a ball shows where it hides paper.
                let behind = paper_depth[y * w + x];
                if behind == f64::INFINITY {
                    continue;
                }
                let mut hits = 0usize;
                for sy in 0..k {
                    for sx in 0..k {
                        let n = rays[((y * w + x) * k + sy) * k + sx];
                        let d = Vector3::new(n[0], n[1], 1.0);
                        let (a, b) = (d.norm_squared(), d.dot(&c));
                        let disc = b * b - a * cc;
                        if disc < 0.0 {
                            continue;
                        }
                        let s_near = (b - disc.sqrt()) / a;
                        if s_near > 0.0 && s_near < behind {
                            hits += 1;
                        }
                    }
                }
                if hits > 0 {
                    let idx = y * w + x;
                    let old = f64::from(img.data[idx]);
                    let value = (o.grey * light(options, x, w) * hits as f64 + old * (total - hits as f64)) / total;
                    img.data[idx] = value.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    }
    img
}

/// The undistorted ray of every sub-sample, pixel by pixel, row by row.
fn rays(camera: &CameraModel, k: usize) -> Vec<[f64; 2]> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut out = Vec::with_capacity(w * h * k * k);
    for y in 0..h {
        for x in 0..w {
            for sy in 0..k {
                for sx in 0..k {
                    out.push(camera.undistort(sub_sample(x, y, sx, sy, 1.0 / k as f64)));
                }
            }
        }
    }
    out
}

/// A RealSense-like camera with strong lens distortion (more than the
/// bundled D435's), 640 × 360 so that the reference stays quick.
fn distorted_camera() -> CameraModel {
    CameraModel::from_toml_str(
        "width = 640\nheight = 360\nfx = 455.0\nfy = 454.0\ncx = 320.5\ncy = 181.0\n\
         [distortion]\nk1 = 0.12\nk2 = -0.25\np1 = 0.001\np2 = -0.0005\nk3 = 0.1\n",
    )
    .unwrap()
}

/// A marker facing the camera from `z` m ahead at (`x`, `y`), tilted by
/// `tilt` rad about its x axis and turned by `turn` about its normal.
fn marker(id: u32, x: f64, y: f64, z: f64, tilt: f64, turn: f64) -> SceneMarker {
    SceneMarker {
        id,
        side: 0.067,
        camera_from_marker: Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI + tilt)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn),
        ),
        margin_cells: 1.5,
    }
}

fn ball(x: f64, y: f64, z: f64, radius: f64) -> Occluder {
    Occluder { center: Point3::new(x, y, z), radius, grey: 70.0 }
}

/// The scenes: name, markers, balls, and the largest difference allowed
/// before blur and noise. A ball that cuts through the paper may differ by
/// one sub-sample (1/16 of its contrast to the paper) along the cut: the
/// renderer takes the depth of a pixel wholly on one marker from its
/// corners, not from its sub-samples, a few micrometres nearer.
fn scenes() -> Vec<(&'static str, Vec<SceneMarker>, Vec<Occluder>, u8)> {
    vec![
        ("one marker, near and turned", vec![marker(3, 0.02, -0.01, 0.35, 0.3, 0.4)], vec![], 0),
        (
            "a strip at the image's edge, overlapping, tilted",
            vec![
                marker(0, -0.30, 0.10, 0.8, 0.9, 0.0),
                marker(1, -0.22, 0.12, 0.75, 0.9, 0.1),
                marker(2, 0.35, -0.15, 0.7, -0.6, 3.0),
                marker(4, 0.0, 0.0, 1.6, 0.2, -0.7),
            ],
            vec![],
            0,
        ),
        (
            "balls in front of and behind the paper",
            vec![marker(5, -0.08, 0.0, 0.6, 0.4, 0.2), marker(6, 0.09, 0.03, 0.65, -0.3, 1.0)],
            vec![
                // Half over marker 5, in front of it.
                ball(-0.1, 0.0, 0.4, 0.02),
                // Behind both.
                ball(0.0, 0.0, 1.2, 0.3),
                // Reaching behind the camera's image plane.
                ball(0.2, 0.1, 0.01, 0.05),
                // Small, between the markers.
                ball(0.0, 0.01, 0.3, 0.004),
            ],
            0,
        ),
        (
            "a ball through the paper",
            vec![marker(5, -0.08, 0.0, 0.6, 0.4, 0.2), marker(6, 0.09, 0.03, 0.65, -0.3, 1.0)],
            // Through marker 6's plane: partly in front, partly behind.
            vec![ball(0.09, 0.03, 0.65, 0.03)],
            12,
        ),
    ]
}

#[test]
fn the_renderer_matches_the_brute_force_reference() {
    let camera = distorted_camera();
    let dict = DictionaryName::Dict6x6_100.dictionary();
    let mut detector = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).unwrap();
    let rays = rays(&camera, RenderOptions::default().supersampling);
    for (name, markers, balls, allowed) in scenes() {
        let sharp_options = RenderOptions { light_gradient: 0.2, ..RenderOptions::default() };
        let sharp = reference(&rays, &camera, dict, &markers, &balls, &sharp_options);
        for options in [
            RenderOptions { light_gradient: 0.2, ..RenderOptions::default() },
            RenderOptions {
                light_gradient: 0.2,
                blur_sigma_px: 0.7,
                noise_sigma: 2.0,
                seed: 9,
                ..RenderOptions::default()
            },
        ] {
            let fast = render_scene_occluded(&camera, dict, &markers, &balls, &options).unwrap();
            let mut slow = sharp.clone();
            if options.blur_sigma_px > 0.0 {
                gaussian_blur(&mut slow, options.blur_sigma_px);
            }
            if options.noise_sigma > 0.0 {
                add_noise(&mut slow, options.noise_sigma, options.seed);
            }
            let diff: Vec<u8> = fast.data.iter().zip(&slow.data).map(|(a, b)| a.abs_diff(*b)).collect();
            let worst = diff.iter().copied().max().unwrap();
            let differing = diff.iter().filter(|&&d| d > 0).count();
            let unblurred = options.blur_sigma_px == 0.0;
            if unblurred {
                assert!(worst <= allowed, "{name}: a pixel differs by {worst} grey levels");
            }
            // Where a ball cuts the paper: a thin curve of pixels at most.
            assert!(differing <= if allowed == 0 { 0 } else { 60 }, "{name}: {differing} pixels differ");
            // The image has the scene in it (the test is not vacuous).
            assert!(slow.data.iter().any(|&v| v < 60), "{name}: no ink in the image");
            let (found_fast, found_slow) = (detector.detect(&fast), detector.detect(&slow));
            assert_eq!(
                found_fast.iter().map(|d| d.id).collect::<Vec<_>>(),
                found_slow.iter().map(|d| d.id).collect::<Vec<_>>(),
                "{name}"
            );
            assert!(!found_slow.is_empty(), "{name}: no marker found");
            for (a, b) in found_fast.iter().zip(&found_slow) {
                for (p, q) in a.corners.iter().zip(&b.corners) {
                    let off = (p[0] - q[0]).hypot(p[1] - q[1]);
                    assert!(off < 0.02, "{name}: marker {} corner {off} px off", a.id);
                }
            }
            eprintln!("{name}: {differing} pixels differ, by at most {worst}, {} markers", found_slow.len());
        }
    }
}

/// Rendering with the corner rays kept from image to image changes no
/// pixel: the scenes one after another (their boxes growing and shrinking)
/// with one cache, then again in reverse, then with another lens through
/// the same cache, each image bitwise the one rendered without it.
#[test]
fn the_ray_cache_changes_no_pixel() {
    let dict = DictionaryName::Dict6x6_100.dictionary();
    let options = RenderOptions {
        light_gradient: 0.2,
        blur_sigma_px: 0.7,
        noise_sigma: 2.0,
        seed: 4,
        ..RenderOptions::default()
    };
    let mut other_lens = distorted_camera();
    other_lens.distortion.k1 *= -0.5;
    other_lens.cx += 3.0;
    let mut cache = RayCache::new();
    let mut order: Vec<_> = scenes().into_iter().enumerate().collect();
    order.extend(scenes().into_iter().enumerate().rev());
    let mut compared = 0;
    for camera in [distorted_camera(), other_lens] {
        for (n, (name, markers, balls, _)) in &order {
            let plain = render_scene_occluded(&camera, dict, markers, balls, &options).unwrap();
            let cached = render_scene_occluded_cached(&mut cache, &camera, dict, markers, balls, &options).unwrap();
            assert!(plain.data == cached.data, "scene {n} ({name})");
            compared += 1;
        }
    }
    assert_eq!(compared, 4 * scenes().len());
}
