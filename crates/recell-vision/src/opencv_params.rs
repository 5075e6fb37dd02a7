//! OpenCV's `aruco::DetectorParameters` files mapped onto recell's detector.
//!
//! The file is the YAML that `DetectorParameters::writeDetectorParameters`
//! (or `ArucoDetector::write`, which adds the dictionary and the refine
//! parameters to the same file) writes, in OpenCV 3, 4 or 5 spelling, or a
//! hand-written subset of it. Each OpenCV key is either mapped onto a field of
//! [`DetectorParams`] or has no equivalent in recell's detector; the keys with
//! no equivalent and the keys OpenCV does not know are returned as notes,
//! with their lines, rather than dropped silently. Keys the file leaves out
//! keep recell's defaults.

use crate::VisionError;
use crate::detect::DetectorParams;
use crate::opencv_yaml::{self, Entry, Node};

/// What became of one key of the file.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamNote {
    /// The key as written.
    pub key: String,
    /// Its 1-based line.
    pub line: usize,
    /// Whether OpenCV knows the key.
    pub kind: NoteKind,
    /// What recell does instead.
    pub text: String,
}

/// The kind of a [`ParamNote`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoteKind {
    /// An OpenCV parameter recell's detector has no counterpart for.
    NoEquivalent,
    /// A key that is not an OpenCV detector parameter (OpenCV ignores it too).
    Unknown,
    /// A key already given earlier in the file: the first is used, as in OpenCV.
    Repeated,
}

/// The result of reading an OpenCV parameter file.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenCvParams {
    /// recell's parameters with every mapped value applied.
    pub params: DetectorParams,
    /// The OpenCV keys that were mapped, in file order.
    pub mapped: Vec<String>,
    /// Keys with no equivalent and unknown keys, in file order.
    pub notes: Vec<ParamNote>,
}

/// What recell does where an OpenCV parameter has no counterpart (key, text).
pub const NO_EQUIVALENT: [(&str, &str); 22] = [
    ("minMarkerDistanceRate", "of two nested or overlapping candidates recell keeps the larger one"),
    ("cornerRefinementWinSize", "recell fits a straight line to the whole of each marker edge: no window"),
    ("relativeCornerRefinmentWinSize", "recell fits a straight line to the whole of each marker edge: no window"),
    ("cornerRefinementMaxIterations", "the edge-line fit is solved in closed form: no iterations"),
    ("cornerRefinementMinAccuracy", "the edge-line fit is solved in closed form: no stopping accuracy"),
    (
        "perspectiveRemovePixelPerCell",
        "recell samples each cell through the homography (up to 4 x 4 points), no warped image",
    ),
    ("minOtsuStdDev", "recell requires min_contrast grey levels between the white and the black cells' means"),
    ("aprilTagQuadDecimate", "recell has no AprilTag quad detector (cornerRefinementMethod APRILTAG)"),
    ("aprilTagQuadSigma", "recell has no AprilTag quad detector (cornerRefinementMethod APRILTAG)"),
    ("aprilTagMinClusterPixels", "recell has no AprilTag quad detector (cornerRefinementMethod APRILTAG)"),
    ("aprilTagMaxNmaxima", "recell has no AprilTag quad detector (cornerRefinementMethod APRILTAG)"),
    ("aprilTagCriticalRad", "recell has no AprilTag quad detector (cornerRefinementMethod APRILTAG)"),
    ("aprilTagMaxLineFitMse", "recell has no AprilTag quad detector (cornerRefinementMethod APRILTAG)"),
    ("aprilTagMinWhiteBlackDiff", "recell has no AprilTag quad detector (cornerRefinementMethod APRILTAG)"),
    ("aprilTagDeglitch", "recell has no AprilTag quad detector (cornerRefinementMethod APRILTAG)"),
    ("detectInvertedMarker", "recell finds black-bordered markers only, never inverted (white-bordered) ones"),
    ("useAruco3Detection", "recell always detects at full resolution (no ArUco3 down-scaled pass)"),
    ("minSideLengthCanonicalImg", "recell always detects at full resolution (no ArUco3 down-scaled pass)"),
    ("minMarkerLengthRatioOriginalImg", "recell always detects at full resolution (no ArUco3 down-scaled pass)"),
    ("minGroupDistance", "candidates of all threshold passes are merged by overlap, larger first"),
    ("minRepDistance", "recell has no refineDetectedMarkers step (board-guided search)"),
    ("checkAllOrders", "recell has no refineDetectedMarkers step (board-guided search)"),
];

