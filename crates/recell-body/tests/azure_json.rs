//! The Azure Kinect offline processor's JSON on generated recordings: two
//! bodies with their ids, dropped frames, millimetres, the 32 joints mapped
//! onto 25, and malformed files refused with the JSON path named.

use nalgebra::Point3;
use recell_body::azure_json::read_azure_json;
use recell_core::skeleton::{AZURE_JOINT_COUNT, JointId, TrackingState};

const OPERATOR: u64 = 1;
const COLLEAGUE: u64 = 2;

/// Azure joint `j` of `body` at time `t`, millimetres, depth camera frame
/// (x right, y down, z forward): a standing person swaying, 2.2 m away.
fn joint_mm(body: u64, t: f64, j: usize) -> [f64; 3] {
    let sway = 40.0 * (1.3 * t).sin();
    let x = -350.0 + 700.0 * (body - 1) as f64 + sway + 7.0 * j as f64;
    let y = 600.0 - 45.0 * j as f64;
    let z = 2200.0 + 500.0 * (body - 1) as f64 + 3.0 * j as f64;
    [x, y, z]
}

/// Frames of 33.3 ms with ids 0.., frames 4 and 9–10 dropped (absent from
/// the file, as the SDK does when a capture fails), the colleague from
/// frame 6 on, a frame with nobody (frame 13); levels written when `levels`.
fn azure_text(frames: usize, levels: bool) -> String {
    let mut out = Vec::new();
    for id in 0..frames {
        if id == 4 || id == 9 || id == 10 {
            continue;
        }
        let usec = 2366 + id as u64 * 33_333;
        let t = usec as f64 * 1e-6;
        let present: Vec<u64> = match id {
            13 => vec![],
            i if i >= 6 => vec![COLLEAGUE, OPERATOR],
            _ => vec![OPERATOR],
        };
        let bodies: Vec<String> = present
            .iter()
            .map(|&b| {
                let pos: Vec<String> = (0..AZURE_JOINT_COUNT)
                    .map(|j| {
                        let [x, y, z] = joint_mm(b, t, j);
                        format!("[{x:.6},{y:.6},{z:.6}]")
                    })
                    .collect();
                let ori = vec!["[0.71,-0.02,0.70,0.01]"; AZURE_JOINT_COUNT].join(",");
                let conf = if levels {
                    // The operator's left hand (8) is occluded: LOW.
                    let l: Vec<&str> =
                        (0..AZURE_JOINT_COUNT).map(|j| if b == OPERATOR && j == 8 { "1" } else { "2" }).collect();
                    format!(",\"joint_confidence\":[{}]", l.join(","))
                } else {
                    String::new()
                };
                format!(
                    "{{\"body_id\":{b},\"joint_positions\":[{}],\"joint_orientations\":[{ori}]{conf}}}",
                    pos.join(",")
                )
            })
            .collect();
        out.push(format!(
            "  {{\"bodies\":[{}],\"frame_id\":{id},\"num_bodies\":{},\"timestamp_usec\":{usec}}}",
            bodies.join(","),
            present.len()
        ));
    }
    format!(
        "{{\n\"bone_list\":[[\"SPINE_CHEST\",\"SPINE_NAVEL\"]],\n\"frames\":[\n{}\n],\n\"joint_names\":[\"PELVIS\"],\n\"k4abt_sdk_version\":\"1.1.2\",\n\"source_file\":\"cell.mkv\",\n\"start_offset_usec\":0\n}}\n",
        out.join(",\n")
    )
}

#[test]
fn two_bodies_with_dropped_frames_are_read_by_id_in_metres() {
    let r = read_azure_json(&azure_text(16, true), "cell.json").unwrap();
    assert_eq!(r.frames, 13, "16 ids, 3 dropped");
    assert_eq!(r.body_ids(), vec![OPERATOR, COLLEAGUE]);
    let operator = r.track(OPERATOR);
    assert_eq!(operator.len(), 12, "every frame in the file but the empty one");
    assert_eq!(r.track(COLLEAGUE).len(), 7, "ids 6–8, 11, 12, 14, 15");
    // Timestamps in microseconds; the dropped frames are a gap in time.
    let gaps: Vec<f64> = operator.windows(2).map(|w| w[1].skeleton.time_s - w[0].skeleton.time_s).collect();
    assert!((gaps[0] - 0.033_333).abs() < 1e-9, "{gaps:?}");
    assert!(gaps.iter().any(|g| (g - 2.0 * 0.033_333).abs() < 1e-9), "frame 4 dropped: {gaps:?}");
    assert!(gaps.iter().any(|g| (g - 3.0 * 0.033_333).abs() < 1e-9), "frames 9–10 dropped: {gaps:?}");
    for b in &r.bodies {
        let t = b.skeleton.time_s;
        let mm = |j: usize| {
            let [x, y, z] = joint_mm(b.body_id, t, j);
            Point3::new(x, y, z) * 1e-3
        };
        // PELVIS → SpineBase, HAND_LEFT (8) → HandLeft, HEAD (26) → Head.
        assert!((b.skeleton.joint(JointId::SpineBase) - mm(0)).norm() < 1e-9);
        assert!((b.skeleton.joint(JointId::HandLeft) - mm(8)).norm() < 1e-9);
        assert!((b.skeleton.joint(JointId::Head) - mm(26)).norm() < 1e-9);
        // SpineShoulder: the midpoint of the clavicles (4 and 11).
        let mid = nalgebra::center(&mm(4), &mm(11));
        assert!((b.skeleton.joint(JointId::SpineShoulder) - mid).norm() < 1e-9);
        let hand = b.skeleton.state(JointId::HandLeft);
        let want = if b.body_id == OPERATOR { TrackingState::Inferred } else { TrackingState::Tracked };
        assert_eq!(hand, want);
    }
    // Without confidence levels (the offline processor itself) every joint is tracked.
    let plain = read_azure_json(&azure_text(8, false), "plain.json").unwrap();
    assert!(plain.bodies.iter().all(|b| b.skeleton.states.iter().all(|s| *s == TrackingState::Tracked)));
}

