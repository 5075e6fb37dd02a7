//! One test per artefact of real OpenFace files, on generated files that
//! carry it: column sets, several faces, constant garbage on lost faces, a
//! stale low-confidence tail, 3-decimal angles, blinks (from AU45 and from
//! the gaze), and a live stream at an irregular rate ending in a cut-off
//! line.

use std::io::Write;
use std::thread;
use std::time::{Duration, Instant};

use recell_gaze::controller::Mode;
use recell_gaze::eval::{RunConfig, TargetMapping, Trace, run_replay_with_mapping};
use recell_gaze::synth::{Artefacts, NoiseModel, SynthConfig, SynthSummary, write_session};
use recell_gaze::{
    BlinkConfig, BlinkGate, BlinkSource, FaceChoice, GazeSample, ReadResult, ReaderConfig, SetupGeometry, TailReader,
    read_all,
};

fn chain() -> recell_kin::Chain {
    recell_kin::ur5().with_tool(recell_kin::catalog::rg2_tool())
}

fn generate(config: &SynthConfig) -> (String, SynthSummary) {
    let mut out = Vec::new();
    let (_, summary) = write_session(config, &mut out).unwrap();
    (String::from_utf8(out).unwrap(), summary)
}

fn read(text: &str, config: &ReaderConfig) -> ReadResult {
    read_all(text.as_bytes(), "generated", config).unwrap()
}

fn replay(samples: &[GazeSample], run: RunConfig, mapping: TargetMapping) -> Trace {
    run_replay_with_mapping(chain(), samples, run, mapping, None).unwrap()
}

fn angle_mapping() -> TargetMapping {
    TargetMapping::Angle(SetupGeometry::default().angle_mapping([-0.575, 0.0]))
}

#[test]
fn every_column_set_reads_the_same_gaze() {
    let full = SynthConfig { seed: 11, ..SynthConfig::default() };
    let (text, _) = generate(&full);
    let reference = read(&text, &ReaderConfig::default());
    for pose in [false, true] {
        for aus in [false, true] {
            for eye_landmarks in [false, true] {
                let artefacts = Artefacts { pose, aus, eye_landmarks, ..Artefacts::default() };
                // Releases up to 2.0.x put a space before every name but the first.
                let config = SynthConfig { artefacts, spaced_header: pose, ..full };
                let (text, _) = generate(&config);
                if pose {
                    assert!(text.contains(", gaze_angle_x, "), "leading spaces in the header");
                }
                let r = read(&text, &ReaderConfig::default());
                assert_eq!(r.columns.pose, pose);
                assert_eq!(r.columns.au45_intensity && r.columns.au45_presence, aus);
                assert_eq!(r.columns.eye_landmarks_3d, eye_landmarks);
                assert_eq!(r.samples.len(), reference.samples.len());
                for (a, b) in r.samples.iter().zip(&reference.samples) {
                    assert_eq!(
                        (a.frame, a.gaze_angle_rad, a.gaze_0_in_camera),
                        (b.frame, b.gaze_angle_rad, b.gaze_0_in_camera)
                    );
                    assert_eq!(a.head.is_some(), pose);
                    assert_eq!(a.eye_centres_in_camera_m.is_some(), eye_landmarks);
                    assert_eq!(a.au45_intensity.is_some(), aus);
                }
            }
        }
    }
}

#[test]
fn the_angle_mapping_works_without_pose_columns() {
    let artefacts = Artefacts { pose: false, ..Artefacts::default() };
    let (text, _) = generate(&SynthConfig { seed: 3, artefacts, ..SynthConfig::default() });
    let r = read(&text, &ReaderConfig::default());
    assert!(!r.columns.pose && r.samples.iter().all(|s| s.head.is_none()));
    let run = RunConfig { filter: "mean:5".parse().unwrap(), ..RunConfig::default() };
    let trace = replay(&r.samples, run, angle_mapping());
    let tracking = trace.ticks.iter().filter(|t| t.mode == Mode::Holding).count();
    assert!(tracking > 1000, "the arm follows and holds: {tracking} ticks holding");
    // The ray mapping has no origin without the head: every sample is away
    // and the arm never leaves home.
    let ray = replay(&r.samples, run, TargetMapping::Ray(run.mapping));
    assert!(ray.samples.is_empty());
    assert!(ray.ticks.iter().all(|t| matches!(t.mode, Mode::Waiting | Mode::Homing | Mode::Stopped)));
}