/// The OpenCV keys that are mapped onto [`DetectorParams`] (`doCornerRefinement`
/// is OpenCV 3.1's spelling of the refinement switch).
pub const MAPPED: [&str; 15] = [
    "adaptiveThreshWinSizeMin",
    "adaptiveThreshWinSizeMax",
    "adaptiveThreshWinSizeStep",
    "adaptiveThreshConstant",
    "minMarkerPerimeterRate",
    "maxMarkerPerimeterRate",
    "polygonalApproxAccuracyRate",
    "minCornerDistanceRate",
    "minDistanceToBorder",
    "cornerRefinementMethod",
    "doCornerRefinement",
    "markerBorderBits",
    "perspectiveRemoveIgnoredMarginPerCell",
    "maxErroneousBitsInBorderRate",
    "errorCorrectionRate",
];

/// Whether `key` is one of OpenCV's detector or refine parameters.
pub fn is_opencv_key(key: &str) -> bool {
    MAPPED.contains(&key) || NO_EQUIVALENT.iter().any(|(k, _)| *k == key)
}

/// Dictionary fields `ArucoDetector::write` puts in the same file.
fn is_dictionary_key(key: &str) -> bool {
    matches!(key, "nmarkers" | "markersize" | "maxCorrectionBits")
        || key.strip_prefix("marker_").is_some_and(|n| n.parse::<u32>().is_ok())
}

