//! Files written by OpenCV 5.1 (`tools/aruco_files.py`, committed under
//! tests/data/opencv_files): dictionaries from `writeDictionary` and the
//! header variants of older versions, marker images from
//! `generateImageMarker`, and `writeDetectorParameters` output.

use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use recell_vision::dictionary::Dictionary;
use recell_vision::opencv_params::{self, NoteKind};
use recell_vision::render::{RenderOptions, SceneMarker, marker_image, projected_corners, render_scene};
use recell_vision::{CameraModel, Detector, DetectorParams, DictionaryName};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opencv_files").join(name)
}

fn read(name: &str) -> String {
    std::fs::read_to_string(data(name)).unwrap()
}

fn dictionary(name: &str) -> Dictionary {
    Dictionary::from_opencv_yaml(&read(name), name).unwrap()
}

/// OpenCV's bits of every marker, read off the images it draws.
fn opencv_codes(bits_file: &str) -> Vec<u64> {
    read(bits_file).lines().map(|l| u64::from_str_radix(l.trim(), 2).unwrap()).collect()
}

const MADE: [(&str, usize, usize); 6] = [
    ("dict_3x3_6", 3, 6),
    ("dict_4x4_40", 4, 40),
    ("dict_5x5_60", 5, 60),
    ("dict_6x6_25", 6, 25),
    ("dict_7x7_12", 7, 12),
    ("dict_8x8_30", 8, 30),
];

#[test]
fn extended_dictionaries_equal_opencv_bits_for_every_size() {
    for (base, size, count) in MADE {
        let d = dictionary(&format!("{base}.yml"));
        assert_eq!((d.marker_size, d.len()), (size, count), "{base}");
        assert_eq!(d.codes, opencv_codes(&format!("{base}.bits")), "{base}");
        assert!(d.max_correction_bits > 0, "{base}: extendDictionary computes maxCorrectionBits");
    }
}

#[test]
fn rendered_markers_equal_opencv_images_pixel_for_pixel() {
    for (base, size, count) in MADE {
        let d = dictionary(&format!("{base}.yml"));
        let id = count as u32 - 1;
        let png = image::open(data(&format!("{base}_id{id}.png"))).unwrap().to_luma8();
        let ours = marker_image(&d, id, (size + 2) * 10, 1).unwrap();
        assert_eq!((ours.width as u32, ours.height as u32), png.dimensions(), "{base}");
        assert_eq!(ours.data, png.into_raw(), "{base}");
    }
}

#[test]
fn a_written_predefined_dictionary_equals_the_built_in_table() {
    let d = dictionary("predefined_6x6_100.yml");
    let built_in = DictionaryName::Dict6x6_100.dictionary();
    assert_eq!((&d.codes, d.max_correction_bits), (&built_in.codes, built_in.max_correction_bits));
}

#[test]
fn every_opencv_version_variant_reads_the_same() {
    let reference = dictionary("dict_4x4_40.yml");
    for variant in ["variant_opencv4.yml", "variant_opencv3.yml"] {
        let d = dictionary(variant);
        assert_eq!((&d.codes, d.max_correction_bits), (&reference.codes, reference.max_correction_bits), "{variant}");
    }
    // Without maxCorrectionBits OpenCV reads 0, and so does recell.
    let d = dictionary("variant_no_correction_bits.yml");
    assert_eq!((&d.codes, d.max_correction_bits), (&reference.codes, 0));
    // Written under a name: the name is the dictionary's.
    let d = dictionary("named_5x5_10.yml");
    assert_eq!(d.name, "my_markers");
    assert_eq!(d.codes, opencv_codes("named_5x5_10.bits"));
}

#[test]
fn dictionaries_round_trip_through_the_opencv_format() {
    for (base, _, _) in MADE {
        let d = dictionary(&format!("{base}.yml"));
        let back = Dictionary::from_opencv_yaml(&d.to_opencv_yaml(), &d.name).unwrap();
        assert_eq!(back, d, "{base}");
    }
    for name in DictionaryName::ALL {
        let d = name.dictionary();
        let back = Dictionary::from_opencv_yaml(&d.to_opencv_yaml(), &d.name).unwrap();
        assert_eq!(&back, d, "{name}");
    }
}

