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
            format: Format::Xlsx,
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
            seeds: openface_csvs(),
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
        Target {
            name: "opencv-dict-yaml",
            format: Format::Yaml,
            seeds: vec![DICT_3X3_YML.as_bytes().to_vec(), DICT_4X4_YML.as_bytes().to_vec()],
            run: |b| {
                // `--dict FILE.yml`: the dictionary, then a marker drawn with it.
                text(b).and_then(|t| recell_vision::dictionary::Dictionary::from_opencv_yaml(t, "fuzz").ok()).is_some_and(
                    |d| {
                        let last = d.len().saturating_sub(1) as u32;
                        recell_vision::render::marker_image(&d, last, 64, 1).is_ok()
                    },
                )
            },
        },
        Target {
            name: "opencv-params-yaml",
            format: Format::Yaml,
            seeds: vec![PARAMS_DEFAULT_YML.as_bytes().to_vec(), ARUCO_DETECTOR_YML.as_bytes().to_vec()],
            run: |b| {
                // `--params FILE.yml`: the mapped parameters, then a detector built with them.
                text(b).and_then(|t| recell_vision::opencv_params::from_opencv_yaml(t).ok()).is_some_and(|p| {
                    recell_vision::Detector::new(recell_vision::DictionaryName::Dict4x4_50, p.params).is_ok()
                })
            },
        },
        Target {
            name: "board-toml",
            format: Format::Toml,
            seeds: vec![
                CHARUCO_TOML.as_bytes().to_vec(),
                CHARUCO_LEGACY_TOML.as_bytes().to_vec(),
                b"type = \"grid\"\ncolumns = 3\nrows = 2\nmarker_length = 0.04\nmarker_separation = 0.01\ndictionary = \"4x4_50\"\nfirst_id = 5\n".to_vec(),
            ],
            run: |b| {
                // `--board FILE`: the board with a predefined dictionary, laid out and drawn small.
                text(b).and_then(|t| recell_vision::board::BoardSpec::from_toml_str(t).ok()).is_some_and(|spec| {
                    let Ok(name) = spec.dictionary.parse::<recell_vision::DictionaryName>() else { return false };
                    recell_vision::board::Board::new(spec, std::sync::Arc::new(name.dictionary().clone()))
                        .is_ok_and(|board| board.image(160, 160, 4, 1).is_ok())
                })
            },
        },
        Target {
            name: "kinect-csv",
            format: Format::Csv,
            seeds: vec![kinect_csv()],
            run: |b| {
                text(b).is_some_and(|t| {
                    let mapping = kinect_mapping();
                    let r = recell_body::kinect_csv::read_csv(t, "fuzz-kinect.csv", &mapping);
                    r.is_ok_and(|r| all_finite(&r))
                })
            },
        },
        Target {
            name: "kinect-mapping-toml",
            format: Format::Toml,
            seeds: vec![KINECT_MAPPING.as_bytes().to_vec()],
            run: |b| {
                static CSV: OnceLock<String> = OnceLock::new();
                let csv = CSV.get_or_init(|| String::from_utf8(kinect_csv()).expect("UTF-8"));
                text(b)
                    .and_then(|t| recell_body::kinect_csv::CsvMapping::parse(t, "fuzz-mapping.toml").ok())
                    .is_some_and(|m| {
                        recell_body::kinect_csv::read_csv(csv, "kinect.csv", &m).is_ok_and(|r| all_finite(&r))
                    })
            },
        },
        Target {
            name: "ntu-skeleton",
            format: Format::Csv,
            seeds: vec![ntu_text()],
            run: |b| {
                text(b).is_some_and(|t| {
                    recell_body::read_ntu(t, "fuzz.skeleton", recell_body::NTU_FRAME_RATE_HZ)
                        .is_ok_and(|r| all_finite(&r))
                })
            },
        },
        Target {
            name: "azure-json",
            format: Format::Json,
            seeds: vec![azure_json()],
            run: |b| {
                text(b).is_some_and(|t| {
                    recell_body::azure_json::read_azure_json(t, "fuzz-azure.json").is_ok_and(|r| all_finite(&r))
                })
            },
        },
    ]
}

const DICT_3X3_YML: &str = include_str!("../../recell-vision/tests/data/opencv_files/dict_3x3_6.yml");
const DICT_4X4_YML: &str = include_str!("../../recell-vision/tests/data/opencv_files/dict_4x4_40.yml");
const PARAMS_DEFAULT_YML: &str =
    include_str!("../../recell-vision/tests/data/opencv_files/detector_params_default.yml");
const ARUCO_DETECTOR_YML: &str = include_str!("../../recell-vision/tests/data/opencv_files/aruco_detector.yml");
const CHARUCO_TOML: &str = include_str!("../../recell-vision/tests/data/opencv_files/charuco_5x7.toml");
const CHARUCO_LEGACY_TOML: &str = include_str!("../../recell-vision/tests/data/opencv_files/charuco_4x6_legacy.toml");

/// A body reader's oracle: what it accepted holds finite times and joints
/// (an infinite value read with no error is a wrong answer, reported as a crash).
fn all_finite(r: &recell_body::BodyRecording) -> bool {
    for b in &r.bodies {
        let s = &b.skeleton;
        assert!(
            s.time_s.is_finite() && s.joints.iter().all(|p| p.coords.iter().all(|v| v.is_finite())),
            "accepted a non-finite time or joint: body {} frame {}",
            b.body_id,
            b.frame_index
        );
    }
    true
}

/// The Kinect V2 CSV mapping of the seeds (as `recell-body`'s tests write it).
const KINECT_MAPPING: &str = "time = \"Time\"\ntime_scale_s = 0.001\nbody = \"BodyId\"\nx = \"{joint}_X\"\ny = \"{joint}_Y\"\nz = \"{joint}_Z\"\nstate = \"{joint}_State\"\n[names]\nSpineBase = \"SPINE_BASE\"\n";