/// Reads an OpenCV `DetectorParameters` YAML onto recell's defaults.
pub fn from_opencv_yaml(text: &str) -> Result<OpenCvParams, VisionError> {
    let top = opencv_yaml::parse(text)?;
    // Written under a name (`writeDetectorParameters(fs, name)`): one mapping.
    let fields: &[Entry] = match top.as_slice() {
        [Entry { value: Node::Map(inner), .. }] => inner,
        _ => &top,
    };
    let mut params = DetectorParams::default();
    let mut mapped = Vec::new();
    let mut notes = Vec::new();
    let (mut win_min, mut win_max, mut win_step) = (None, None, None);
    for (i, e) in fields.iter().enumerate() {
        let key = e.key.as_str();
        if let Some(first) = fields[..i].iter().find(|f| f.key == e.key) {
            let text = if key == "errorCorrectionRate" && fields[..i].iter().any(|f| f.key == "minRepDistance") {
                "RefineParameters' errorCorrectionRate (ArucoDetector::write): recell has no refineDetectedMarkers step"
                    .to_string()
            } else {
                format!("repeated: the first, on line {}, is used (as OpenCV does)", first.line)
            };
            notes.push(ParamNote { key: e.key.clone(), line: e.line, kind: NoteKind::Repeated, text });
            continue;
        }
        let known = match key {
            "adaptiveThreshWinSizeMin" => {
                win_min = Some((e, window_int(e)?));
                true
            }
            "adaptiveThreshWinSizeMax" => {
                win_max = Some((e, window_int(e)?));
                true
            }
            "adaptiveThreshWinSizeStep" => {
                win_step = Some((e, window_int(e)?));
                true
            }
            "adaptiveThreshConstant" => {
                params.threshold_constant = finite(e)?;
                true
            }
            "minMarkerPerimeterRate" => {
                params.min_perimeter_rate = non_negative(e)?;
                true
            }
            "maxMarkerPerimeterRate" => {
                params.max_perimeter_rate = non_negative(e)?;
                true
            }
            "polygonalApproxAccuracyRate" => {
                params.polygon_accuracy_rate = non_negative(e)?;
                true
            }
            "minCornerDistanceRate" => {
                params.min_corner_distance_rate = non_negative(e)?;
                true
            }
            "minDistanceToBorder" => {
                params.min_distance_to_border = non_negative(e)?;
                true
            }
            "cornerRefinementMethod" => {
                let method = opencv_yaml::as_int(e)?;
                if !(0..=3).contains(&method) {
                    let reason = format!("{method}, expected 0 (NONE), 1 (SUBPIX), 2 (CONTOUR) or 3 (APRILTAG)");
                    return Err(opencv_yaml::field_error(e, reason));
                }
                // recell's own sub-pixel method (edge-line fit) stands for all three.
                params.refine_corners = method != 0;
                true
            }
            "doCornerRefinement" => {
                params.refine_corners = opencv_yaml::as_bool(e)?;
                true
            }
            "markerBorderBits" => {
                let bits = opencv_yaml::as_int(e)?;
                if bits != 1 {
                    return Err(opencv_yaml::field_error(
                        e,
                        format!("{bits}: recell reads markers with a one-cell black border only"),
                    ));
                }
                true
            }
            "perspectiveRemoveIgnoredMarginPerCell" => {
                let margin = non_negative(e)?;
                if margin >= 0.5 {
                    return Err(opencv_yaml::field_error(e, format!("{margin}, expected below 0.5")));
                }
                params.cell_margin = margin;
                true
            }
            "maxErroneousBitsInBorderRate" => {
                params.max_border_error_rate = non_negative(e)?;
                true
            }
            "errorCorrectionRate" => {
                let rate = non_negative(e)?;
                if rate > 1.0 {
                    return Err(opencv_yaml::field_error(e, format!("{rate}, expected 0 to 1")));
                }
                params.error_correction_rate = rate;
                true
            }
            _ => false,
        };
        if known {
            mapped.push(e.key.clone());
        } else if let Some((_, text)) = NO_EQUIVALENT.iter().find(|(k, _)| *k == key) {
            notes.push(ParamNote {
                key: e.key.clone(),
                line: e.line,
                kind: NoteKind::NoEquivalent,
                text: text.to_string(),
            });
        } else if is_dictionary_key(key) {
            let text = "a dictionary field (ArucoDetector::write): give this file to --dict".to_string();
            notes.push(ParamNote { key: e.key.clone(), line: e.line, kind: NoteKind::NoEquivalent, text });
        } else {
            let text = "not an OpenCV detector parameter (OpenCV ignores it too)".to_string();
            notes.push(ParamNote { key: e.key.clone(), line: e.line, kind: NoteKind::Unknown, text });
        }
    }
    if win_min.is_some() || win_max.is_some() || win_step.is_some() {
        params.threshold_windows = threshold_windows(win_min, win_max, win_step)?;
    }
    if params.min_perimeter_rate >= params.max_perimeter_rate {
        let entry = fields.iter().find(|e| e.key == "minMarkerPerimeterRate" || e.key == "maxMarkerPerimeterRate");
        let reason = format!(
            "minMarkerPerimeterRate {} must be below maxMarkerPerimeterRate {}",
            params.min_perimeter_rate, params.max_perimeter_rate
        );
        return Err(match entry {
            Some(e) => opencv_yaml::field_error(e, reason),
            None => VisionError::InvalidField { field: "minMarkerPerimeterRate".into(), reason },
        });
    }
    params.validate()?;
    Ok(OpenCvParams { params, mapped, notes })
}

/// OpenCV's threshold scales: `min + i·step` for `i = 0..=(max − min)/step`,
/// an even side made odd by adding one (as OpenCV's `_threshold` does).
/// Missing values take OpenCV's defaults (3, 23, 10).
fn threshold_windows(
    min: Option<(&Entry, i64)>,
    max: Option<(&Entry, i64)>,
    step: Option<(&Entry, i64)>,
) -> Result<Vec<usize>, VisionError> {
    let min_v = min.map_or(3, |m| m.1);
    let max_v = max.map_or(23, |m| m.1);
    let step_v = step.map_or(10, |s| s.1);
    let blame = |which: Option<(&Entry, i64)>, reason: String| match which {
        Some((e, _)) => opencv_yaml::field_error(e, reason),
        None => VisionError::InvalidField { field: "adaptiveThreshWinSize".into(), reason },
    };
    if min_v < 3 {
        return Err(blame(min, format!("{min_v}, expected at least 3")));
    }
    if max_v < min_v {
        return Err(blame(max, format!("{max_v} is below adaptiveThreshWinSizeMin {min_v}")));
    }
    if step_v <= 0 {
        return Err(blame(step, format!("{step_v}, expected a positive step")));
    }
    let scales = (max_v - min_v) / step_v + 1;
    if scales > 64 {
        return Err(blame(step, format!("{scales} thresholding passes; at most 64 are run")));
    }
    Ok((0..scales)
        .map(|i| {
            let w = (min_v + i * step_v) as usize;
            if w.is_multiple_of(2) { w + 1 } else { w }
        })
        .collect())
}

