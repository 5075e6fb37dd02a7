//! Marker maps: markers and objects with known poses in one frame (the
//! pack frame, the dissertation's battery frame `b`, eq. 5.2), read from
//! TOML, and the pose of that frame in the camera from all markers seen at
//! once, robust to a marker that is not where the map says.
//!
//! ```toml
//! dictionary = "6x6_100"
//! marker_size = 0.067            # default side for every marker, metres
//!
//! [[markers]]
//! id = 0
//! xyz = [-0.60, -0.45, -0.50]    # pack_from_marker translation, metres
//! rpy_deg = [90.0, 0.0, 0.0]     # roll, pitch, yaw (URDF convention), degrees
//! # or quat_xyzw = [0.7071, 0.0, 0.0, 0.7071], or rotation = [[1,0,0],[0,0,-1],[0,1,0]]
//!
//! [[objects]]
//! name = "bolt-3"
//! xyz = [0.12, 0.05, 0.02]
//! rpy_deg = [0.0, 0.0, 0.0]      # optional
//! ```

use nalgebra::{Isometry3, Matrix3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use recell_core::frames::from_xyz_rpy;
use recell_core::limits::{POSITION_M, Range, show};
use serde::Deserialize;

use crate::detect::Detection;
use crate::dictionary::DictionaryName;
use crate::pose::{marker_corners, refine_pose, reprojection_rms, solve_square};
use crate::{CameraModel, VisionError};

/// Roll, pitch and yaw of a map pose, degrees: one turn either way.
pub const MAP_ANGLE_DEG: Range = Range::closed(-360.0, 360.0, "°");

/// The side of a marker's black square, m: from 1 mm to 10 m.
pub const MARKER_SIDE_M: Range = Range::closed(1e-3, 10.0, "m");

/// How far a quaternion's norm may be from 1 (it is then normalised), and
/// how far `RᵀR` may be from the identity, element by element, for a
/// rotation matrix (it is then made orthonormal): numbers written with four
/// decimals stay well inside.
pub const ROTATION_TOLERANCE: f64 = 1e-3;

/// A value with the byte span it was read from.
type At<T> = toml::Spanned<T>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    dictionary: String,
    marker_size: Option<At<f64>>,
    #[serde(default)]
    markers: Vec<MarkerEntry>,
    #[serde(default)]
    objects: Vec<ObjectEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MarkerEntry {
    id: At<u32>,
    size: Option<At<f64>>,
    xyz: At<[f64; 3]>,
    rpy_deg: Option<At<[f64; 3]>>,
    quat_xyzw: Option<At<[f64; 4]>>,
    rotation: Option<At<[[f64; 3]; 3]>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectEntry {
    name: At<String>,
    xyz: At<[f64; 3]>,
    rpy_deg: Option<At<[f64; 3]>>,
    quat_xyzw: Option<At<[f64; 4]>>,
    rotation: Option<At<[[f64; 3]; 3]>>,
}

/// A pose as the map file writes it: a translation and at most one of three
/// rotations (none: the identity).
struct PoseEntry<'a> {
    xyz: &'a At<[f64; 3]>,
    /// Roll, pitch, yaw in degrees (URDF convention).
    rpy_deg: Option<&'a At<[f64; 3]>>,
    /// A unit quaternion `[x, y, z, w]`.
    quat_xyzw: Option<&'a At<[f64; 4]>>,
    /// A rotation matrix, row by row.
    rotation: Option<&'a At<[[f64; 3]; 3]>>,
}

/// 1-based line of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())].iter().filter(|&&c| c == b'\n').count() + 1
}

/// An error naming the field of a map entry and its line.
fn invalid_at(text: &str, field: &str, span: std::ops::Range<usize>, reason: impl Into<String>) -> VisionError {
    VisionError::InvalidField { field: format!("{field} (line {})", line_of(text, span.start)), reason: reason.into() }
}