fn kinect_mapping() -> recell_body::kinect_csv::CsvMapping {
    static MAPPING: OnceLock<recell_body::kinect_csv::CsvMapping> = OnceLock::new();
    MAPPING
        .get_or_init(|| {
            recell_body::kinect_csv::CsvMapping::parse(KINECT_MAPPING, "kinect.toml").expect("mapping parses")
        })
        .clone()
}

/// Two people under shared timestamps (ms), a missing joint, an inferred one.
fn kinect_csv() -> Vec<u8> {
    use recell_core::skeleton::JointId;
    let name = |j: JointId| if j == JointId::SpineBase { "SPINE_BASE" } else { j.name() };
    let mut header = vec!["Time".to_string(), "BodyId".to_string()];
    for j in JointId::ALL {
        for axis in ["X", "Y", "Z"] {
            header.push(format!("{}_{axis}", name(j)));
        }
        header.push(format!("{}_State", name(j)));
    }
    let mut s = header.join(",") + "\n";
    for (t, body) in [(33, 1), (33, 2), (66, 1), (100, 1), (100, 2)] {
        let mut row = vec![t.to_string(), body.to_string()];
        for j in JointId::ALL {
            let missing = t == 66 && j == JointId::FootLeft;
            for v in [0.01 * j.index() as f64 + 0.7 * body as f64, 1.0 - 0.05 * j.index() as f64, 2.5] {
                row.push(if missing { String::new() } else { format!("{v:.4}") });
            }
            let state = if missing {
                "NotTracked"
            } else if j == JointId::WristRight {
                "Inferred"
            } else {
                "Tracked"
            };
            row.push(state.into());
        }
        s += &(row.join(",") + "\n");
    }
    s.into_bytes()
}

/// An NTU RGB+D `.skeleton` file: three frames, two people in the second.
fn ntu_text() -> Vec<u8> {
    use recell_core::skeleton::JOINT_COUNT;
    let mut s = String::from("3\n");
    for f in 0..3 {
        let ids: &[u64] =
            if f == 1 { &[72_057_594_037_931_101, 72_057_594_037_931_345] } else { &[72_057_594_037_931_101] };
        s += &format!("{}\n", ids.len());
        for (k, id) in ids.iter().enumerate() {
            s += &format!("{id} 0 1 1 1 1 0 0.0127 -0.0391 2\n{JOINT_COUNT}\n");
            for j in 0..JOINT_COUNT {
                let (x, y, z) = (k as f64 * 0.9 - 0.4 + 0.01 * j as f64, 0.8 - 0.06 * j as f64, 2.6 + 0.01 * f as f64);
                s += &format!("{x:.7} {y:.7} {z:.7} 260.1 190.2 1003.4 580.6 0.12 -0.03 0.98 0.01 {}\n", 1 + j % 2);
            }
        }
    }
    s.into_bytes()
}

/// Azure Kinect offline-processor JSON: two frames, two bodies in the second.
fn azure_json() -> Vec<u8> {
    use recell_core::skeleton::AZURE_JOINT_COUNT;
    let body = |id: u64| {
        let pos: Vec<String> = (0..AZURE_JOINT_COUNT)
            .map(|j| {
                format!(
                    "[{:.3},{:.3},{:.3}]",
                    -350.0 + 700.0 * id as f64 + 7.0 * j as f64,
                    600.0 - 45.0 * j as f64,
                    2200.0
                )
            })
            .collect();
        let conf: Vec<&str> = (0..AZURE_JOINT_COUNT).map(|j| if j == 8 { "1" } else { "2" }).collect();
        format!(
            "{{\"body_id\":{id},\"joint_positions\":[{}],\"joint_orientations\":[{}],\"joint_confidence\":[{}]}}",
            pos.join(","),
            vec!["[0.71,-0.02,0.70,0.01]"; AZURE_JOINT_COUNT].join(","),
            conf.join(",")
        )
    };
    format!(
        "{{\"frames\":[\n{{\"bodies\":[{}],\"frame_id\":0,\"num_bodies\":1,\"timestamp_usec\":2366}},\n{{\"bodies\":[{},{}],\"frame_id\":1,\"num_bodies\":2,\"timestamp_usec\":35699}}\n],\"k4abt_sdk_version\":\"1.1.2\",\"start_offset_usec\":0}}\n",
        body(1),
        body(1),
        body(2)
    )
    .into_bytes()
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

/// OpenFace files with the artefacts of real ones: all columns; gaze only
/// with a spaced header; two faces with constant garbage on a lost face.
fn openface_csvs() -> Vec<Vec<u8>> {
    use recell_gaze::synth::{Artefacts, SynthConfig, write_session};
    let full = SynthConfig::dissertation_loop();
    let mut gaze_only = SynthConfig::dissertation_loop();
    gaze_only.spaced_header = true;
    gaze_only.artefacts = Artefacts { pose: false, aus: false, eye_landmarks: false, ..Artefacts::default() };
    let mut garbage = SynthConfig::dissertation_loop();
    garbage.artefacts =
        Artefacts { eye_landmarks: false, garbage_start_s: 0.05, second_face: true, ..Artefacts::default() };
    [full, gaze_only, garbage]
        .iter()
        .map(|config| {
            let mut out = Vec::new();
            let _ = write_session(config, &mut out);
            // A few rows are enough to reach every column's check.
            let text = String::from_utf8_lossy(&out);
            text.lines().take(10).flat_map(|l| l.bytes().chain(std::iter::once(b'\n'))).collect()
        })
        .collect()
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
