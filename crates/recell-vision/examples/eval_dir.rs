//! Detection over a folder for `tools/aruco_eval.py`: decodes every PNG/JPEG
//! first, then times detection alone (five runs per image, one thread; the
//! median as `ms`, the fastest as `ms_min`) and prints one JSON document with
//! ids, corners and poses.
//!
//! `cargo run --release -p recell-vision --example eval_dir -- DIR CAMERA.toml [MARKER_SIZE]`

use std::time::Instant;

use recell_vision::pose::solve_square;
use recell_vision::{CameraModel, Detector, DetectorParams, DictionaryName, GrayImage};
use serde_json::json;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: eval_dir DIR CAMERA.toml [MARKER_SIZE]".into());
    }
    let camera = CameraModel::from_toml_str(&std::fs::read_to_string(&args[2])?)?;
    let side: f64 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(0.067);
    let mut paths: Vec<_> = std::fs::read_dir(&args[1])?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "png" || e == "jpg"))
        .collect();
    paths.sort();
    let images: Vec<GrayImage> = paths
        .iter()
        .map(|p| {
            let g = image::open(p).expect("decodable image").to_luma8();
            GrayImage::from_raw(g.width() as usize, g.height() as usize, g.into_raw()).expect("size")
        })
        .collect();
    let mut detector = Detector::new(DictionaryName::Dict6x6_100, DetectorParams::default())?;
    let mut out = Vec::new();
    for (path, img) in paths.iter().zip(&images) {
        let mut runs = Vec::new();
        let mut found = Vec::new();
        for _ in 0..5 {
            let t = Instant::now();
            found = detector.detect(img);
            runs.push(t.elapsed().as_secs_f64() * 1e3);
        }
        runs.sort_by(f64::total_cmp);
        let markers: Vec<_> = found
            .iter()
            .map(|d| {
                let tvec = solve_square(&camera, &d.corners, side)
                    .ok()
                    .map(|p| p.best.camera_from_marker.translation.vector)
                    .map(|t| [t.x, t.y, t.z]);
                json!({"id": d.id, "corners": d.corners, "bit_errors": d.bit_errors, "tvec": tvec})
            })
            .collect();
        out.push(json!({"image": path.display().to_string(), "ms": runs[2], "ms_min": runs[0], "markers": markers}));
    }
    println!("{}", json!({ "images": out }));
    Ok(())
}
