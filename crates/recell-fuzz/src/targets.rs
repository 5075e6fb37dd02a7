//! Every parser the CLI reads files with, as a fuzz target: its seeds (the
//! bundled files, or small realistic files made here) and the library call
//! the CLI makes on them, followed by the first use of the result where a
//! bad value would surface (building the world, forward kinematics,
//! detection on a decoded image).

use std::io::Cursor;
use std::sync::OnceLock;

use byteorder::LittleEndian;
use recell_core::limits::utf8;
use recell_ros::msg;
use serde::Serialize;

use crate::mutate::Format;

/// One parser under test.
pub struct Target {
    /// Name, as `recell-fuzz --target NAME` takes it.
    pub name: &'static str,
    /// The input's format (picks the mutations).
    pub format: Format,
    /// Valid inputs the cases are made from.
    pub seeds: Vec<Vec<u8>>,
    /// The parser and the first use of its result: whether the input was
    /// accepted. Any outcome but a panic is fine.
    pub run: fn(&[u8]) -> bool,
}

const PLAN_CELL: &str = recell_plan::bundled::BOLT_CELL_TOML;
const TASKS_CSV: &str = recell_plan::bundled::BOLT_TASKS_CSV;
const TASKS_XLSX: &[u8] = recell_plan::bundled::BOLT_TASKS_XLSX;
const CAMERA: &str = recell_vision::bundled::REALSENSE_D435_1280X720_TOML;
const MARKERS: &str = recell_cell::cell::BUNDLED_MARKERS;
const UR5_URDF: &str = recell_kin::urdf::UR5_URDF;
const FR3_URDF: &str = recell_kin::urdf::FR3_URDF;
/// A recorded skeleton of the operator reaching (the arm scenarios' recording).
const REACH_RECORDING: &str = recell_sim::arm::scenario::RECORDINGS[0].1;

fn text(bytes: &[u8]) -> Option<&str> {
    utf8(bytes).ok()
}

fn bundled_plan_cell() -> &'static recell_plan::CellSpec {
    static CELL: OnceLock<recell_plan::CellSpec> = OnceLock::new();
    CELL.get_or_init(|| recell_plan::io::cell_from_toml_str("bolt_cell.toml", PLAN_CELL).expect("bundled cell parses"))
}

fn bundled_tasks() -> &'static [recell_plan::TaskSpec] {
    static TASKS: OnceLock<Vec<recell_plan::TaskSpec>> = OnceLock::new();
    TASKS.get_or_init(recell_plan::bundled::bolt_tasks)
}