impl PoseEntry<'_> {
    /// The transform: the translation within [`POSITION_M`]; the rotation
    /// from roll-pitch-yaw within [`MAP_ANGLE_DEG`], from a quaternion whose
    /// norm is 1 within [`ROTATION_TOLERANCE`] (normalised), or from a matrix
    /// orthonormal within it with determinant +1 (made orthonormal).
    fn to_isometry(&self, text: &str, field: &str) -> Result<Isometry3<f64>, VisionError> {
        let at = |name: &str, span: std::ops::Range<usize>, reason: String| {
            invalid_at(text, &format!("{field}.{name}"), span, reason)
        };
        let xyz = *self.xyz.get_ref();
        POSITION_M.check_all("xyz", &xyz).map_err(|e| at("xyz", self.xyz.span(), e.to_string()))?;
        let given = [self.rpy_deg.is_some(), self.quat_xyzw.is_some(), self.rotation.is_some()];
        if given.iter().filter(|g| **g).count() > 1 {
            return Err(at(
                "rpy_deg",
                self.xyz.span(),
                "give one rotation: rpy_deg, quat_xyzw or rotation, not several".into(),
            ));
        }
        let rotation = if let Some(rpy) = self.rpy_deg {
            let v = *rpy.get_ref();
            MAP_ANGLE_DEG.check_all("rpy_deg", &v).map_err(|e| at("rpy_deg", rpy.span(), e.to_string()))?;
            from_xyz_rpy([0.0; 3], v.map(f64::to_radians)).rotation
        } else if let Some(q) = self.quat_xyzw {
            let [x, y, z, w] = *q.get_ref();
            Range::closed(-1.0 - ROTATION_TOLERANCE, 1.0 + ROTATION_TOLERANCE, "")
                .check_all("quat_xyzw", q.get_ref())
                .map_err(|e| at("quat_xyzw", q.span(), e.to_string()))?;
            let quat = Quaternion::new(w, x, y, z);
            let norm = quat.norm();
            if (norm - 1.0).abs() > ROTATION_TOLERANCE {
                return Err(at(
                    "quat_xyzw",
                    q.span(),
                    format!("the quaternion's norm is {}: expected 1 within {ROTATION_TOLERANCE}", show(norm)),
                ));
            }
            UnitQuaternion::from_quaternion(quat)
        } else if let Some(r) = self.rotation {
            let rows = r.get_ref();
            for (k, row) in rows.iter().enumerate() {
                Range::closed(-1.0 - ROTATION_TOLERANCE, 1.0 + ROTATION_TOLERANCE, "")
                    .check_all(&format!("rotation[{k}]"), row)
                    .map_err(|e| at("rotation", r.span(), e.to_string()))?;
            }
            let m = Matrix3::from_fn(|i, j| rows[i][j]);
            let off = (m.transpose() * m - Matrix3::identity()).abs().max();
            if off > ROTATION_TOLERANCE {
                return Err(at(
                    "rotation",
                    r.span(),
                    format!(
                        "not orthonormal: RᵀR differs from the identity by {} (tolerance {ROTATION_TOLERANCE})",
                        show(off)
                    ),
                ));
            }
            let det = m.determinant();
            if det <= 0.0 {
                return Err(at(
                    "rotation",
                    r.span(),
                    format!("determinant {}: a rotation has +1 (this one mirrors)", show(det)),
                ));
            }
            UnitQuaternion::from_matrix(&m)
        } else {
            UnitQuaternion::identity()
        };
        Ok(Isometry3::from_parts(Translation3::from(Vector3::from(xyz)), rotation))
    }
}

/// A marker of the map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapMarker {
    /// Marker id.
    pub id: u32,
    /// Side of the black square, metres.
    pub side: f64,
    /// The marker's pose in the map (pack) frame, `ᵇA_AM`.
    pub pack_from_marker: Isometry3<f64>,
}

