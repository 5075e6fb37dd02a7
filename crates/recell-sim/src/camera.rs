//! A synthetic marker camera on the robot: it renders the table's ArUco
//! markers as the robot's camera sees them from the current base pose
//! (perspective projection of the marker images with the camera's lens
//! model, supersampled, then blur and noise), so that localisation in the
//! simulated cell starts from pixels, not from ground truth.

use nalgebra::Isometry3;
use recell_core::shapes::{Capsule, Sphere};
use recell_vision::map::MarkerMap;
use recell_vision::render::{
    Occluder, RayCache, RenderOptions, SceneMarker, render_scene_occluded, render_scene_occluded_cached,
};
use recell_vision::{CameraModel, GrayImage, VisionError};

/// Grey level of whatever stands between the camera and the markers (the
/// arm's links, the operator): darker than the paper, lighter than the ink.
const OCCLUDER_GREY: f64 = 70.0;

/// Balls that cover `capsules` (each chained at half its smaller radius,
/// radii interpolated along the axis) followed by `spheres`: the
/// robot's and the operator's bodies as the marker camera's occluders, in
/// whatever frame they are given.
pub fn occluding_balls(spheres: &[Sphere], capsules: &[Capsule]) -> Vec<Sphere> {
    let mut balls = Vec::new();
    for c in capsules {
        let length = (c.b - c.a).norm();
        let step = 0.5 * c.radius_a.min(c.radius_b).max(1e-3);
        let n = (length / step).ceil().max(1.0) as usize;
        for i in 0..=n {
            let f = i as f64 / n as f64;
            balls.push(Sphere::new(c.a + (c.b - c.a) * f, c.radius_a + (c.radius_b - c.radius_a) * f));
        }
    }
    balls.extend_from_slice(spheres);
    balls
}

/// A camera rigidly mounted on the robot, looking at a marker map placed in the world.
#[derive(Debug, Clone)]
pub struct SyntheticCamera {
    /// Intrinsics and lens distortion.
    pub model: CameraModel,
    /// Where the camera sits on the robot: `base_from_camera` (true value,
    /// which a hand-eye calibration estimates).
    pub base_from_camera: Isometry3<f64>,
    /// The markers (and objects) in the pack frame.
    pub map: MarkerMap,
    /// Where the pack frame is in the world: `world_from_pack`.
    pub world_from_pack: Isometry3<f64>,
    /// Rendering: light, blur, noise (the seed is mixed with the frame number).
    pub options: RenderOptions,
    /// White paper around each marker, in cells.
    pub margin_cells: f64,
}

/// A marker the robot holds (on the arm's flange, for a hand-eye
/// calibration), given in the robot's base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldMarker {
    /// Marker id in the map's dictionary.
    pub id: u32,
    /// Side of the black square, metres.
    pub side: f64,
    /// Where the marker is: `base_from_marker` (its frame: origin at the
    /// centre, x to the printed right, y to the printed top, z out of the face).
    pub base_from_marker: Isometry3<f64>,
}

impl SyntheticCamera {
    /// The true pose of the pack frame in the camera for a base pose.
    pub fn camera_from_pack(&self, world_from_base: &Isometry3<f64>) -> Isometry3<f64> {
        (world_from_base * self.base_from_camera).inverse() * self.world_from_pack
    }

    /// The image the camera takes from `world_from_base`; `frame` varies the noise.
    pub fn capture(&self, world_from_base: &Isometry3<f64>, frame: u64) -> Result<GrayImage, VisionError> {
        self.capture_with_held(world_from_base, &[], frame)
    }

    /// The true pose of a held marker in the camera: `camera_from_marker`.
    pub fn camera_from_held(&self, held: &HeldMarker) -> Isometry3<f64> {
        self.base_from_camera.inverse() * held.base_from_marker
    }

    /// The image from `world_from_base` with markers the robot holds in front
    /// of the table's (nearer ones drawn over farther ones); `frame` varies
    /// the noise. With no held markers this is [`SyntheticCamera::capture`].
    pub fn capture_with_held(
        &self,
        world_from_base: &Isometry3<f64>,
        held: &[HeldMarker],
        frame: u64,
    ) -> Result<GrayImage, VisionError> {
        self.capture_scene(None, world_from_base, held, &[], frame)
    }

    /// The image from `world_from_base` with the balls `in_the_way` (world
    /// frame, e.g. from [`occluding_balls`]) hiding what they cover: the
    /// arm's links and the operator block the camera's view of the markers.
    pub fn capture_occluded(
        &self,
        world_from_base: &Isometry3<f64>,
        in_the_way: &[Sphere],
        frame: u64,
    ) -> Result<GrayImage, VisionError> {
        self.capture_scene(None, world_from_base, &[], in_the_way, frame)
    }

    /// [`capture_occluded`](Self::capture_occluded) with the pixel corners'
    /// rays kept in `cache` from image to image (bitwise the same image):
    /// for a camera that takes many images, as in a simulated cell.
    pub fn capture_occluded_cached(
        &self,
        cache: &mut RayCache,
        world_from_base: &Isometry3<f64>,
        in_the_way: &[Sphere],
        frame: u64,
    ) -> Result<GrayImage, VisionError> {
        self.capture_scene(Some(cache), world_from_base, &[], in_the_way, frame)
    }

