//! `recell locate` on an image the simulated marker camera takes of the
//! bundled cell's table from the first robot station: the pack's pose in the
//! camera (`camera_from_pack`) and an object's position in the base frame
//! come out where the scene put them.

use std::path::PathBuf;
use std::process::Command;

use nalgebra::{Point3, Vector3};
use recell_cell::cell::{BUNDLED_MARKERS, Cell, world_from_base};
use recell_cell::{Dispatcher, plan};
use serde_json::Value;

fn work_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("recell-locate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn xyz(pose: &Value) -> Vector3<f64> {
    let v = |i: usize| pose["xyz"][i].as_f64().unwrap_or_else(|| panic!("no xyz in {pose}"));
    Vector3::new(v(0), v(1), v(2))
}

#[test]
fn locate_finds_the_pack_and_a_bolt_where_the_scene_put_them() {
    let cell = Cell::bundled().unwrap();
    let schedule = plan(&cell);
    let task = Dispatcher::new(&cell.instance, &schedule).remaining(recell_plan::AgentKind::Robot)[0];
    let station = cell.zones[cell.instance.tasks[task].zone].robot_station.unwrap();
    let world_from_base = world_from_base(&station);
    let camera = cell.marker_camera(3);
    let image = camera.capture(&world_from_base, 0).unwrap();

    let dir = work_dir();
    let png = dir.join("markers.png");
    image::GrayImage::from_raw(image.width as u32, image.height as u32, image.data).unwrap().save(&png).unwrap();
    // The cell's map with a bolt on the pack, 2 cm above the tray floor.
    let pack_from_bolt = Point3::new(0.5, 0.6, 0.02);
    let map = dir.join("map.toml");
    let objects = format!(
        "\n[[objects]]\nname = \"bolt\"\nxyz = [{}, {}, {}]\n",
        pack_from_bolt.x, pack_from_bolt.y, pack_from_bolt.z
    );
    std::fs::write(&map, format!("{BUNDLED_MARKERS}{objects}")).unwrap();
    let camera_file = dir.join("camera.toml");
    std::fs::write(&camera_file, recell_vision::bundled::REALSENSE_D435_1280X720_TOML).unwrap();
    let base_from_camera = cell.base_from_camera();
    let (roll, pitch, yaw) = base_from_camera.rotation.euler_angles();
    let t = base_from_camera.translation.vector;
    let hand_eye = dir.join("hand_eye.toml");
    std::fs::write(
        &hand_eye,
        format!(
            "[base_from_camera]\nxyz = [{}, {}, {}]\nrpy_deg = [{}, {}, {}]\n",
            t.x,
            t.y,
            t.z,
            roll.to_degrees(),
            pitch.to_degrees(),
            yaw.to_degrees()
        ),
    )
    .unwrap();

    let out = Command::new(env!("CARGO_BIN_EXE_recell"))
        .arg("locate")
        .arg("--map")
        .arg(&map)
        .arg("--camera")
        .arg(&camera_file)
        .arg("--hand-eye")
        .arg(&hand_eye)
        .arg(&png)
        .arg("--json")
        .output()
        .expect("recell runs");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "recell locate failed ({:?}):\n{stderr}", out.status.code());
    let doc: Value = serde_json::from_str(&stdout).unwrap();

    assert!(doc["inliers"].as_array().unwrap().len() >= 2, "{doc}");
    let camera_from_pack = camera.camera_from_pack(&world_from_base);
    let error_m = (xyz(&doc["camera_from_pack"]) - camera_from_pack.translation.vector).norm();
    assert!(error_m < 0.01, "camera_from_pack off by {error_m} m: {}", doc["camera_from_pack"]);
    let objects = doc["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 1, "{doc}");
    assert_eq!(objects[0]["name"], "bolt");
    let truth = base_from_camera * camera_from_pack * pack_from_bolt;
    let error_m = (xyz(&objects[0]["base_from_object"]) - truth.coords).norm();
    assert!(error_m < 0.01, "bolt off by {error_m} m in the base: {}", objects[0]["base_from_object"]);
    std::fs::remove_dir_all(&dir).ok();
}
