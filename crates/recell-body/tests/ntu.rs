//! The NTU RGB+D reader on generated recordings: two people interleaved
//! under one frame, frames without anyone, the nominal 30 Hz clock, and
//! malformed files refused with the line named.

use recell_body::{BodyError, NTU_FRAME_RATE_HZ, read_ntu};
use recell_core::skeleton::{JOINT_COUNT, JointId, TrackingState};

const OPERATOR: u64 = 72_057_594_037_931_101;
const COLLEAGUE: u64 = 72_057_594_037_931_345;

/// A joint's position for `body` at `frame`: each person sways along x.
fn joint(body: usize, frame: usize, j: usize) -> [f64; 3] {
    let sway = 0.05 * (0.2 * frame as f64).sin();
    [body as f64 * 0.9 - 0.4 + sway + 0.01 * j as f64, 0.8 - 0.06 * j as f64, 2.6 + 0.4 * body as f64]
}

/// An NTU file: `frames` frames; the operator in every frame, the
/// colleague from frame 3 on, nobody in frame 5; the operator's left hand
/// inferred in even frames.
fn ntu_text(frames: usize) -> String {
    let mut s = format!("{frames}\n");
    for f in 0..frames {
        let present: Vec<(usize, u64)> = match f {
            5 => vec![],
            f if f >= 3 => vec![(0, OPERATOR), (1, COLLEAGUE)],
            _ => vec![(0, OPERATOR)],
        };
        s += &format!("{}\n", present.len());
        for (body, id) in present {
            s += &format!("{id} 0 1 1 1 1 0 0.0127 -0.0391 2\n25\n");
            for j in 0..JOINT_COUNT {
                let [x, y, z] = joint(body, f, j);
                let state = if body == 0 && j == JointId::HandLeft.index() && f % 2 == 0 { 1 } else { 2 };
                s += &format!("{x:.7} {y:.7} {z:.7} 260.1 190.2 1003.4 580.6 0.12 -0.03 0.98 0.01 {state}\n");
            }
        }
    }
    s
}

#[test]
fn two_people_interleaved_are_tracked_by_id() {
    let r = read_ntu(&ntu_text(12), "S001C001P001R001A001.skeleton", NTU_FRAME_RATE_HZ).unwrap();
    assert_eq!(r.frames, 12);
    assert_eq!(r.body_ids(), vec![OPERATOR, COLLEAGUE]);
    let operator = r.track(OPERATOR);
    let colleague = r.track(COLLEAGUE);
    assert_eq!(operator.len(), 11, "every frame but the empty one");
    assert_eq!(colleague.len(), 8, "frames 3, 4 and 6–11");
    // Time from the frame index at the nominal 30 Hz: frame 5 is missing.
    let times: Vec<f64> = operator.iter().map(|b| b.skeleton.time_s).collect();
    assert!((times[5] - 6.0 / 30.0).abs() < 1e-12, "{times:?}");
    for b in &r.bodies {
        let body = usize::from(b.body_id == COLLEAGUE);
        for j in 0..JOINT_COUNT {
            let want = joint(body, b.frame_index, j);
            let got = b.skeleton.joints[j];
            assert!((got.x - want[0]).abs() < 1e-7 && (got.z - want[2]).abs() < 1e-7);
        }
        let hand = b.skeleton.state(JointId::HandLeft);
        let inferred = body == 0 && b.frame_index % 2 == 0;
        assert_eq!(hand, if inferred { TrackingState::Inferred } else { TrackingState::Tracked });
    }
    // Another rate for a recording made at another one.
    let slow = read_ntu(&ntu_text(4), "x", 15.0).unwrap();
    assert!((slow.bodies[2].skeleton.time_s - 2.0 / 15.0).abs() < 1e-12);
    assert_eq!(read_ntu(&ntu_text(4), "x", 0.0), Err(BodyError::BadRate(0.0)));
}

/// The error for `text`, which must name `line`.
fn error_line(text: &str, line: usize, needle: &str) {
    let e = read_ntu(text, "bad.skeleton", NTU_FRAME_RATE_HZ).unwrap_err();
    let message = e.to_string();
    assert!(message.starts_with(&format!("bad.skeleton: line {line}:")), "{message}");
    assert!(message.contains(needle), "{message}");
}

#[test]
fn malformed_files_are_refused_with_the_line_named() {
    let good = ntu_text(3);
    let lines: Vec<&str> = good.lines().collect();
    let with = |k: usize, replacement: &str| {
        let mut l = lines.clone();
        l[k] = replacement;
        l.join("\n") + "\n"
    };
    // Line 1 frames, 2 bodies, 3 body header, 4 joint count, 5.. joints.
    error_line(&with(0, "three"), 1, "frame count");
    error_line(&with(2, "72057594037931101 0 1 1 1 1 0 0.01"), 3, "8 values, 10 expected");
    error_line(&with(2, "-5 0 1 1 1 1 0 0.0 0.0 2"), 3, "body id");
    error_line(&with(3, "32"), 4, "32 joints");
    error_line(&with(7, "0.1 0.2 0.3 1 1 1 1 1 0 0 0"), 8, "joint 3: 11 values, 12 expected");
    error_line(&with(7, "0.1 0.2 nan 1 1 1 1 1 0 0 0 2"), 8, "value 3 `nan`");
    error_line(&with(7, "0.1 0.2 0.3 1 1 1 1 1 0 0 0 3"), 8, "tracking state 3");
    // Finite but far outside any room: the position contract, with its range.
    error_line(
        &with(7, "0.1 -1e300 0.3 1 1 1 1 1 0 0 0 2"),
        8,
        "joint 3 y = -1e300: expected a finite number in [-10000, 10000] m",
    );
    // Cut off in the middle of a body, and content after the last frame.
    let cut: String = lines[..20].join("\n");
    error_line(&cut, 21, "the file ends where joint 16 was expected");
    error_line(&(good.clone() + "1\n"), lines.len() + 1, "after the last of 3 frames");
}