#[test]
fn markers_of_file_dictionaries_are_detected_from_3x3_to_8x8() {
    let cam = CameraModel::ideal(1280, 720, 69f64.to_radians());
    let facing = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    for (base, _, count) in MADE {
        let d = Arc::new(dictionary(&format!("{base}.yml")));
        let ids = [0, count as u32 / 2, count as u32 - 1];
        let markers: Vec<SceneMarker> = ids
            .iter()
            .enumerate()
            .map(|(i, &id)| SceneMarker {
                id,
                side: 0.09,
                camera_from_marker: Isometry3::from_parts(
                    Translation3::new(-0.25 + 0.25 * i as f64, 0.02, 0.75),
                    facing * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.3 * (i as f64 - 1.0)),
                ),
                margin_cells: 1.5,
            })
            .collect();
        let options = RenderOptions { noise_sigma: 2.0, blur_sigma_px: 0.6, ..RenderOptions::default() };
        let img = render_scene(&cam, &d, &markers, &options).unwrap();
        let found = Detector::with_dictionary(d.clone(), DetectorParams::default()).unwrap().detect(&img);
        let mut found_ids: Vec<u32> = found.iter().map(|f| f.id).collect();
        found_ids.dedup();
        assert_eq!(found_ids, ids.to_vec(), "{base}");
        for (f, m) in found.iter().zip(&markers) {
            let truth = projected_corners(&cam, m).unwrap();
            for (a, b) in f.corners.iter().zip(&truth) {
                assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 0.3, "{base} id {}: {a:?} vs {b:?}", f.id);
            }
        }
    }
}

/// A valid 3x3 file with one line replaced (or appended when `line` is past the end).
fn edited(line: usize, text: &str) -> String {
    let mut lines: Vec<String> = read("dict_3x3_6.yml").lines().map(String::from).collect();
    if line <= lines.len() {
        lines[line - 1] = text.to_string();
    } else {
        lines.push(text.to_string());
    }
    lines.join("\n") + "\n"
}

#[test]
fn each_malformed_dictionary_is_refused_naming_the_field() {
    let original = read("dict_3x3_6.yml");
    assert!(original.lines().nth(5).unwrap().starts_with("marker_0:"), "line 6 holds marker_0");
    let cases = [
        (edited(6, "marker_0: \"0011010\""), "line 6: marker_0: 7 bits, expected 9"),
        (edited(6, "marker_0: \"0011010101\""), "line 6: marker_0: 10 bits, expected 9"),
        (edited(6, "marker_0: \"00110101x\""), "line 6: marker_0: 'x' is not a bit"),
        (
            edited(7, &original.lines().nth(5).unwrap().replace("marker_0", "marker_1")),
            "line 7: marker_1: is marker_0 again",
        ),
        (edited(4, "markersize: 0"), "line 4: markersize: 0 bits per side, expected 3 to 8"),
        (edited(4, "markersize: 9"), "line 4: markersize: 9 bits per side"),
        (edited(3, "nmarkers: 0"), "line 3: nmarkers: 0: a dictionary needs at least one marker"),
        (edited(3, "nmarkers: 7"), "marker_6: missing"),
        (edited(3, "nmarkers: 5"), "line 11: marker_5: beyond nmarkers 5"),
        (edited(5, "maxCorrectionBits: -1"), "line 5: maxCorrectionBits: -1, expected 0 to 9"),
        (edited(3, "nmarkers: six"), "line 3: nmarkers: 'six' is not an integer"),
        (edited(12, "colour: red"), "line 12: colour: not a field of an OpenCV dictionary"),
        (edited(12, "marker_2: \"000000000\""), "line 12: marker_2: given twice"),
        ("%YAML:1.0\nmarkersize: 4\n".to_string(), "nmarkers: missing"),
        ("%YAML:1.0\nnmarkers: 1\nmarker_0: \"0\n".to_string(), "line 3: a string without its closing"),
    ];
    for (text, words) in cases {
        let e = Dictionary::from_opencv_yaml(&text, "test").unwrap_err().to_string();
        assert!(e.contains(words), "expected '{words}', got '{e}'");
    }
}