/// An object of the map (a bolt, a busbar, the Kinect frame …).
#[derive(Debug, Clone, PartialEq)]
pub struct MapObject {
    /// Its name.
    pub name: String,
    /// Its pose in the map (pack) frame, `ᵇA_obj`.
    pub pack_from_object: Isometry3<f64>,
}

/// Markers and objects in the pack frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerMap {
    /// The dictionary of the markers.
    pub dictionary: DictionaryName,
    /// The markers, ids unique.
    pub markers: Vec<MapMarker>,
    /// The objects, names unique.
    pub objects: Vec<MapObject>,
}

impl MarkerMap {
    /// Parses and checks a map file: every error names the field and its
    /// line (the caller adds the file's name).
    pub fn from_toml_str(text: &str) -> Result<Self, VisionError> {
        let file: MapFile =
            toml::from_str(text).map_err(|e| VisionError::Parse { what: "marker map", reason: e.to_string() })?;
        let dictionary: DictionaryName = file.dictionary.parse()?;
        let count = dictionary.dictionary().len();
        if let Some(side) = &file.marker_size {
            MARKER_SIDE_M
                .check("marker_size", *side.get_ref())
                .map_err(|e| invalid_at(text, "marker_size", side.span(), e.to_string()))?;
        }
        let mut markers: Vec<MapMarker> = Vec::with_capacity(file.markers.len());
        for (i, m) in file.markers.iter().enumerate() {
            let field = format!("markers[{i}]");
            let id = *m.id.get_ref();
            if id as usize >= count {
                return Err(invalid_at(
                    text,
                    &format!("{field}.id"),
                    m.id.span(),
                    format!("id {id} is not in {dictionary} (0..{count})"),
                ));
            }
            if let Some(k) = markers.iter().position(|k| k.id == id) {
                return Err(invalid_at(
                    text,
                    &format!("{field}.id"),
                    m.id.span(),
                    format!("id {id} appears twice (markers[{k}] has it too)"),
                ));
            }
            let side = match (&m.size, &file.marker_size) {
                (Some(s), _) => MARKER_SIDE_M
                    .check("size", *s.get_ref())
                    .map_err(|e| invalid_at(text, &format!("{field}.size"), s.span(), e.to_string()))?,
                (None, Some(s)) => *s.get_ref(),
                (None, None) => {
                    return Err(invalid_at(
                        text,
                        &format!("{field}.size"),
                        m.id.span(),
                        "no size and no marker_size default",
                    ));
                }
            };
            let pose = PoseEntry {
                xyz: &m.xyz,
                rpy_deg: m.rpy_deg.as_ref(),
                quat_xyzw: m.quat_xyzw.as_ref(),
                rotation: m.rotation.as_ref(),
            }
            .to_isometry(text, &field)?;
            markers.push(MapMarker { id, side, pack_from_marker: pose });
        }
        let mut objects: Vec<MapObject> = Vec::with_capacity(file.objects.len());
        for (i, o) in file.objects.iter().enumerate() {
            let field = format!("objects[{i}]");
            let name = o.name.get_ref();
            if let Some(k) = objects.iter().position(|k| &k.name == name) {
                return Err(invalid_at(
                    text,
                    &format!("{field}.name"),
                    o.name.span(),
                    format!("name '{name}' appears twice (objects[{k}] has it too)"),
                ));
            }
            let pose = PoseEntry {
                xyz: &o.xyz,
                rpy_deg: o.rpy_deg.as_ref(),
                quat_xyzw: o.quat_xyzw.as_ref(),
                rotation: o.rotation.as_ref(),
            }
            .to_isometry(text, &field)?;
            objects.push(MapObject { name: name.clone(), pack_from_object: pose });
        }
        if markers.is_empty() {
            return Err(VisionError::InvalidField { field: "markers".into(), reason: "the map has no markers".into() });
        }
        Ok(Self { dictionary, markers, objects })
    }

