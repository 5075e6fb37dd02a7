//! The OpenFace reader: header styles, column order, skipped rows, and the
//! live tail of a file another thread is writing.

use std::io::Write;
use std::thread;
use std::time::{Duration, Instant};

use recell_gaze::synth::{SynthConfig, write_session};
use recell_gaze::{ReaderConfig, TailReader, read_all};

fn session(spaced: bool) -> String {
    let config = SynthConfig { seed: 3, spaced_header: spaced, ..SynthConfig::default() };
    let mut out = Vec::new();
    write_session(&config, &mut out).unwrap();
    String::from_utf8(out).unwrap()
}

#[test]
fn spaced_and_compact_headers_read_the_same() {
    let compact = session(false);
    let spaced = session(true);
    assert!(spaced.starts_with("frame, face_id, timestamp, confidence, success, gaze_0_x"));
    assert!(compact.starts_with("frame,face_id,timestamp,confidence,success,gaze_0_x,gaze_0_y,gaze_0_z,gaze_1_x"));
    let a = read_all(compact.as_bytes(), "compact", &ReaderConfig::default()).unwrap();
    let b = read_all(spaced.as_bytes(), "spaced", &ReaderConfig::default()).unwrap();
    assert_eq!(a, b);
    assert!(a.samples.len() > 900, "{}", a.samples.len());
    // The generator's failures, low-confidence rows and NaN rows are all skipped.
    assert!(a.skipped.failed_tracking > 0 && a.skipped.low_confidence > 0);
    assert_eq!(a.rows_read, a.samples.len() as u64 + a.skipped.total());
    assert!(a.samples.iter().all(|s| s.confidence >= 0.75 && s.gaze_0_in_camera.iter().all(|v| v.is_finite())));
}

#[test]
fn extra_columns_in_another_order() {
    let header = "AU45_c, pose_Rz,pose_Ry,pose_Rx,pose_Tz,pose_Ty,pose_Tx,x_0,gaze_angle_y,gaze_angle_x,\
                  gaze_1_z,gaze_1_y,gaze_1_x,gaze_0_z,gaze_0_y,gaze_0_x,success,confidence,timestamp,face_id,frame";
    let row = "1.0,0.01,0.02,0.03,600.5,-20.0,10.0,123.4,0.25,-0.125,-0.9,0.2,0.1,-0.95,0.1,0.05,1,0.98,1.234,0,17";
    let text = format!("{header}\n{row}\n");
    let r = read_all(text.as_bytes(), "shuffled", &ReaderConfig::default()).unwrap();
    assert_eq!(r.samples.len(), 1);
    let s = r.samples[0];
    assert_eq!(s.frame, 17);
    assert_eq!(s.timestamp_s, 1.234);
    assert_eq!(s.gaze_angle_rad.x, -0.125);
    assert_eq!(s.gaze_angle_rad.y, 0.25);
    assert_eq!(s.gaze_0_in_camera.x, 0.05);
    assert_eq!(s.gaze_1_in_camera.z, -0.9);
    let head = s.head.expect("pose columns");
    assert!((head.position_in_camera_m.z - 0.6005).abs() < 1e-12);
    assert_eq!(head.rotation_rad.z, 0.01);
}

#[test]
fn failed_low_confidence_nan_and_malformed_rows_are_counted() {
    let header = "frame,face_id,timestamp,confidence,success,gaze_0_x,gaze_0_y,gaze_0_z,gaze_1_x,gaze_1_y,gaze_1_z,\
                  gaze_angle_x,gaze_angle_y,pose_Tx,pose_Ty,pose_Tz,pose_Rx,pose_Ry,pose_Rz";
    let good = "0.1,0.2,-0.97,0.1,0.2,-0.97,0.1,0.2,10,20,600,0.1,0.0,0.0";
    let rows = [
        format!("1,0,0.000,0.98,1,{good}"),
        format!("2,0,0.033,0.10,0,{good}"),
        "3,0,0.066,0.98,1,nan,0.2,-0.97,0.1,0.2,-0.97,0.1,0.2,10,20,600,0.1,0.0,0.0".to_string(),
        "4,0,0.100,0.98,1,0.1,0.2,-0.97,0.1,0.2,-0.97,-nan,0.2,10,20,600,0.1,0.0,inf".to_string(),
        format!("5,0,0.133,0.50,1,{good}"),
        format!("6,1,0.166,0.98,1,{good}"),
        "7,0,0.200,0.98,1,0.1,0.2".to_string(),
        format!("8,0,0.233,0.98,1,{}", good.replace("600", "six hundred")),
        format!("9,0,0.266,0.98,1,{good}"),
    ];
    let text = format!("{header}\r\n{}\r\n", rows.join("\r\n"));
    let r = read_all(text.as_bytes(), "mixed", &ReaderConfig::default()).unwrap();
    assert_eq!(r.rows_read, 9);
    assert_eq!(r.samples.iter().map(|s| s.frame).collect::<Vec<_>>(), vec![1, 9]);
    assert_eq!(r.skipped.failed_tracking, 1);
    assert_eq!(r.skipped.non_finite, 2);
    assert_eq!(r.skipped.low_confidence, 1);
    assert_eq!(r.skipped.other_face, 1);
    assert_eq!(r.skipped.malformed, 2);
}