#[test]
fn several_faces_follow_one_face_by_the_documented_rule() {
    let artefacts = Artefacts { second_face: true, ..Artefacts::default() };
    let (text, _) = generate(&SynthConfig { seed: 4, artefacts, ..SynthConfig::default() });
    let single = read(&generate(&SynthConfig { seed: 4, ..SynthConfig::default() }).0, &ReaderConfig::default());
    let first = read(&text, &ReaderConfig::default());
    assert_eq!(first.followed_face, Some(0));
    assert_eq!(first.samples, single.samples, "the operator's rows, the colleague's skipped");
    assert!(first.skipped.other_face > 500, "{:?}", first.skipped);
    let other = read(&text, &ReaderConfig { face: FaceChoice::Id(1), ..ReaderConfig::default() });
    assert!(other.samples.iter().all(|s| s.face_id == 1 && s.gaze_angle_rad.x == 0.45));
    // The first face to pass the gates is kept, whatever its id.
    let header = "frame, face_id, timestamp, confidence, success, gaze_0_x, gaze_0_y, gaze_0_z, gaze_1_x, gaze_1_y, \
                  gaze_1_z, gaze_angle_x, gaze_angle_y";
    let row = |frame: u32, face: u32, confidence: f64| {
        format!(
            "{frame}, {face}, {:.3}, {confidence:.2}, 1, 0, 0, -1, 0, 0, -1, 0.0{face}0, 0.100",
            frame as f64 / 30.0
        )
    };
    let text = format!(
        "{header}\n{}\n{}\n{}\n{}\n{}\n{}\n",
        row(1, 0, 0.20),
        row(1, 1, 0.95),
        row(2, 0, 0.96),
        row(2, 1, 0.95),
        row(3, 0, 0.96),
        row(3, 1, 0.95)
    );
    let r = read(&text, &ReaderConfig::default());
    assert_eq!(r.followed_face, Some(1));
    assert_eq!(r.samples.len(), 3);
    assert_eq!((r.skipped.low_confidence, r.skipped.other_face), (1, 2));
}

#[test]
fn constant_garbage_on_lost_faces_never_reaches_the_arm() {
    let artefacts = Artefacts { garbage_start_s: 10.0, ..Artefacts::default() };
    let config = SynthConfig { seed: 5, away_s: 11.0, artefacts, ..SynthConfig::default() };
    let (text, _) = generate(&config);
    let garbage = text.lines().skip(1).filter(|l| l.contains(",28614018.0,")).count();
    assert!(garbage > 190, "10 s at 20–30 Hz: {garbage} garbage rows");
    let r = read(&text, &ReaderConfig::default());
    assert!(r.skipped.failed_tracking as usize >= garbage);
    assert!(r.samples.iter().all(|s| s.timestamp_s >= 10.0));
    assert!(r.samples.iter().all(|s| s.head.unwrap().position_in_camera_m.z < 5.0));
    // Even with the confidence gate off, success = 0 keeps them out.
    let open = read(&text, &ReaderConfig { min_confidence: 0.0, ..ReaderConfig::default() });
    assert!(open.samples.iter().all(|s| s.timestamp_s >= 10.0));
}

#[test]
fn a_stale_low_confidence_tail_stops_the_arm() {
    let artefacts = Artefacts { stale_tail_s: 4.0, ..Artefacts::default() };
    let config = SynthConfig { seed: 6, artefacts, ..SynthConfig::default() };
    let (text, _) = generate(&config);
    let last_t: f64 = text.lines().last().unwrap().split(',').nth(2).unwrap().parse().unwrap();
    let r = read(&text, &ReaderConfig::default());
    let last_used = r.samples.last().unwrap().timestamp_s;
    assert!(last_used < last_t - 3.9, "{last_used} vs {last_t}");
    assert!(r.skipped.low_confidence > 80, "{:?}", r.skipped);
    // Replayed with the rows' own clock running on: once no confident row
    // came for stale_after, the arm stops and stays stopped.
    let run = RunConfig { tail_s: 4.0, ..RunConfig::default() };
    let trace = replay(&r.samples, run, TargetMapping::Ray(run.mapping));
    let after = trace.ticks.iter().filter(|t| t.t > last_used + run.stale_after_s + 0.01);
    assert!(after.clone().count() > 300);
    assert!(after.clone().all(|t| t.mode == Mode::Stopped), "stale data stops the arm");
    // With the gate opened the stale rows would have kept it going.
    let open = read(&text, &ReaderConfig { min_confidence: 0.0, ..ReaderConfig::default() });
    assert!(open.samples.last().unwrap().timestamp_s > last_t - 0.1);
}