    /// The marker with this id.
    pub fn marker(&self, id: u32) -> Option<&MapMarker> {
        self.markers.iter().find(|m| m.id == id)
    }

    /// The object with this name.
    pub fn object(&self, name: &str) -> Option<&MapObject> {
        self.objects.iter().find(|o| o.name == name)
    }

    /// The map's markers as a camera sees them with the pack frame at
    /// `camera_from_pack`, ready for [`crate::render::render_scene`].
    pub fn scene_markers<'a>(
        &'a self,
        camera_from_pack: &'a Isometry3<f64>,
        margin_cells: f64,
    ) -> impl Iterator<Item = crate::render::SceneMarker> + 'a {
        self.markers.iter().map(move |m| crate::render::SceneMarker {
            id: m.id,
            side: m.side,
            camera_from_marker: camera_from_pack * m.pack_from_marker,
            margin_cells,
        })
    }
}

/// Thresholds of the multi-marker pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapPoseParams {
    /// A marker agrees with a hypothesis when its corners reproject within
    /// this RMS error, pixels.
    pub inlier_px: f64,
}

impl Default for MapPoseParams {
    fn default() -> Self {
        Self { inlier_px: 3.0 }
    }
}

/// The pose of the map frame in the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct MapPose {
    /// `ᴿˢA_b`: the pack frame in the camera frame.
    pub camera_from_pack: Isometry3<f64>,
    /// Map markers whose corners agree with the pose.
    pub inliers: Vec<u32>,
    /// Map markers seen but rejected (moved, misdetected or misread).
    pub outliers: Vec<u32>,
    /// RMS reprojection error over the inliers' corners, pixels.
    pub rms_px: f64,
    /// True when no hypothesis was supported by more than one marker while
    /// several were seen: the choice rests on reprojection error alone.
    pub ambiguous: bool,
}

/// Pose of the map frame from the detections (ids not in the map are
/// ignored). Each seen marker proposes two hypotheses (both IPPE candidates);
/// the one most markers agree with wins, and the pose is refined over all
/// agreeing markers' corners.
pub fn estimate_map_pose(
    map: &MarkerMap,
    camera: &CameraModel,
    detections: &[Detection],
    params: &MapPoseParams,
) -> Result<MapPose, VisionError> {
    estimate_markers_pose(&map.markers, camera, detections, params)
}

