//! Marker maps: markers and objects with known poses in one frame (the
//! battery frame `b` of the dissertation, eq. 5.2), read from TOML, and the
//! pose of that frame in the camera from all markers seen at once, robust to
//! a marker that is not where the map says.
//!
//! ```toml
//! dictionary = "6x6_100"
//! marker_size = 0.067            # default side for every marker, metres
//!
//! [[markers]]
//! id = 0
//! xyz = [-0.60, -0.45, -0.50]    # battery_from_marker translation, metres
//! rpy_deg = [90.0, 0.0, 0.0]     # roll, pitch, yaw (URDF convention), degrees
//!
//! [[objects]]
//! name = "bolt-3"
//! xyz = [0.12, 0.05, 0.02]
//! rpy_deg = [0.0, 0.0, 0.0]      # optional
//! ```

use nalgebra::{Isometry3, Point3};
use recell_core::frames::from_xyz_rpy;
use serde::Deserialize;

use crate::detect::Detection;
use crate::dictionary::DictionaryName;
use crate::pose::{marker_corners, refine_pose, reprojection_rms, solve_square};
use crate::{CameraModel, VisionError};

/// A pose as written in the TOML files: translation in metres and
/// roll-pitch-yaw in degrees (URDF convention).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Translation, metres.
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw in degrees.
    #[serde(default)]
    pub rpy_deg: [f64; 3],
}

impl PoseSpec {
    /// The transform, checking that every number is finite.
    pub fn to_isometry(&self, field: &str) -> Result<Isometry3<f64>, VisionError> {
        if !self.xyz.iter().chain(&self.rpy_deg).all(|v| v.is_finite()) {
            return Err(VisionError::InvalidField { field: field.into(), reason: "pose values must be finite".into() });
        }
        Ok(from_xyz_rpy(self.xyz, self.rpy_deg.map(f64::to_radians)))
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    dictionary: String,
    marker_size: Option<f64>,
    #[serde(default)]
    markers: Vec<MarkerEntry>,
    #[serde(default)]
    objects: Vec<ObjectEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MarkerEntry {
    id: u32,
    size: Option<f64>,
    xyz: [f64; 3],
    #[serde(default)]
    rpy_deg: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectEntry {
    name: String,
    xyz: [f64; 3],
    #[serde(default)]
    rpy_deg: [f64; 3],
}

/// A marker of the map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapMarker {
    /// Marker id.
    pub id: u32,
    /// Side of the black square, metres.
    pub side: f64,
    /// The marker's pose in the map (battery) frame, `ᵇA_AM`.
    pub battery_from_marker: Isometry3<f64>,
}

/// An object of the map (a bolt, a busbar, the Kinect frame …).
#[derive(Debug, Clone, PartialEq)]
pub struct MapObject {
    /// Its name.
    pub name: String,
    /// Its pose in the map (battery) frame, `ᵇA_obj`.
    pub battery_from_object: Isometry3<f64>,
}

/// Markers and objects in the battery frame.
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
    /// Parses and checks a map file.
    pub fn from_toml_str(text: &str) -> Result<Self, VisionError> {
        let file: MapFile =
            toml::from_str(text).map_err(|e| VisionError::Parse { what: "marker map", reason: e.to_string() })?;
        let dictionary: DictionaryName = file.dictionary.parse()?;
        let count = dictionary.dictionary().len();
        let mut markers = Vec::with_capacity(file.markers.len());
        for (i, m) in file.markers.iter().enumerate() {
            let field = format!("markers[{i}]");
            if m.id as usize >= count {
                return Err(VisionError::InvalidField {
                    field,
                    reason: format!("id {} is not in {dictionary} (0..{count})", m.id),
                });
            }
            if markers.iter().any(|k: &MapMarker| k.id == m.id) {
                return Err(VisionError::InvalidField { field, reason: format!("id {} appears twice", m.id) });
            }
            let side = m.size.or(file.marker_size).ok_or_else(|| VisionError::InvalidField {
                field: format!("{field}.size"),
                reason: "no size and no marker_size default".into(),
            })?;
            if !(side.is_finite() && side > 0.0) {
                return Err(VisionError::InvalidField {
                    field: format!("{field}.size"),
                    reason: format!("{side} must be a positive length in metres"),
                });
            }
            let pose = PoseSpec { xyz: m.xyz, rpy_deg: m.rpy_deg }.to_isometry(&field)?;
            markers.push(MapMarker { id: m.id, side, battery_from_marker: pose });
        }
        let mut objects = Vec::with_capacity(file.objects.len());
        for (i, o) in file.objects.iter().enumerate() {
            let field = format!("objects[{i}]");
            if objects.iter().any(|k: &MapObject| k.name == o.name) {
                return Err(VisionError::InvalidField { field, reason: format!("name '{}' appears twice", o.name) });
            }
            let pose = PoseSpec { xyz: o.xyz, rpy_deg: o.rpy_deg }.to_isometry(&field)?;
            objects.push(MapObject { name: o.name.clone(), battery_from_object: pose });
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

    /// The map's markers as a camera sees them with the battery frame at
    /// `camera_from_battery`, ready for [`crate::render::render_scene`].
    pub fn scene_markers<'a>(
        &'a self,
        camera_from_battery: &'a Isometry3<f64>,
        margin_cells: f64,
    ) -> impl Iterator<Item = crate::render::SceneMarker> + 'a {
        self.markers.iter().map(move |m| crate::render::SceneMarker {
            id: m.id,
            side: m.side,
            camera_from_marker: camera_from_battery * m.battery_from_marker,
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
    /// `ᴿˢA_b`: the battery frame in the camera frame.
    pub camera_from_battery: Isometry3<f64>,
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
                hypotheses.push(c.camera_from_marker * m.battery_from_marker.inverse());
            }
        }
    }
    let corners_in_battery = |m: &MapMarker| -> Vec<Point3<f64>> {
        marker_corners(m.side).iter().map(|p| m.battery_from_marker * p).collect()
    };
    let score = |camera_from_battery: &Isometry3<f64>| -> (Vec<usize>, f64) {
        let mut inliers = Vec::new();
        let mut total = 0.0;
        for (i, (m, d)) in seen.iter().enumerate() {
            let e = reprojection_rms(camera, camera_from_battery, &corners_in_battery(m), &d.corners);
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
            object.extend(corners_in_battery(m));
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
        object.extend(corners_in_battery(m));
        image.extend(d.corners);
    }
    let rms_px = reprojection_rms(camera, &pose, &object, &image);
    let in_ids: Vec<u32> = inliers.iter().map(|&i| seen[i].0.id).collect();
    let out_ids: Vec<u32> = seen.iter().map(|(m, _)| m.id).filter(|id| !in_ids.contains(id)).collect();
    Ok(MapPose {
        camera_from_battery: pose,
        ambiguous: seen.len() > 1 && in_ids.len() == 1,
        inliers: in_ids,
        outliers: out_ids,
        rms_px,
    })
}
