//! What the robot's marker camera sees from each station of the bundled
//! cell, past its own parked arm: every station must show enough markers for
//! the localisation of section 5.1.4 to be as good as with nothing in the way.

use nalgebra::Point3;
use recell_cell::cell::{Cell, world_from_base};
use recell_cell::executive::RobotAgent;
use recell_cell::localise::localise_in_image;
use recell_core::shapes::Sphere;
use recell_kin::{ChainData, forward_kinematics};
use recell_sim::camera::occluding_balls;
use recell_vision::{Detector, DetectorParams};

/// One station's view: markers detected and used, and the arm target's error
/// (mm) through the marker localisation, with and without the arm in the way.
#[derive(Debug)]
struct View {
    zone: String,
    seen_clear: usize,
    used_clear: usize,
    error_clear_mm: f64,
    seen_past_arm: usize,
    used_past_arm: usize,
    error_past_arm_mm: f64,
}

/// The views from every station, each with the base off it by each of
/// `offsets` (along world x, along world y, m; heading, degrees).
fn views(cell: &Cell, offsets: &[(f64, f64, f64)]) -> Vec<View> {
    let q = cell.arm_home().unwrap();
    let robot = RobotAgent::new(cell, &q).unwrap();
    let mut data = ChainData::new(robot.chain());
    forward_kinematics(robot.chain(), &mut data, &q).unwrap();
    let spheres = robot.sphere_model();
    let camera = cell.marker_camera(7);
    let mut detector = Detector::new(cell.markers.dictionary, DetectorParams::default()).unwrap();
    let mut out = Vec::new();
    for zone in &cell.zones {
        let (Some(station), Some(target)) = (zone.robot_station, zone.robot_target_in_pack) else { continue };
        for &(dx, dy, dheading_deg) in offsets {
            let pose = recell_nav::Pose2::new(
                station.position.x + dx,
                station.position.y + dy,
                station.heading_rad + f64::to_radians(dheading_deg),
            );
            let world_from_base = world_from_base(&pose);
            let mut placed = vec![Sphere::new(Point3::origin(), 0.0); spheres.spheres().len()];
            spheres.place(&data, &(world_from_base * cell.base_from_arm()), &mut placed);
            let true_in_base = world_from_base.inverse() * cell.world_from_pack() * target;
            let mut look = |balls: &[Sphere]| {
                let image = camera.capture_occluded(&world_from_base, balls, 1).unwrap();
                match localise_in_image(cell, &mut detector, &image) {
                    Ok(found) => {
                        let l = &found.localisation;
                        let err = ((l.base_from_pack * target) - true_in_base).norm() * 1e3;
                        (found.ids.len(), l.markers, err)
                    }
                    Err(_) => (0, 0, f64::INFINITY),
                }
            };
            let (seen_clear, used_clear, error_clear_mm) = look(&[]);
            let (seen_past_arm, used_past_arm, error_past_arm_mm) = look(&occluding_balls(&placed, &[]));
            out.push(View {
                zone: format!("{} {dx:+} {dy:+} {dheading_deg:+}", zone.id),
                seen_clear,
                used_clear,
                error_clear_mm,
                seen_past_arm,
                used_past_arm,
                error_past_arm_mm,
            });
        }
    }
    out
}

fn check(offsets: &[(f64, f64, f64)]) {
    let cell = Cell::bundled().unwrap();
    let views = views(&cell, offsets);
    let stations = cell.zones.iter().filter(|z| z.robot_station.is_some()).count();
    assert_eq!(views.len(), offsets.len() * stations);
    for v in &views {
        let at = &v.zone;
        assert!(v.used_clear >= 3 && v.error_clear_mm < 1.0, "{at}, nothing in the way: {v:?}");
        assert!(v.used_past_arm >= 3, "{at}: too few markers past the arm: {v:?}");
        assert_eq!(v.seen_past_arm, v.seen_clear, "{at}: the arm hides markers: {v:?}");
        assert!(v.error_past_arm_mm < 1.0, "{at}: {v:?}");
    }
}

#[test]
fn every_station_sees_the_markers_past_the_parked_arm() {
    check(&[(0.0, 0.0, 0.0)]);
}

#[test]
fn so_does_a_base_stopped_a_few_centimetres_off_its_station() {
    // The base stops within 4 cm of its station (goal tolerance) and a few
    // degrees of its heading.
    check(&[(0.04, 0.0, 2.0), (-0.04, 0.0, -2.0), (0.0, 0.04, -2.0), (0.0, -0.04, 2.0)]);
}