fn window_int(e: &Entry) -> Result<i64, VisionError> {
    opencv_yaml::as_int(e)
}

fn finite(e: &Entry) -> Result<f64, VisionError> {
    let v = opencv_yaml::as_f64(e)?;
    if v.is_finite() { Ok(v) } else { Err(opencv_yaml::field_error(e, format!("{v}, expected a finite number"))) }
}

fn non_negative(e: &Entry) -> Result<f64, VisionError> {
    let v = finite(e)?;
    if v >= 0.0 { Ok(v) } else { Err(opencv_yaml::field_error(e, format!("{v}, expected a non-negative number"))) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_key_is_mapped() {
        for key in MAPPED {
            let value = match key {
                "doCornerRefinement" => "1",
                "markerBorderBits" | "cornerRefinementMethod" => "1",
                "adaptiveThreshWinSizeMin" | "adaptiveThreshWinSizeStep" => "3",
                "adaptiveThreshWinSizeMax" => "23",
                "maxMarkerPerimeterRate" => "4.",
                _ => "0.1",
            };
            let p = from_opencv_yaml(&format!("{key}: {value}\n")).unwrap();
            assert_eq!((p.mapped.as_slice(), p.notes.len()), ([key.to_string()].as_slice(), 0), "{key}");
        }
        for (key, _) in NO_EQUIVALENT {
            let p = from_opencv_yaml(&format!("{key}: 1\n")).unwrap();
            assert_eq!(p.notes[0].kind, NoteKind::NoEquivalent, "{key}");
            assert_eq!(p.params, DetectorParams::default());
        }
    }

    #[test]
    fn windows_follow_opencv_scales() {
        let p = from_opencv_yaml(
            "adaptiveThreshWinSizeMin: 4\nadaptiveThreshWinSizeMax: 20\nadaptiveThreshWinSizeStep: 8\n",
        )
        .unwrap();
        assert_eq!(p.params.threshold_windows, vec![5, 13, 21]);
        let p = from_opencv_yaml("adaptiveThreshWinSizeMax: 2\n").unwrap_err();
        assert!(p.to_string().contains("adaptiveThreshWinSizeMax"), "{p}");
    }

    #[test]
    fn unknown_and_unmapped_keys_are_reported_with_their_lines() {
        let p = from_opencv_yaml("%YAML:1.0\nerrorCorrectionRate: 0.5\nminOtsuStdDev: 5.\nnmarker: 3\n").unwrap();
        assert_eq!(p.params.error_correction_rate, 0.5);
        assert_eq!(p.mapped, vec!["errorCorrectionRate"]);
        assert_eq!(p.notes.len(), 2);
        assert_eq!(
            (p.notes[0].key.as_str(), p.notes[0].line, p.notes[0].kind),
            ("minOtsuStdDev", 3, NoteKind::NoEquivalent)
        );
        assert_eq!((p.notes[1].key.as_str(), p.notes[1].line, p.notes[1].kind), ("nmarker", 4, NoteKind::Unknown));
    }

    #[test]
    fn impossible_values_name_the_key() {
        for (text, words) in [
            ("errorCorrectionRate: 1.5\n", "line 1: errorCorrectionRate: 1.5"),
            ("markerBorderBits: 2\n", "line 1: markerBorderBits: 2"),
            ("cornerRefinementMethod: 7\n", "line 1: cornerRefinementMethod: 7"),
            ("a: 1\nminMarkerPerimeterRate: -0.1\n", "line 2: minMarkerPerimeterRate"),
            ("minMarkerPerimeterRate: 5\n", "must be below maxMarkerPerimeterRate"),
            ("adaptiveThreshConstant: abc\n", "line 1: adaptiveThreshConstant: 'abc' is not a number"),
            ("perspectiveRemoveIgnoredMarginPerCell: 0.5\n", "perspectiveRemoveIgnoredMarginPerCell"),
        ] {
            let e = from_opencv_yaml(text).unwrap_err().to_string();
            assert!(e.contains(words), "{text:?}: {e}");
        }
    }
}