#[test]
fn huge_marker_counts_are_refused_and_big_files_read_in_linear_time() {
    // Regression (recell-fuzz `opencv-dict-yaml`): nmarkers = 507154226942507
    // reserved 4 PB before the first marker was read (an abort).
    let e = Dictionary::from_opencv_yaml(&edited(3, "nmarkers: 507154226942507"), "t").unwrap_err().to_string();
    assert!(e.contains("line 3: nmarkers: 507154226942507: more than the 4096 markers"), "{e}");
    // 4096 distinct 8×8 markers: each key and each code is looked up once.
    let mut text = String::from("%YAML:1.0\n---\nnmarkers: 4096\nmarkersize: 8\nmaxCorrectionBits: 0\n");
    for id in 0..4096u64 {
        let code = id.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        let bits: String = (0..64).map(|k| if (code >> (63 - k)) & 1 == 1 { '1' } else { '0' }).collect();
        text += &format!("marker_{id}: \"{bits}\"\n");
    }
    let d = Dictionary::from_opencv_yaml(&text, "big").unwrap();
    assert_eq!(d.len(), 4096);
}

#[test]
fn a_marker_equal_to_another_turned_is_refused() {
    // marker_1 is marker_0 read a quarter turn round.
    let d = dictionary("dict_3x3_6.yml");
    let turned = recell_vision::dictionary::rotate_code(d.codes[0], 3);
    let bits: String = (0..9).map(|k| if (turned >> (8 - k)) & 1 == 1 { '1' } else { '0' }).collect();
    let e = Dictionary::from_opencv_yaml(&edited(7, &format!("marker_1: \"{bits}\"")), "t").unwrap_err().to_string();
    assert!(e.contains("line 7: marker_1: is marker_0 turned by"), "{e}");
}

#[test]
fn opencv_default_detector_parameters_map_onto_recell() {
    let p = opencv_params::from_opencv_yaml(&read("detector_params_default.yml")).unwrap();
    assert_eq!(p.params.threshold_windows, vec![3, 13, 23]);
    assert_eq!(p.params.threshold_constant, 7.0);
    assert_eq!(p.params.error_correction_rate, 0.6);
    assert_eq!(p.params.max_border_error_rate, 0.35);
    assert!(!p.params.refine_corners, "cornerRefinementMethod 0 is NONE");
    assert_eq!(p.mapped.len(), 14);
    assert!(p.notes.iter().all(|n| n.kind == NoteKind::NoEquivalent), "{:?}", p.notes);
    let keys: Vec<&str> = p.notes.iter().map(|n| n.key.as_str()).collect();
    assert!(keys.contains(&"minOtsuStdDev") && keys.contains(&"useAruco3Detection"), "{keys:?}");
}

#[test]
fn tuned_detector_parameters_and_an_unknown_key_are_reported() {
    let mut text = read("detector_params_tuned.yml");
    text += "adaptiveThreshWinSize: 21\n";
    let lines = text.lines().count();
    let p = opencv_params::from_opencv_yaml(&text).unwrap();
    assert_eq!(p.params.threshold_windows, vec![5, 13, 21, 29]);
    assert_eq!(p.params.threshold_constant, 9.0);
    assert_eq!(p.params.min_perimeter_rate, 0.02);
    assert_eq!(p.params.polygon_accuracy_rate, 0.05);
    assert_eq!(p.params.error_correction_rate, 0.3);
    assert_eq!(p.params.cell_margin, 0.2);
    assert_eq!(p.params.max_border_error_rate, 0.25);
    assert!(p.params.refine_corners);
    let unknown: Vec<_> = p.notes.iter().filter(|n| n.kind == NoteKind::Unknown).collect();
    assert_eq!(unknown.len(), 1);
    assert_eq!((unknown[0].key.as_str(), unknown[0].line), ("adaptiveThreshWinSize", lines));
    // The tuned parameters run.
    Detector::new(DictionaryName::Dict6x6_100, p.params).unwrap();
}

#[test]
fn an_aruco_detector_file_gives_both_its_dictionary_and_its_parameters() {
    let text = read("aruco_detector.yml");
    let d = Dictionary::from_opencv_yaml(&text, "x").unwrap();
    assert_eq!(d.name, "detector");
    assert_eq!(d.codes, DictionaryName::Dict4x4_50.dictionary().codes);
    let p = opencv_params::from_opencv_yaml(&text).unwrap();
    assert_eq!(p.params.error_correction_rate, 0.3, "the detector's errorCorrectionRate, not the refiner's");
    assert_eq!(p.params.threshold_windows, vec![5, 13, 21, 29]);
    let repeated: Vec<_> = p.notes.iter().filter(|n| n.kind == NoteKind::Repeated).collect();
    assert_eq!(repeated.len(), 1);
    assert!(repeated[0].text.contains("RefineParameters"), "{}", repeated[0].text);
    assert!(p.notes.iter().any(|n| n.key == "marker_49"), "dictionary fields are noted");
}