/// Every target, in a fixed order.
pub fn all() -> Vec<Target> {
    vec![
        Target {
            name: "cell-toml",
            format: Format::Toml,
            seeds: vec![recell_cell::cell::BUNDLED_CELL.as_bytes().to_vec()],
            run: |b| {
                text(b).is_some_and(|t| recell_cell::Cell::from_toml_str(t, "fuzz-cell.toml", None).is_ok())
            },
        },
        Target {
            name: "scenario-toml",
            format: Format::Toml,
            seeds: recell_sim::scenario::BUNDLED.iter().map(|(_, t)| t.as_bytes().to_vec()).collect(),
            run: |b| {
                // `World::new` sizes the sensors' queues from the rates.
                text(b)
                    .and_then(|t| recell_sim::scenario::Scenario::from_toml(t, "fuzz-scenario.toml").ok())
                    .is_some_and(|s| recell_sim::world::World::new(s, None).is_ok())
            },
        },
        Target {
            name: "arm-scenario-toml",
            format: Format::Toml,
            seeds: recell_sim::arm::BUNDLED.iter().map(|(_, t)| t.as_bytes().to_vec()).collect(),
            run: |b| {
                text(b).is_some_and(|t| {
                    let src = recell_sim::scenario::Source { name: "fuzz-arm.toml".into(), text: t.into(), dir: None };
                    recell_sim::arm::ArmScenario::load(&src, &[]).is_ok()
                })
            },
        },
        Target {
            name: "task-csv",
            format: Format::Csv,
            seeds: vec![TASKS_CSV.as_bytes().to_vec()],
            run: |b| {
                text(b)
                    .and_then(|t| recell_plan::io::table_from_csv_str("fuzz-tasks.csv", t).ok())
                    .is_some_and(|table| instance(&table))
            },
        },
        Target {
            name: "task-xlsx",
            format: Format::Zip,
            seeds: vec![TASKS_XLSX.to_vec()],
            run: |b| {
                recell_plan::io::table_from_spreadsheet_bytes("fuzz-tasks.xlsx", b.to_vec()).is_ok_and(|t| instance(&t))
            },
        },
        Target {
            name: "task-toml",
            format: Format::Toml,
            seeds: vec![tasks_toml()],
            run: |b| {
                text(b)
                    .and_then(|t| recell_plan::io::table_from_toml_str("fuzz-tasks.toml", t).ok())
                    .is_some_and(|table| instance(&table))
            },
        },
        Target {
            name: "plan-cell-toml",
            format: Format::Toml,
            seeds: vec![PLAN_CELL.as_bytes().to_vec()],
            run: |b| {
                text(b).is_some_and(|t| {
                    let Ok(cell) = recell_plan::io::cell_from_toml_str("fuzz-cell.toml", t) else { return false };
                    let mut origins = recell_plan::Origins::default();
                    recell_plan::io::cell_origins(&mut origins, "fuzz-cell.toml", t);
                    recell_plan::Instance::new_located(bundled_tasks(), &cell, &origins).is_ok()
                })
            },
        },
        Target {
            name: "skeleton-csv",
            format: Format::Csv,
            seeds: vec![
                skeleton_csv(),
                REACH_RECORDING.lines().take(12).flat_map(|l| l.bytes().chain(std::iter::once(b'\n'))).collect(),
            ],
            run: |b| {
                text(b).is_some_and(|t| recell_core::skeleton::read_csv(t).is_ok())
            },
        },
        Target {
            name: "openface-csv",
            format: Format::Csv,
            seeds: vec![openface_csv()],
            run: |b| {
                recell_gaze::read_all(Cursor::new(b), "fuzz-openface.csv", &recell_gaze::ReaderConfig::default())
                    .is_ok_and(|r| !r.samples.is_empty())
            },
        },
        Target { name: "calibration-csv", format: Format::Csv, seeds: calibration_csvs(), run: calibration },
        Target {
            name: "dynamics-csv",
            format: Format::Csv,
            seeds: dynamics_csvs(),
            run: |b| {
                text(b).is_some_and(|t| {
                    let run = recell_dyn::runs::Run::parse("FUZZ", "fuzz-run.csv", t).is_ok();
                    let vel = recell_dyn::runs::parse_velocity("fuzz-vel.csv", t).is_ok();
                    let arm = recell_dyn::runs::parse_arm_trajectory("fuzz-q.csv", t, 6).is_ok();
                    let points = recell_dyn::calibration::CalibrationPoints::parse("fuzz-points.csv", t).is_ok();
                    run || vel || arm || points
                })
            },
        },
        Target {
            name: "track-csv",
            format: Format::Csv,
            seeds: vec![
                b"t_s,x_m,y_m\n0,0,0\n1,0.5,0.1\n2,1.0,0.3\n".to_vec(),
                b"t_s,x_m,y_m\n# operator walks to the bench\n0.0,3.0,-1.0\n2.5,2.1,-0.4\n5.0,1.2,0.2\n9.0,1.2,0.2\n".to_vec(),
            ],
            run: |b| {
                text(b).is_some_and(|t| recell_sim::people::parse_track(t, "fuzz-track.csv", "people[0].walk").is_ok())
            },
        },
        Target {
            name: "camera-toml",
            format: Format::Toml,
            seeds: vec![CAMERA.as_bytes().to_vec()],
            run: |b| {
                text(b).is_some_and(|t| recell_vision::CameraModel::from_toml_str(t).is_ok())
            },
        },
        Target {
            name: "map-toml",
            format: Format::Toml,
            seeds: vec![MARKERS.as_bytes().to_vec()],
            run: |b| {
                text(b).is_some_and(|t| recell_vision::MarkerMap::from_toml_str(t).is_ok())
            },
        },
        Target {
            name: "hand-eye-toml",
            format: Format::Toml,
            seeds: vec![b"# camera pose in the arm base frame\n[base_from_camera]\nxyz = [0.412300, -0.120000, 0.655000]\nrpy_deg = [-120.50000, 0.20000, -90.10000]\n".to_vec()],
            run: |b| {
                text(b).is_some_and(|t| recell_io::table::hand_eye_from_toml_str("fuzz-he.toml", t).is_ok())
            },
        },
        Target { name: "png", format: Format::Png, seeds: vec![marker_png()], run: image_case },
        Target { name: "jpeg", format: Format::Jpeg, seeds: vec![marker_jpeg()], run: image_case },
        Target {
            name: "mcap",
            format: Format::Mcap,
            seeds: vec![recording()],
            run: |b| {
                recell_io::recording::parse_recording(b, "fuzz.mcap").is_ok_and(|r| r.truncated.is_none())
            },
        },
        Target {
            name: "urdf",
            format: Format::Xml,
            seeds: vec![UR5_URDF.as_bytes().to_vec(), FR3_URDF.as_bytes().to_vec()],
            run: |b| {
                text(b).and_then(|t| recell_kin::urdf::chain_from_urdf_str(t, None, None).ok()).is_some_and(|chain| {
                    let mut data = recell_kin::ChainData::new(&chain);
                    recell_kin::forward_kinematics(&chain, &mut data, &vec![0.1; chain.dof()]).is_ok()
                })
            },
        },
        Target { name: "cdr", format: Format::Cdr, seeds: cdr_seeds(), run: cdr_case },
    ]
}