#[test]
fn a_file_that_is_not_openface_names_the_missing_column() {
    let err = read_all("a,b,c\n1,2,3\n".as_bytes(), "x.csv", &ReaderConfig::default()).unwrap_err();
    assert!(err.to_string().contains("`frame`"), "{err}");
    assert!(read_all("".as_bytes(), "empty", &ReaderConfig::default()).is_err());
    // A header whose newline has not been written yet is still a header;
    // a data row without its newline is a cut-off write.
    let header = "frame, timestamp, confidence, success, gaze_0_x, gaze_0_y, gaze_0_z, gaze_1_x, gaze_1_y, gaze_1_z, \
                  gaze_angle_x, gaze_angle_y";
    let only = read_all(header.as_bytes(), "header.csv", &ReaderConfig::default()).unwrap();
    assert_eq!((only.rows_read, only.columns.pose), (0, false));
    let cut = format!("{header}\n1, 0.0, 0.98, 1, 0, 0, -1, 0, 0, -1, 0.01, 0.2");
    let r = read_all(cut.as_bytes(), "cut.csv", &ReaderConfig::default()).unwrap();
    assert_eq!((r.samples.len(), r.skipped.partial_line), (0, 1));
}

/// Polls `reader` until `want` samples in total have arrived or 5 s pass.
fn poll_until(reader: &mut TailReader, got: &mut Vec<recell_gaze::GazeSample>, want: usize) {
    let deadline = Instant::now() + Duration::from_secs(5);
    while got.len() < want && Instant::now() < deadline {
        reader.poll(got).unwrap();
        thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn live_tail_of_a_file_written_by_another_thread() {
    let dir = std::env::temp_dir().join(format!("recell-gaze-tail-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("webcam.csv");
    let _ = std::fs::remove_file(&path);
    let text = session(false);
    let lines: Vec<String> = text.lines().map(|l| format!("{l}\n")).collect();
    let expected = read_all(text.as_bytes(), "all", &ReaderConfig::default()).unwrap();

    let mut reader = TailReader::new(&path, ReaderConfig::default());
    let mut got = Vec::new();
    // The file does not exist yet: nothing, and no error.
    assert_eq!(reader.poll(&mut got).unwrap(), 0);
    assert!(!reader.is_open());

    let writer_path = path.clone();
    let first_part: Vec<String> = lines[..200].to_vec();
    let writer = thread::spawn(move || {
        thread::sleep(Duration::from_millis(30));
        let mut f = std::fs::File::create(&writer_path).unwrap();
        for line in &first_part {
            // Each line in two writes: the reader sees partial lines.
            let (a, b) = line.split_at(line.len() / 2);
            f.write_all(a.as_bytes()).unwrap();
            f.flush().unwrap();
            thread::sleep(Duration::from_micros(200));
            f.write_all(b.as_bytes()).unwrap();
            f.flush().unwrap();
        }
    });
    let want_first = expected.samples.iter().filter(|s| s.frame < 200).count();
    poll_until(&mut reader, &mut got, want_first);
    writer.join().unwrap();
    reader.poll(&mut got).unwrap();
    assert_eq!(got.len(), want_first);
    assert_eq!(&got[..], &expected.samples[..want_first]);

    // A partial last line is held back until its newline arrives.
    let mut f = std::fs::OpenOptions::new().append(true).open(&path).unwrap();
    let (a, b) = lines[200].split_at(40);
    f.write_all(a.as_bytes()).unwrap();
    f.flush().unwrap();
    let before = got.len();
    reader.poll(&mut got).unwrap();
    assert_eq!(got.len(), before);
    f.write_all(b.as_bytes()).unwrap();
    f.flush().unwrap();
    reader.poll(&mut got).unwrap();
    let want = expected.samples.iter().filter(|s| s.frame <= 200).count();
    assert_eq!(got.len(), want);
    drop(f);

    // Truncation (OpenFace restarted into the same file): header again, then rows.
    let mut f = std::fs::File::create(&path).unwrap();
    f.write_all(lines[0].as_bytes()).unwrap();
    for line in &lines[1..21] {
        f.write_all(line.as_bytes()).unwrap();
    }
    f.flush().unwrap();
    let restart_from = got.len();
    let want_after = restart_from + expected.samples.iter().filter(|s| s.frame <= 20).count();
    poll_until(&mut reader, &mut got, want_after);
    assert_eq!(reader.restarts(), 1);
    assert_eq!(&got[restart_from..], &expected.samples[..want_after - restart_from]);
    std::fs::remove_dir_all(&dir).ok();
}
