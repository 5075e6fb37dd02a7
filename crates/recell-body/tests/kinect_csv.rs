//! Kinect V2 CSV exports through a column-mapping file: two people
//! interleaved under shared timestamps (ms) with dropped frames, a file
//! without timestamps at the nominal 30 Hz, and malformed files and
//! mappings refused with the line and column named.

use recell_body::BodyError;
use recell_body::kinect_csv::{CsvMapping, read_csv};
use recell_core::skeleton::{JOINT_COUNT, JointId, TrackingState};

const MAPPING: &str = r#"
time = "Time"
time_scale_s = 0.001
body = "BodyId"
x = "{joint}_X"
y = "{joint}_Y"
z = "{joint}_Z"
state = "{joint}_State"
[names]
SpineBase = "SPINE_BASE"
"#;

fn joint_name(j: JointId) -> &'static str {
    if j == JointId::SpineBase { "SPINE_BASE" } else { j.name() }
}

/// Rows `(time_ms, body, dx)`; the right forearm's state is `Inferred` for
/// body 2, and body 1's left foot is missing (empty cells) at 100 ms.
fn csv_text(rows: &[(Option<u64>, u64, f64)], with_time: bool, with_state: bool) -> String {
    let mut header: Vec<String> = Vec::new();
    if with_time {
        header.push("Time".into());
    }
    header.push("BodyId".into());
    for j in JointId::ALL {
        for axis in ["X", "Y", "Z"] {
            header.push(format!("{}_{axis}", joint_name(j)));
        }
        if with_state {
            header.push(format!("{}_State", joint_name(j)));
        }
    }
    let mut s = header.join(",") + "\n";
    for &(t, body, dx) in rows {
        let mut row: Vec<String> = Vec::new();
        if let Some(t) = t {
            row.push(t.to_string());
        }
        row.push(body.to_string());
        for j in JointId::ALL {
            let missing = body == 1 && t == Some(100) && j == JointId::FootLeft;
            for v in [dx + 0.01 * j.index() as f64, 1.0 - 0.05 * j.index() as f64, 2.5] {
                row.push(if missing { String::new() } else { format!("{v:.4}") });
            }
            if with_state {
                let inferred = body == 2 && j == JointId::WristRight;
                row.push(
                    if missing {
                        "NotTracked"
                    } else if inferred {
                        "Inferred"
                    } else {
                        "Tracked"
                    }
                    .into(),
                );
            }
        }
        s += &(row.join(",") + "\n");
    }
    s
}

#[test]
fn two_people_under_shared_timestamps_with_dropped_frames() {
    let mapping = CsvMapping::parse(MAPPING, "kinect.toml").unwrap();
    // 33, 61 (28 ms), then 129 (68 ms: a frame dropped), 100 ms before it.
    let rows = [
        (Some(33), 1, 0.0),
        (Some(33), 2, 1.0),
        (Some(61), 2, 1.01),
        (Some(61), 1, 0.01),
        (Some(100), 1, 0.02),
        (Some(168), 1, 0.03),
        (Some(168), 2, 1.03),
    ];
    let r = read_csv(&csv_text(&rows, true, true), "take1.csv", &mapping).unwrap();
    assert_eq!(r.frames, 4);
    assert_eq!(r.body_ids(), vec![1, 2]);
    let one = r.track(1);
    let two = r.track(2);
    assert_eq!((one.len(), two.len()), (4, 3));
    let times: Vec<f64> = one.iter().map(|b| b.skeleton.time_s).collect();
    assert_eq!(times, vec![0.033, 0.061, 0.1, 0.168]);
    assert_eq!(two[1].frame_index, 1);
    assert!((two[2].skeleton.joint(JointId::SpineBase).x - 1.03).abs() < 1e-12);
    assert_eq!(two[0].skeleton.state(JointId::WristRight), TrackingState::Inferred);
    assert_eq!(one[2].skeleton.state(JointId::FootLeft), TrackingState::NotTracked);
    assert_eq!(one[2].skeleton.state(JointId::FootRight), TrackingState::Tracked);
    assert!(one.iter().all(|b| b.skeleton.states.len() == JOINT_COUNT));
}

#[test]
fn without_timestamps_frames_are_at_the_nominal_rate() {
    let mapping = CsvMapping::parse(
        "body = \"BodyId\"\nx = \"{joint}_X\"\ny = \"{joint}_Y\"\nz = \"{joint}_Z\"\n[names]\nSpineBase = \"SPINE_BASE\"\n",
        "nominal.toml",
    )
    .unwrap();
    // Frame 0: bodies 1, 2; frame 1: 2, 1; frame 2: 1 (2 lost).
    let rows = [(None, 1, 0.0), (None, 2, 1.0), (None, 2, 1.0), (None, 1, 0.0), (None, 1, 0.0)];
    let r = read_csv(&csv_text(&rows, false, false), "no_time.csv", &mapping).unwrap();
    assert_eq!(r.frames, 3);
    let frames: Vec<(u64, usize, f64)> =
        r.bodies.iter().map(|b| (b.body_id, b.frame_index, b.skeleton.time_s)).collect();
    assert_eq!(frames, vec![(1, 0, 0.0), (2, 0, 0.0), (2, 1, 1.0 / 30.0), (1, 1, 1.0 / 30.0), (1, 2, 2.0 / 30.0)]);
}