fn instance(table: &recell_plan::io::TaskTable) -> bool {
    let origins = recell_plan::Origins {
        tasks_file: table.source.clone(),
        task_rows: table.rows.clone(),
        ..recell_plan::Origins::default()
    };
    recell_plan::Instance::new_located(&table.tasks, bundled_plan_cell(), &origins).is_ok()
}

fn tasks_toml() -> Vec<u8> {
    let tasks = recell_plan::bundled::bolt_tasks();
    let mut s = String::new();
    for t in tasks.iter().take(12) {
        s += &format!("[[task]]\nid = \"{}\"\nzone = \"{}\"\npredecessors = {:?}\n", t.id, t.zone, t.predecessors);
        if let Some(na) = t.na {
            s += &format!("na = {na:?}\n");
        }
        for (kind, m) in [("human", &t.human), ("robot", &t.robot)] {
            if let Some(m) = m {
                s += &format!("{kind} = {{ duration_s = {:?}, tool = \"{}\" }}\n", m.duration_s, m.tool);
            }
        }
        s.push('\n');
    }
    s.into_bytes()
}

fn skeleton_csv() -> Vec<u8> {
    use recell_core::skeleton::{JOINT_COUNT, SkeletonFrame, TrackingState};
    let frames: Vec<SkeletonFrame> = (0..6)
        .map(|k| {
            let mut f = SkeletonFrame::empty(k as f64 / 30.0, (k % 2) as u32);
            for j in 0..JOINT_COUNT {
                f.joints[j] = recell_core::Point3::new(0.01 * j as f64, 1.0 - 0.03 * j as f64, 2.5 + 0.001 * k as f64);
                f.states[j] = if j % 7 == 3 { TrackingState::Inferred } else { TrackingState::Tracked };
            }
            f
        })
        .collect();
    recell_core::skeleton::write_csv(&frames).into_bytes()
}