#[test]
fn three_decimal_angles_are_read_exactly_and_are_not_blinks() {
    // No AU columns: the blink gate works from the gaze itself.
    let artefacts = Artefacts { aus: false, ..Artefacts::default() };
    let noise = NoiseModel { blink_rate_per_min: 0.0, ..NoiseModel::default() };
    let (text, _) = generate(&SynthConfig { seed: 7, artefacts, noise, ..SynthConfig::default() });
    let r = read(&text, &ReaderConfig::default());
    for s in &r.samples {
        for v in [s.gaze_angle_rad.x, s.gaze_angle_rad.y] {
            assert!((v * 1000.0 - (v * 1000.0).round()).abs() < 1e-6, "{v} is on the 0.001 rad grid");
        }
    }
    // Steps of 0.001 rad (0.057°) are far under the 2° a blink needs.
    let mut gate = BlinkGate::new(BlinkConfig::default());
    let mut passed = 0;
    for s in &r.samples {
        gate.push(s, |_| passed += 1);
    }
    let c = gate.counts();
    assert!(c.blinks <= 2, "outliers only, no blinks in this session: {c:?}");
    assert!(passed + gate.held() + c.samples_dropped as usize == r.samples.len());
}

/// Ticks at which the point given to the controller lies more than 0.25 m
/// nearer the operator (−x, where a blink pulls it: its full 5° is
/// 0.30–0.43 m on the bench) than in the blink-free run. A blink's edges
/// under the 2° threshold still pass (up to about 0.2 m).
fn blink_leaks(a: &Trace, b: &Trace) -> usize {
    a.ticks
        .iter()
        .zip(&b.ticks)
        .filter(|(x, y)| match (x.target_xy, y.target_xy) {
            (Some(p), Some(q)) => q[0] - p[0] > 0.25,
            _ => false,
        })
        .count()
}

/// The same session with and without the blink artefact (the random draws
/// are the same), replayed unfiltered with `source`: the ticks at which a
/// blink moved the arm's goal, the blinks found and the blinks made.
fn blink_effect(base: SynthConfig, source: BlinkSource) -> (usize, u64, u64) {
    let quiet = SynthConfig { noise: NoiseModel { blink_drop_deg: 0.0, ..base.noise }, ..base };
    let (with_text, summary) = generate(&base);
    let (without_text, _) = generate(&quiet);
    let run = RunConfig {
        filter: "none".parse().unwrap(),
        blinks: BlinkConfig { source, ..BlinkConfig::default() },
        ..RunConfig::default()
    };
    let blinking = replay(&read(&with_text, &ReaderConfig::default()).samples, run, TargetMapping::Ray(run.mapping));
    let reference =
        replay(&read(&without_text, &ReaderConfig::default()).samples, run, TargetMapping::Ray(run.mapping));
    (blink_leaks(&blinking, &reference), blinking.blinks.blinks, summary.blinks)
}

#[test]
fn blinks_marked_by_au45_never_move_the_arm() {
    let base = SynthConfig {
        seed: 8,
        noise: NoiseModel { blink_rate_per_min: 21.0, ..NoiseModel::default() },
        ..SynthConfig::default()
    };
    let (mut seen, mut clean) = (0, 0);
    for seed in 8..14 {
        let base = SynthConfig { seed, ..base };
        let (leaks, found, truth) = blink_effect(base, BlinkSource::Auto);
        let (raw_leaks, _, _) = blink_effect(base, BlinkSource::Off);
        let (au_only, _, _) = blink_effect(base, BlinkSource::ActionUnit);
        eprintln!("seed {seed}: leaks {leaks}, AU45 only {au_only}, none {raw_leaks}; found {found} of {truth}");
        assert!(raw_leaks > 2 * truth as usize, "unfiltered, blinks move the goal: {raw_leaks} ticks");
        assert!(au_only < raw_leaks / 2, "AU45 alone: {au_only} ticks (none: {raw_leaks})");
        // A blink during a downward saccade ends elsewhere than it started
        // and passes as a move (seed 13: one such blink).
        assert!(leaks <= raw_leaks / 2 && leaks <= 60, "seed {seed}: {leaks} ticks (none: {raw_leaks})");
        clean += usize::from(leaks == 0);
        assert!(found >= truth * 8 / 10, "found {found} of {truth}");
        seen += truth;
    }
    assert!(seen > 60, "{seen} blinks");
    assert!(clean >= 5, "{clean} of 6 sessions without a blink that moves the goal");
}