#[test]
fn malformed_files_and_mappings_are_refused_with_line_and_column() {
    let mapping = CsvMapping::parse(MAPPING, "kinect.toml").unwrap();
    let text = csv_text(&[(Some(33), 1, 0.0), (Some(61), 1, 0.01), (Some(90), 1, 0.02)], true, true);
    let expect = |text: &str, needle: &str| {
        let e = read_csv(text, "take.csv", &mapping).unwrap_err().to_string();
        assert!(e.starts_with("take.csv: line ") && e.contains(needle), "{e}");
    };
    expect(&text.replacen("HandTipLeft_Y", "HandTipLeft_W", 1), "line 1: no column `HandTipLeft_Y`");
    expect(&text.replacen("\n61,", "\n20,", 1), "line 3: column `Time`: time goes back");
    let lines: Vec<&str> = text.lines().collect();
    let broken = lines[3].replacen(",2.5000,", ",far,", 1);
    expect(&format!("{}\n{}\n{}\n{broken}\n", lines[0], lines[1], lines[2]), "line 4: column `SPINE_BASE_Z`: `far`");
    let dup = format!("{}\n{}\n{}\n", lines[0], lines[1], lines[1]);
    expect(&dup, "line 3: body 1 appears twice");
    let bad_state = text.replacen("Tracked", "Maybe", 1);
    expect(&bad_state, "line 2: column `SPINE_BASE_State`: `Maybe`");
    for (mapping, needle) in [
        ("x = \"X\"\ny = \"{joint}_Y\"\nz = \"{joint}_Z\"\n", "`x` = \"X\" has no {joint}"),
        ("x = \"{joint}_X\"\ny = \"{joint}_Y\"\n", "missing field `z`"),
        ("x = \"{joint}_X\"\ny = \"{joint}_Y\"\nz = \"{joint}_Z\"\nrate_hz = 0\n", "`rate_hz` = 0"),
        ("x = \"{joint}_X\"\ny = \"{joint}_Y\"\nz = \"{joint}_Z\"\n[names]\nPelvis = \"P\"\n", "`Pelvis` is not"),
    ] {
        let e = CsvMapping::parse(mapping, "m.toml").unwrap_err();
        assert!(matches!(e, BodyError::BadMapping { .. }) && e.to_string().contains(needle), "{e}");
    }
}

#[test]
fn scales_and_values_that_overflow_are_refused_not_read_as_inf() {
    // Regression (found with the recell-fuzz `kinect-csv` oracle): a position
    // of 1e300 scaled by 1e10 was read as an infinite joint, and a time of
    // 1e300 ms by 1e10 as an infinite time, with no error.
    let base = "x = \"{joint}_X\"\ny = \"{joint}_Y\"\nz = \"{joint}_Z\"\ntime = \"Time\"\nbody = \"BodyId\"\nstate = \"{joint}_State\"\n[names]\nSpineBase = \"SPINE_BASE\"\n";
    for (extra, needle) in [
        ("position_scale_m = 1e10\n", "`position_scale_m` = 10000000000: expected a finite number in (0, 1000000]"),
        ("time_scale_s = 1e-320\n", ""),
        ("rate_hz = 1e308\n", "`rate_hz` = 1e308: expected a finite number in (0, 100000] Hz"),
    ] {
        let r = CsvMapping::parse(&format!("{extra}{base}"), "m.toml");
        if needle.is_empty() {
            assert!(r.is_ok());
        } else {
            let e = r.unwrap_err().to_string();
            assert!(e.starts_with("m.toml") && e.contains(needle), "{e}");
        }
    }
    let mapping = CsvMapping::parse(&format!("position_scale_m = 1000\ntime_scale_s = 1e6\n{base}"), "m.toml").unwrap();
    let text = csv_text(&[(Some(33), 1, 0.0), (Some(61), 1, 0.01)], true, true);
    let lines: Vec<&str> = text.lines().collect();
    let far = lines[2].replacen(",2.5000,", ",1e300,", 1);
    let e = read_csv(&format!("{}\n{}\n{far}\n", lines[0], lines[1]), "take.csv", &mapping).unwrap_err().to_string();
    assert!(
        e.contains(
            "line 3: column `SPINE_BASE_Z` (scaled to metres) = 1e303: expected a finite number in [-10000, 10000] m"
        ),
        "{e}"
    );
    let late = lines[2].replacen("61,", "1e305,", 1);
    let e = read_csv(&format!("{}\n{}\n{late}\n", lines[0], lines[1]), "take.csv", &mapping).unwrap_err().to_string();
    assert!(e.contains("line 3: column `Time`: the time overflows: inf s"), "{e}");
}