fn openface_csv() -> Vec<u8> {
    let config = recell_gaze::synth::SynthConfig::dissertation_loop();
    let mut out = Vec::new();
    let _ = recell_gaze::synth::write_session(&config, &mut out);
    // A few rows are enough to reach every column's check.
    let text = String::from_utf8_lossy(&out);
    text.lines().take(8).flat_map(|l| l.bytes().chain(std::iter::once(b'\n'))).collect()
}

fn calibration_csvs() -> Vec<Vec<u8>> {
    let points = "source_x,source_y,source_z,target_x,target_y,target_z\n\
        0.0,0.0,0.0,1.2,-0.4,0.05\n2.0,0.1,0.0,2.9,0.74,0.07\n0.5,1.8,0.0,0.06,0.83,0.08\n\
        1.5,1.5,0.3,1.43,1.49,0.36\n-0.5,0.8,0.1,0.16,-0.35,0.15\n";
    let cones = "kinect_x,kinect_y,kinect_z,world_x,world_y,world_z\n0.1,0.2,2.5,0,0,0\n0.9,0.25,2.6,0.8,0,0\n0.2,0.9,2.4,0,0.7,0\n";
    let hand_eye = "tcp_x,tcp_y,tcp_z,tcp_rx,tcp_ry,tcp_rz,cam_x,cam_y,cam_z,cam_rx,cam_ry,cam_rz\n\
        0.4,0.1,0.3,0.1,0.2,0.0,0.05,0.02,0.8,3.0,0.1,0.0\n0.5,-0.1,0.35,0.0,0.3,0.4,-0.02,0.06,0.75,2.9,-0.2,0.3\n\
        0.45,0.0,0.5,0.5,0.0,-0.2,0.01,-0.1,0.7,3.1,0.4,-0.1\n0.35,0.2,0.4,-0.3,0.1,0.2,0.08,0.03,0.85,2.8,0.0,0.2\n";
    vec![points.into(), cones.into(), hand_eye.into()]
}

/// The calibration subcommands: the table reader, then the fits on its rows.
fn calibration(b: &[u8]) -> bool {
    let mut accepted = false;
    use recell_io::table::read_columns;
    const POINTS: [&str; 6] = ["source_x", "source_y", "source_z", "target_x", "target_y", "target_z"];
    if let Ok(t) = read_columns("fuzz-points.csv", b, &POINTS, &[], 200, None) {
        let source: Vec<_> = t.rows.iter().map(|r| recell_core::Point3::new(r[0], r[1], r[2])).collect();
        let target: Vec<_> = t.rows.iter().map(|r| recell_core::Point3::new(r[3], r[4], r[5])).collect();
        accepted |= recell_vision::calibration::rigid(&source, &target).is_ok();
        let _ = recell_vision::calibration::three_point(&source, &target);
    }
    if let Ok(t) = read_columns(
        "fuzz-cones.csv",
        b,
        &["kinect_x", "kinect_y", "kinect_z"],
        &["world_x", "world_y", "world_z"],
        3,
        None,
    ) && t.rows.len() == 3
    {
        let p = |r: &Vec<f64>, k: usize| recell_core::Point3::new(r[k], r[k + 1], r[k + 2]);
        let kin = [p(&t.rows[0], 0), p(&t.rows[1], 0), p(&t.rows[2], 0)];
        let world = t.has_optional.then(|| [p(&t.rows[0], 3), p(&t.rows[1], 3), p(&t.rows[2], 3)]);
        accepted |= recell_vision::calibration::kinect_from_cones(&kin, world.as_ref()).is_ok();
    }
    const HE: [&str; 12] = [
        "tcp_x", "tcp_y", "tcp_z", "tcp_rx", "tcp_ry", "tcp_rz", "cam_x", "cam_y", "cam_z", "cam_rx", "cam_ry",
        "cam_rz",
    ];
    if let Ok(t) = read_columns("fuzz-he.csv", b, &HE, &[], 200, None) {
        use recell_vision::pose::from_rvec_tvec;
        let a: Vec<_> = t.rows.iter().map(|r| from_rvec_tvec([r[3], r[4], r[5]], [r[0], r[1], r[2]])).collect();
        let c: Vec<_> = t.rows.iter().map(|r| from_rvec_tvec([r[9], r[10], r[11]], [r[6], r[7], r[8]])).collect();
        let _ = recell_core::handeye::hand_eye_three_point(&a, &c);
        accepted |= recell_core::handeye::hand_eye_least_squares(&a, &c).is_ok();
    }
    accepted
}