/// [`estimate_map_pose`] for any set of markers with known poses in one
/// frame (a map's, a board's).
pub fn estimate_markers_pose(
    markers: &[MapMarker],
    camera: &CameraModel,
    detections: &[Detection],
    params: &MapPoseParams,
) -> Result<MapPose, VisionError> {
    let seen: Vec<(&MapMarker, &Detection)> =
        detections.iter().filter_map(|d| markers.iter().find(|m| m.id == d.id).map(|m| (m, d))).collect();
    if seen.is_empty() {
        return Err(VisionError::TooFew { what: "map markers in view", needed: 1, got: 0 });
    }
    let mut hypotheses = Vec::with_capacity(2 * seen.len());
    for (m, d) in &seen {
        if let Ok(pose) = solve_square(camera, &d.corners, m.side) {
            for c in [pose.best, pose.alternative] {
                hypotheses.push(c.camera_from_marker * m.pack_from_marker.inverse());
            }
        }
    }
    let corners_in_pack =
        |m: &MapMarker| -> Vec<Point3<f64>> { marker_corners(m.side).iter().map(|p| m.pack_from_marker * p).collect() };
    let score = |camera_from_pack: &Isometry3<f64>| -> (Vec<usize>, f64) {
        let mut inliers = Vec::new();
        let mut total = 0.0;
        for (i, (m, d)) in seen.iter().enumerate() {
            let e = reprojection_rms(camera, camera_from_pack, &corners_in_pack(m), &d.corners);
            if e <= params.inlier_px {
                inliers.push(i);
                total += e;
            }
        }
        (inliers, total)
    };
    let mut best: Option<(Isometry3<f64>, Vec<usize>, f64)> = None;
    for h in hypotheses {
        let (inl, err) = score(&h);
        let better = match &best {
            None => true,
            Some((_, bi, be)) => inl.len() > bi.len() || (inl.len() == bi.len() && err < *be),
        };
        if better {
            best = Some((h, inl, err));
        }
    }
    let (mut pose, mut inliers, _) = best.ok_or_else(|| VisionError::Degenerate("no marker gave a pose".into()))?;
    if inliers.is_empty() {
        return Err(VisionError::Degenerate("no marker pose agrees with its own corners".into()));
    }
    // Joint refinement over the agreeing markers, then one more consensus pass.
    for _ in 0..2 {
        let mut object = Vec::with_capacity(4 * inliers.len());
        let mut image = Vec::with_capacity(4 * inliers.len());
        for &i in &inliers {
            let (m, d) = seen[i];
            object.extend(corners_in_pack(m));
            image.extend(d.corners);
        }
        pose = refine_pose(camera, &object, &image, &pose);
        let (again, _) = score(&pose);
        if again.is_empty() || again == inliers {
            break;
        }
        inliers = again;
    }
    let mut object = Vec::new();
    let mut image = Vec::new();
    for &i in &inliers {
        let (m, d) = seen[i];
        object.extend(corners_in_pack(m));
        image.extend(d.corners);
    }
    let rms_px = reprojection_rms(camera, &pose, &object, &image);
    let in_ids: Vec<u32> = inliers.iter().map(|&i| seen[i].0.id).collect();
    let out_ids: Vec<u32> = seen.iter().map(|(m, _)| m.id).filter(|id| !in_ids.contains(id)).collect();
    Ok(MapPose {
        camera_from_pack: pose,
        ambiguous: seen.len() > 1 && in_ids.len() == 1,
        inliers: in_ids,
        outliers: out_ids,
        rms_px,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "dictionary = \"6x6_100\"\nmarker_size = 0.067\n";

    /// A map with one good marker (line 4-6) and then `entry` (from line 8).
    fn map(entry: &str) -> Result<MarkerMap, VisionError> {
        MarkerMap::from_toml_str(&format!("{HEAD}\n[[markers]]\nid = 0\nxyz = [0.0, 1.0, 0.0]\n\n{entry}"))
    }

    fn refused(entry: &str) -> String {
        map(entry).unwrap_err().to_string()
    }

    #[test]
    fn rotations_in_each_representation_give_the_same_pose() {
        let rpy = map("[[markers]]\nid = 1\nxyz = [0.2, 1.0, 0.0]\nrpy_deg = [90.0, 0.0, 0.0]\n").unwrap();
        let quat = map("[[markers]]\nid = 1\nxyz = [0.2, 1.0, 0.0]\nquat_xyzw = [0.7071, 0.0, 0.0, 0.7071]\n").unwrap();
        let rot =
            map("[[markers]]\nid = 1\nxyz = [0.2, 1.0, 0.0]\nrotation = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]\n").unwrap();
        let want = rpy.markers[1].pack_from_marker;
        for other in [&quat, &rot] {
            let got = other.markers[1].pack_from_marker;
            assert!(got.rotation.angle_to(&want.rotation) < 1e-4, "{got} vs {want}");
            assert_eq!(got.translation, want.translation);
        }
        // The quaternion, 1e-5 off unit norm, was normalised.
        assert!((quat.markers[1].pack_from_marker.rotation.norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_rotations_are_refused_naming_field_and_line() {
        let e = refused("[[markers]]\nid = 1\nxyz = [0, 0, 0]\nquat_xyzw = [0.5, 0.0, 0.0, 0.5]\n");
        assert!(e.contains("markers[1].quat_xyzw (line 11)") && e.contains("norm is 0.7071"), "{e}");
        assert!(e.contains("expected 1 within 0.001"), "{e}");
        let e = refused("[[markers]]\nid = 1\nxyz = [0, 0, 0]\nquat_xyzw = [0.0, 0.0, 0.0, 0.0]\n");
        assert!(e.contains("norm is 0:"), "{e}");
        let e = refused("[[markers]]\nid = 1\nxyz = [0, 0, 0]\nquat_xyzw = [0.0, nan, 0.0, 1.0]\n");
        assert!(e.contains("quat_xyzw (line 11)") && e.contains("quat_xyzw[1] = NaN"), "{e}");
        // A shear, a mirror, and values out of any rotation's range.
        let e = refused("[[markers]]\nid = 1\nxyz = [0, 0, 0]\nrotation = [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]\n");
        assert!(e.contains("markers[1].rotation (line 11)") && e.contains("not orthonormal"), "{e}");
        let e = refused("[[markers]]\nid = 1\nxyz = [0, 0, 0]\nrotation = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n");
        assert!(e.contains("determinant -1") && e.contains("mirrors"), "{e}");
        let e = refused("[[markers]]\nid = 1\nxyz = [0, 0, 0]\nrotation = [[1e308, 0, 0], [0, 1, 0], [0, 0, 1]]\n");
        assert!(e.contains("rotation[0][0] = 1e308"), "{e}");
        let e = refused("[[markers]]\nid = 1\nxyz = [0, 0, 0]\nrpy_deg = [0, 1e308, 0]\n");
        assert!(e.contains("markers[1].rpy_deg (line 11)") && e.contains("[-360, 360] °"), "{e}");
        let e = refused("[[markers]]\nid = 1\nxyz = [0, 0, 0]\nrpy_deg = [0, 0, 0]\nquat_xyzw = [0, 0, 0, 1]\n");
        assert!(e.contains("give one rotation"), "{e}");
    }

    #[test]
    fn positions_sizes_and_ids_are_checked_naming_field_and_line() {
        let e = refused("[[markers]]\nid = 1\nxyz = [0, -1e308, 0]\n");
        assert!(e.contains("markers[1].xyz (line 10)") && e.contains("xyz[1] = -1e308"), "{e}");
        assert!(e.contains("[-10000, 10000] m"), "{e}");
        let e = refused("[[markers]]\nid = 1\nsize = 1e-9\nxyz = [0, 0, 0]\n");
        assert!(e.contains("markers[1].size (line 10)") && e.contains("[0.001, 10] m"), "{e}");
        let e = refused("[[markers]]\nid = 1\nsize = 50\nxyz = [0, 0, 0]\n");
        assert!(e.contains("markers[1].size") && e.contains("50"), "{e}");
        let e = refused("[[markers]]\nid = 0\nxyz = [0.2, 1.0, 0.0]\n");
        assert!(
            e.contains("markers[1].id (line 9)") && e.contains("id 0 appears twice (markers[0] has it too)"),
            "{e}"
        );
        let e = refused("[[markers]]\nid = 100\nxyz = [0.2, 1.0, 0.0]\n");
        assert!(e.contains("markers[1].id (line 9)") && e.contains("not in"), "{e}");
        let e =
            refused("[[objects]]\nname = \"bolt\"\nxyz = [0, 0, 0]\n[[objects]]\nname = \"bolt\"\nxyz = [0, 0, inf]\n");
        assert!(e.contains("objects[1].name (line 12)") && e.contains("appears twice"), "{e}");
        let e = refused("[[objects]]\nname = \"bolt\"\nxyz = [0, 0, inf]\n");
        assert!(e.contains("objects[0].xyz (line 10)") && e.contains("inf"), "{e}");
        let e = MarkerMap::from_toml_str(
            "dictionary = \"6x6_100\"\nmarker_size = -0.067\n[[markers]]\nid = 0\nxyz = [0, 0, 0]\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("marker_size (line 2)") && e.contains("-0.067"), "{e}");
    }
}
