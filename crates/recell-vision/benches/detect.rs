//! Detection time on rendered 1280×720 and 1920×1080 frames with six
//! DICT_6X6_100 markers (0.067 m) at 0.5–2 m, blur and noise. The OpenCV peer
//! runs on the same images from `tools/aruco_eval.py` (see the README).

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use recell_vision::render::{RenderOptions, SceneMarker, render_scene};
use recell_vision::{CameraModel, Detector, DetectorParams, DictionaryName};

fn scene(width: u32, height: u32) -> (recell_vision::GrayImage, usize) {
    let camera = CameraModel::ideal(width, height, 69f64.to_radians());
    let dict = DictionaryName::Dict6x6_100.dictionary();
    let markers: Vec<SceneMarker> = (0..6)
        .map(|i| {
            let f = f64::from(i);
            SceneMarker {
                id: i * 7,
                side: 0.067,
                camera_from_marker: Isometry3::from_parts(
                    Translation3::new(-0.45 + 0.18 * f, -0.1 + 0.05 * (f % 3.0), 0.5 + 0.3 * f),
                    UnitQuaternion::from_euler_angles(
                        std::f64::consts::PI + 0.3 * (f - 2.5) / 2.5,
                        0.4 * ((f % 2.0) - 0.5),
                        0.2 * f,
                    ),
                ),
                margin_cells: 1.5,
            }
        })
        .collect();
    let options =
        RenderOptions { blur_sigma_px: 0.8, noise_sigma: 3.0, light_gradient: 0.3, ..RenderOptions::default() };
    (render_scene(&camera, dict, &markers, &options).expect("render"), markers.len())
}

fn bench(c: &mut Criterion) {
    for (w, h) in [(1280, 720), (1920, 1080)] {
        let (image, expected) = scene(w, h);
        let mut detector = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default()).expect("detector");
        let found = detector.detect(&image).len();
        assert_eq!(found, expected, "benchmark scene must be fully detected");
        c.bench_function(&format!("detect_6x6_100_{w}x{h}"), |b| {
            b.iter(|| detector.detect(std::hint::black_box(&image)))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