fn dynamics_csvs() -> Vec<Vec<u8>> {
    let mut run = String::from("t,v_set,omega_set,x,y,phi,q1,q2,q3,q4,q5,q6\n");
    let mut vel = String::from("t,v_set,omega_set\n");
    for k in 0..30 {
        let t = k as f64 * 0.1;
        run += &format!(
            "{t:.2},{:.3},{:.3},{:.4},{:.4},{:.4},0.1,-1.57,0.2,-1.57,0.0,{:.3}\n",
            0.5,
            0.1,
            0.05 * k as f64,
            0.001 * k as f64,
            0.01 * k as f64,
            0.02 * k as f64
        );
        vel += &format!("{t:.2},{:.3},{:.3}\n", (0.1 * k as f64).min(1.0), 0.0);
    }
    let points = "point,mir_x,mir_y,mir_z,mocap_x,mocap_y,mocap_z\n1,0.3,0.2,0.1,1.3,0.5,0.1\n2,-0.3,0.2,0.1,0.7,0.5,0.1\n3,0.0,-0.25,0.4,1.0,0.05,0.4\n";
    vec![run.into_bytes(), vel.into_bytes(), points.as_bytes().to_vec()]
}

fn marker_gray() -> recell_vision::GrayImage {
    let dict = recell_vision::DictionaryName::Dict4x4_50.dictionary();
    let m = recell_vision::render::marker_image(dict, 3, 48, 1).expect("marker renders");
    // A white quiet zone around the marker, so that the detector finds it.
    let side = m.width + 32;
    let mut data = vec![255u8; side * side];
    for y in 0..m.height {
        for x in 0..m.width {
            data[(y + 16) * side + x + 16] = m.get(x, y);
        }
    }
    recell_vision::GrayImage::from_raw(side, side, data).expect("sizes match")
}

fn encode(format: image::ImageFormat) -> Vec<u8> {
    let g = marker_gray();
    let img = image::GrayImage::from_raw(g.width as u32, g.height as u32, g.data).expect("sizes match");
    let mut out = Vec::new();
    img.write_to(&mut Cursor::new(&mut out), format).expect("encodes");
    out
}

fn marker_png() -> Vec<u8> {
    encode(image::ImageFormat::Png)
}

fn marker_jpeg() -> Vec<u8> {
    encode(image::ImageFormat::Jpeg)
}

/// What `recell markers detect` does with an image file: decode (within the
/// CLI's limits), convert to grey, detect markers.
fn image_case(b: &[u8]) -> bool {
    let Ok(mut reader) = image::ImageReader::new(Cursor::new(b)).with_guessed_format() else { return false };
    // The CLI's limits (`recell markers detect`): 8192 px a side, 512 MB.
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(8192);
    limits.max_image_height = Some(8192);
    limits.max_alloc = Some(512 << 20);
    reader.limits(limits);
    let Ok(decoded) = reader.decode() else { return false };
    let (w, h) = (decoded.width() as usize, decoded.height() as usize);
    let gray = match decoded {
        image::DynamicImage::ImageLuma8(g) => recell_vision::GrayImage::from_raw(w, h, g.into_raw()),
        other => recell_vision::GrayImage::from_rgb(w, h, other.to_rgb8().as_raw()),
    };
    let Ok(gray) = gray else { return false };
    let Ok(mut d) = recell_vision::Detector::new(
        recell_vision::DictionaryName::Dict4x4_50,
        recell_vision::DetectorParams::default(),
    ) else {
        return false;
    };
    !d.detect(&gray).is_empty()
}