    fn capture_scene(
        &self,
        cache: Option<&mut RayCache>,
        world_from_base: &Isometry3<f64>,
        held: &[HeldMarker],
        in_the_way: &[Sphere],
        frame: u64,
    ) -> Result<GrayImage, VisionError> {
        let camera_from_world = (world_from_base * self.base_from_camera).inverse();
        let occluders: Vec<Occluder> = in_the_way
            .iter()
            .map(|b| Occluder { center: camera_from_world * b.center, radius: b.radius, grey: OCCLUDER_GREY })
            .collect();
        let camera_from_pack = self.camera_from_pack(world_from_base);
        let markers: Vec<SceneMarker> = self
            .map
            .scene_markers(&camera_from_pack, self.margin_cells)
            .chain(held.iter().map(|h| SceneMarker {
                id: h.id,
                side: h.side,
                camera_from_marker: self.camera_from_held(h),
                margin_cells: self.margin_cells,
            }))
            .collect();
        let options = RenderOptions {
            seed: self.options.seed ^ frame.wrapping_mul(0x9E37_79B9_7F4A_7C15),
            ..self.options.clone()
        };
        let dictionary = self.map.dictionary.dictionary();
        match cache {
            Some(cache) => render_scene_occluded_cached(cache, &self.model, dictionary, &markers, &occluders, &options),
            None => render_scene_occluded(&self.model, dictionary, &markers, &occluders, &options),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    use recell_vision::map::{MapPoseParams, estimate_map_pose};
    use recell_vision::{Detector, DetectorParams, GrayImage};

    const MAP: &str = "dictionary = \"6x6_100\"\nmarker_size = 0.067\n\
        [[markers]]\nid = 0\nxyz = [-0.2, 0.0, 0.0]\nrpy_deg = [90.0, 0.0, -90.0]\n\
        [[markers]]\nid = 1\nxyz = [-0.2, 0.3, 0.0]\nrpy_deg = [90.0, 0.0, -90.0]\n";

    /// Markers on a vertical face (normal −x of the pack frame), the robot 1 m
    /// in front; the camera looks along the base's x (camera z = base x,
    /// x = −base y, y = −base z).
    fn camera_before_the_table() -> SyntheticCamera {
        let cam_rot = UnitQuaternion::from_basis_unchecked(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
        SyntheticCamera {
            model: CameraModel::ideal(1280, 720, 69f64.to_radians()),
            base_from_camera: Isometry3::from_parts(Translation3::new(0.1, 0.0, 0.0), cam_rot),
            map: MarkerMap::from_toml_str(MAP).unwrap(),
            world_from_pack: Isometry3::translation(1.0, -0.15, 0.0),
            options: RenderOptions { noise_sigma: 2.0, blur_sigma_px: 0.6, ..RenderOptions::default() },
            margin_cells: 1.5,
        }
    }

    #[test]
    fn the_camera_sees_the_table_markers_where_the_geometry_puts_them() {
        let cam = camera_before_the_table();
        let world_from_base = Isometry3::identity();
        let img = cam.capture(&world_from_base, 0).unwrap();
        let found = Detector::new(cam.map.dictionary, DetectorParams::default()).unwrap().detect(&img);
        assert_eq!(found.iter().map(|d| d.id).collect::<Vec<_>>(), vec![0, 1]);
        let pose = estimate_map_pose(&cam.map, &cam.model, &found, &MapPoseParams::default()).unwrap();
        let truth = cam.camera_from_pack(&world_from_base);
        assert!((pose.camera_from_pack.translation.vector - truth.translation.vector).norm() < 0.01);
    }

    #[test]
    fn a_held_marker_is_drawn_where_the_hand_puts_it_and_in_front_of_the_table() {
        let cam = camera_before_the_table();
        let world_from_base = Isometry3::identity();
        // Facing the camera (z towards −x of the base, printed top up), 0.5 m
        // in front of it between the two table markers, turned 20° about the base's z.
        let facing = UnitQuaternion::from_basis_unchecked(&[-Vector3::y(), Vector3::z(), -Vector3::x()]);
        let held = HeldMarker {
            id: 10,
            side: 0.067,
            base_from_marker: Isometry3::from_parts(
                Translation3::new(0.6, 0.0, 0.02),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 20f64.to_radians()) * facing,
            ),
        };
        let img = cam.capture_with_held(&world_from_base, std::slice::from_ref(&held), 3).unwrap();
        let found = Detector::new(cam.map.dictionary, DetectorParams::default()).unwrap().detect(&img);
        assert_eq!(found.iter().map(|d| d.id).collect::<Vec<_>>(), vec![0, 1, 10]);
        let det = found.iter().find(|d| d.id == 10).unwrap();
        let pose = recell_vision::pose::solve_square(&cam.model, &det.corners, held.side).unwrap();
        let truth = cam.camera_from_held(&held);
        let est = pose.best.camera_from_marker;
        assert!((est.translation.vector - truth.translation.vector).norm() < 0.002);
        assert!(est.rotation.angle_to(&truth.rotation) < 1f64.to_radians());
        // On the line of sight to marker 1 (0.15 m left, 0.7 m ahead) it hides it.
        let mut in_front = held.clone();
        in_front.base_from_marker.translation.y = 0.15 * 0.5 / 0.7;
        let img = cam.capture_with_held(&world_from_base, &[in_front], 3).unwrap();
        let found = Detector::new(cam.map.dictionary, DetectorParams::default()).unwrap().detect(&img);
        assert_eq!(found.iter().map(|d| d.id).collect::<Vec<_>>(), vec![0, 10]);
        // Without held markers the image is the plain capture.
        assert_eq!(cam.capture_with_held(&world_from_base, &[], 3).unwrap(), cam.capture(&world_from_base, 3).unwrap());
    }

    /// A ball on the line of sight to marker 1 (an arm link, a hand) hides
    /// it; the same ball behind the markers' face does not, nor does a ball
    /// holding the camera; with nothing in the way the image is the plain
    /// capture.
    #[test]
    fn what_stands_in_the_way_hides_the_markers_behind_it() {
        let cam = camera_before_the_table();
        let world_from_base = Isometry3::identity();
        let detect = |img: &GrayImage| {
            let found = Detector::new(cam.map.dictionary, DetectorParams::default()).unwrap().detect(img);
            found.iter().map(|d| d.id).collect::<Vec<_>>()
        };
        // Marker 1's centre is at (0.8, 0.15, 0) in the base frame, the
        // camera at (0.1, 0, 0): half way along is (0.45, 0.075, 0).
        let link = Sphere::new(nalgebra::Point3::new(0.45, 0.075, 0.0), 0.06);
        assert_eq!(detect(&cam.capture_occluded(&world_from_base, &[link], 4).unwrap()), vec![0]);
        // Behind the markers' face the ball hides nothing (the scene has
        // only the markers' paper, so it shows nowhere).
        let behind = Sphere::new(nalgebra::Point3::new(1.2, 0.15, 0.0), 0.2);
        let img = cam.capture_occluded(&world_from_base, &[behind], 4).unwrap();
        assert_eq!(detect(&img), vec![0, 1]);
        let plain = cam.capture(&world_from_base, 4).unwrap();
        let marker_1 = cam.model.project(&(cam.base_from_camera.inverse() * nalgebra::Point3::new(0.8, 0.15, 0.0)));
        let [u, v] = marker_1.unwrap().map(|c| c.round() as usize);
        for (du, dv) in [(0, 0), (5, 0), (0, 5), (7, 7)] {
            let idx = (v + dv) * img.width + u + du;
            assert_eq!(img.data[idx], plain.data[idx], "pixel ({}, {})", u + du, v + dv);
        }
        assert!(img == plain);
        let around_the_camera = Sphere::new(nalgebra::Point3::new(0.1, 0.0, 0.0), 0.05);
        assert!(cam.capture_occluded(&world_from_base, &[around_the_camera], 4).unwrap() == plain);
        assert!(cam.capture_occluded(&world_from_base, &[], 4).unwrap() == plain);
        // The ball is drawn where the geometry puts it: its centre pixel is
        // the occluders' grey (noise σ 2, blur 0.6 px), off it the paper.
        let img = cam.capture_occluded(&world_from_base, &[link], 4).unwrap();
        let centre = cam.model.project(&(cam.base_from_camera.inverse() * link.center)).unwrap();
        let at = |px: [f64; 2]| f64::from(img.data[px[1].round() as usize * img.width + px[0].round() as usize]);
        assert!((at(centre) - OCCLUDER_GREY).abs() < 10.0, "{}", at(centre));
    }

    /// A capsule becomes a chain of balls along its axis that keeps its end
    /// radii; the spheres follow unchanged.
    #[test]
    fn capsules_become_chains_of_balls() {
        let capsule = Capsule {
            a: nalgebra::Point3::new(0.0, 0.0, 0.0),
            b: nalgebra::Point3::new(0.4, 0.0, 0.0),
            radius_a: 0.08,
            radius_b: 0.04,
        };
        let extra = Sphere::new(nalgebra::Point3::new(1.0, 1.0, 1.0), 0.1);
        let balls = occluding_balls(&[extra], &[capsule]);
        // Spacing half the smaller radius: 0.4 / 0.02 = 20 steps.
        assert_eq!(balls.len(), 21 + 1);
        assert_eq!((balls[0].center, balls[0].radius), (capsule.a, 0.08));
        assert_eq!((balls[20].center, balls[20].radius), (capsule.b, 0.04));
        assert!((balls[10].radius - 0.06).abs() < 1e-12);
        assert!(balls.windows(2).take(20).all(|p| (p[1].center - p[0].center).norm() <= 0.02 + 1e-12));
        assert_eq!(balls[21], extra);
    }
}