#[test]
fn blinks_without_au45_are_found_in_the_gaze() {
    for (config, what) in [(SynthConfig::default(), "20–30 Hz"), (SynthConfig::dissertation_loop(), "2–3 Hz")] {
        let base = SynthConfig {
            seed: 9,
            artefacts: Artefacts { aus: false, ..Artefacts::default() },
            noise: NoiseModel { blink_rate_per_min: 21.0, ..NoiseModel::default() },
            ..config
        };
        let (leaks, found, truth) = blink_effect(base, BlinkSource::Auto);
        let (raw_leaks, _, _) = blink_effect(base, BlinkSource::Off);
        eprintln!("{what}: leaks {leaks}, none {raw_leaks}; found {found} of {truth}");
        assert!(raw_leaks > 50, "{what}: unfiltered, blinks move the goal: {raw_leaks} ticks");
        assert!(leaks * 8 <= raw_leaks, "{what}: {leaks} ticks with a blink in the goal (none: {raw_leaks})");
        // At 2–3 Hz a 0.2 s blink falls on a sample about half the time.
        let seen = if what == "2–3 Hz" { truth / 4 } else { truth * 3 / 4 };
        assert!(found >= seen, "{what}: found {found} of {truth}");
    }
}

#[test]
fn a_live_stream_at_an_irregular_rate_ending_mid_line() {
    // The -device 0 stream: 4–40 fps, a quarter of the rows lost (zeros).
    let noise = NoiseModel { failure_fraction: 0.25, ..NoiseModel::default() };
    let config = SynthConfig { seed: 10, rate_hz: [3.8, 40.0], noise, ..SynthConfig::default() };
    let (text, _) = generate(&config);
    let mut lines: Vec<String> = text.lines().take(260).map(|l| format!("{l}\n")).collect();
    // The writer is stopped in the middle of the last line.
    let cut = lines.pop().unwrap();
    let cut = cut[..cut.len() / 2].to_string();
    let complete: String = lines.concat();
    let expected = read(&complete, &ReaderConfig::default());
    assert!(expected.skipped.failed_tracking > 40, "{:?}", expected.skipped);

    let dir = std::env::temp_dir().join(format!("recell-gaze-live-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("webcam.csv");
    let _ = std::fs::remove_file(&path);
    let writer_path = path.clone();
    let to_write = lines.clone();
    let writer = thread::spawn(move || {
        let mut f = std::fs::File::create(&writer_path).unwrap();
        let mut last_t = 0.0;
        for line in &to_write {
            // Sleep a tenth of the frame interval the row's timestamp gives.
            let t: f64 = line.split(',').nth(2).and_then(|v| v.trim().parse().ok()).unwrap_or(last_t);
            thread::sleep(Duration::from_secs_f64(((t - last_t) * 0.1).max(0.0)));
            last_t = t;
            f.write_all(line.as_bytes()).unwrap();
            f.flush().unwrap();
        }
        f.write_all(cut.as_bytes()).unwrap();
        f.flush().unwrap();
    });
    let mut reader = TailReader::new(&path, ReaderConfig::default());
    let mut got = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    while (got.len() < expected.samples.len() || reader.pending_bytes() == 0) && Instant::now() < deadline {
        reader.poll(&mut got).unwrap();
        thread::sleep(Duration::from_millis(3));
    }
    writer.join().unwrap();
    reader.poll(&mut got).unwrap();
    assert_eq!(got, expected.samples);
    assert_eq!(reader.skipped(), expected.skipped);
    assert!(reader.pending_bytes() > 0, "the cut-off line waits");
    // Read as a finished file, the cut-off line is counted, not used.
    let finished = read(&std::fs::read_to_string(&path).unwrap(), &ReaderConfig::default());
    assert_eq!(finished.samples, expected.samples);
    assert_eq!(finished.skipped.partial_line, 1);
    std::fs::remove_dir_all(&dir).ok();
}