fn recording() -> Vec<u8> {
    let mut buf = Cursor::new(Vec::new());
    let mut rec = recell_io::recording::Recorder::new(&mut buf).expect("recorder");
    for k in 0..20 {
        let t = k as f64 * 0.5;
        rec.json(
            "/cell/sample",
            t,
            &serde_json::json!({"t_s": t, "separation_m": 0.8 - 0.01 * k as f64, "stop": false}),
        )
        .expect("writes");
        if k % 5 == 0 {
            rec.json("/cell/event", t, &serde_json::json!({"kind": "task_start", "task": format!("D{k}")}))
                .expect("writes");
        }
    }
    rec.finish().expect("finishes");
    buf.into_inner()
}

/// The message types recell reads from ROS 2, by the first byte of a case.
const CDR_TYPES: u8 = 7;

fn cdr<T: Serialize>(kind: u8, value: &T) -> Vec<u8> {
    let mut out = vec![kind];
    out.extend(cdr_encoding::to_vec::<T, LittleEndian>(value).expect("serialises"));
    out
}

fn cdr_seeds() -> Vec<Vec<u8>> {
    let header = msg::Header { stamp: msg::Time { sec: 12, nanosec: 500 }, frame_id: "map".into() };
    let pose = msg::Pose {
        position: msg::Point { x: 1.0, y: -0.5, z: 0.0 },
        orientation: msg::Quaternion { x: 0.0, y: 0.0, z: 0.38, w: 0.92 },
    };
    let image = msg::Image {
        header: header.clone(),
        height: 4,
        width: 6,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: 18,
        data: (0..72).map(|k| (k * 3) as u8).collect(),
    };
    vec![
        cdr(
            0,
            &msg::PoseWithCovarianceStamped {
                header: header.clone(),
                pose: msg::PoseWithCovariance { pose, covariance: msg::Covariance::default() },
            },
        ),
        cdr(1, &msg::PoseArray { header: header.clone(), poses: vec![pose, pose] }),
        cdr(
            2,
            &msg::JointState {
                header: header.clone(),
                name: vec!["j1".into(), "j2".into()],
                position: vec![0.1, -1.2],
                velocity: vec![0.0, 0.1],
                effort: vec![],
            },
        ),
        cdr(
            3,
            &msg::Twist {
                linear: msg::Vector3 { x: 0.3, y: 0.0, z: 0.0 },
                angular: msg::Vector3 { x: 0.0, y: 0.0, z: 0.2 },
            },
        ),
        cdr(
            4,
            &msg::Float64MultiArray {
                layout: msg::MultiArrayLayout {
                    dim: vec![msg::MultiArrayDimension { label: "joints".into(), size: 3, stride: 3 }],
                    data_offset: 0,
                },
                data: vec![0.1, 0.2, 0.3],
            },
        ),
        cdr(5, &image),
        cdr(6, &msg::StringMessage { data: "D3: bolts of the connector".into() }),
    ]
}

fn cdr_case(b: &[u8]) -> bool {
    let Some((&kind, payload)) = b.split_first() else { return false };
    use cdr_encoding::from_bytes;
    match kind % CDR_TYPES {
        0 => from_bytes::<msg::PoseWithCovarianceStamped, LittleEndian>(payload)
            .is_ok_and(|(m, _)| m.pose.pose.is_finite() && m.pose.pose.yaw().is_finite()),
        1 => from_bytes::<msg::PoseArray, LittleEndian>(payload)
            .is_ok_and(|(m, _)| m.poses.iter().all(msg::Pose::is_finite)),
        2 => from_bytes::<msg::JointState, LittleEndian>(payload).is_ok(),
        3 => from_bytes::<msg::Twist, LittleEndian>(payload).is_ok(),
        4 => from_bytes::<msg::Float64MultiArray, LittleEndian>(payload).is_ok(),
        5 => from_bytes::<msg::Image, LittleEndian>(payload)
            .is_ok_and(|(m, _)| m.problem().is_none() && m.to_gray().is_some()),
        _ => from_bytes::<msg::StringMessage, LittleEndian>(payload).is_ok(),
    }
}