/// The error for `text` must name `path`.
fn refused(text: &str, path: &str, needle: &str) {
    let e = read_azure_json(text, "bad.json").unwrap_err().to_string();
    assert!(e.starts_with(&format!("bad.json: {path}: ")), "{e}");
    assert!(e.contains(needle), "{e}");
}

#[test]
fn malformed_files_are_refused_with_the_json_path_named() {
    let good = azure_text(8, true);
    assert!(read_azure_json(&good, "good.json").is_ok());
    // A cut-off file: the line and column of the syntax error.
    let cut = &good[..good.len() / 2];
    let e = read_azure_json(cut, "bad.json").unwrap_err().to_string();
    assert!(e.starts_with("bad.json: line ") && e.contains("column"), "{e}");
    refused("[1, 2]", "$", "not an object");
    refused("{\"frames\": 3}", "frames", "not an array");
    refused("{}", "$", "missing `frames`");
    // The third frame in the file is id 2; its second joint's y is not a number.
    let frame2 = good.lines().nth(5).unwrap().to_string();
    let y = format!("{:.6}", joint_mm(1, (2366 + 2 * 33_333) as f64 * 1e-6, 1)[1]);
    let broken = good.replace(&frame2, &frame2.replacen(&y, "\"n/a\"", 1));
    refused(&broken, "frames[2].bodies[0].joint_positions[1][1]", "not a finite number");
    // Finite but 1e197 m away: refused with the position contract.
    let far = good.replace(&frame2, &frame2.replacen(&y, "1e200", 1));
    refused(
        &far,
        "frames[2].bodies[0].joint_positions[1][1]",
        "= 1e197: expected a finite number in [-10000, 10000] m",
    );
    let nan = good.replace(&frame2, &frame2.replacen(&y, "NaN", 1));
    assert!(read_azure_json(&nan, "bad.json").unwrap_err().to_string().contains("line 6"));
    // 31 joints.
    let short = good.replace(&frame2, &frame2.replacen(&format!("[{},", joint_mm_text(2)), "[", 1));
    refused(&short, "frames[2].bodies[0].joint_positions", "31 items, 32 expected");
    // A joint of two coordinates.
    let two = good.replace(&frame2, &frame2.replacen(&format!(",{y}"), "", 1));
    refused(&two, "frames[2].bodies[0].joint_positions[1]", "2 items, 3 expected");
    // Wrong counts, ids and times.
    let n = good.replace(&frame2, &frame2.replace("\"num_bodies\":1", "\"num_bodies\":2"));
    refused(&n, "frames[2].num_bodies", "2, but `bodies` holds 1");
    let back = good.replace(&frame2, &frame2.replace("\"timestamp_usec\":69032", "\"timestamp_usec\":100"));
    refused(&back, "frames[2].timestamp_usec", "before the previous frame");
    let same = good.replace(&frame2, &frame2.replace("\"frame_id\":2", "\"frame_id\":1"));
    refused(&same, "frames[2].frame_id", "does not follow");
    let no_time = good.replace(&frame2, &frame2.replace(",\"timestamp_usec\":69032", ""));
    refused(&no_time, "frames[2]", "missing `timestamp_usec`");
    let id = good.replace(&frame2, &frame2.replace("\"body_id\":1", "\"body_id\":-1"));
    refused(&id, "frames[2].bodies[0].body_id", "not a non-negative integer");
    let level = good.replace(&frame2, &frame2.replacen("\"joint_confidence\":[2", "\"joint_confidence\":[7", 1));
    refused(&level, "frames[2].bodies[0].joint_confidence[0]", "not a level 0–3");
    // The same body twice in one frame (id 6, the fifth in the file, holds both people).
    let frame6 = good.lines().nth(8).unwrap().to_string();
    assert!(frame6.contains("\"frame_id\":6"), "{frame6}");
    let twice = good.replace(&frame6, &frame6.replacen("\"body_id\":2", "\"body_id\":1", 1));
    refused(&twice, "frames[5].bodies[1].body_id", "body 1 twice");
}

/// The text of operator joint 0 at frame id `id`.
fn joint_mm_text(id: u64) -> String {
    let [x, y, z] = joint_mm(1, (2366 + id * 33_333) as f64 * 1e-6, 0);
    format!("[{x:.6},{y:.6},{z:.6}]")
}
