//! The recordings open in an independent MCAP reader: Foxglove's `mcap`
//! Python package reads the file, checks the summary, the schema names and
//! encodings, and decodes every message as JSON. Ignored by default: it
//! needs the package, which `.ci/run` installs before it runs the ignored
//! tests.

use std::process::Command;

use recell_io::foxglove::*;
use recell_io::recording::Recorder;

const CHECK: &str = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    schemas = {s.name: s for s in summary.schemas.values()}
    assert "foxglove.SceneUpdate" in schemas, schemas
    assert "foxglove.FrameTransforms" in schemas
    assert "foxglove.PoseInFrame" in schemas
    for s in schemas.values():
        assert s.encoding == "jsonschema", s.encoding
        json.loads(s.data)
    counts = {}
    last = -1
    for schema, channel, message in reader.iter_messages(log_time_order=True):
        assert channel.message_encoding == "json"
        doc = json.loads(message.data)
        assert message.log_time >= last
        last = message.log_time
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        if channel.topic == "/tf":
            assert doc["transforms"][0]["parent_frame_id"] == "world"
    assert summary.statistics.message_count == sum(counts.values())
    print(json.dumps(counts, sort_keys=True))
"#;

#[test]
#[ignore = "needs the Python package mcap; .ci/run runs it (cargo test -- --ignored)"]
fn python_mcap_reader_opens_the_recording() {
    recell_testkit::require_python_module("mcap.reader");
    let path = std::env::temp_dir().join(format!("recell-py-{}.mcap", std::process::id()));
    let mut rec = Recorder::create(&path).unwrap();
    for k in 0..25 {
        let t = k as f64 / 25.0;
        let tf = FrameTransforms {
            transforms: vec![FrameTransform {
                timestamp: Timestamp::from_secs(t),
                parent_frame_id: "world".into(),
                child_frame_id: "base".into(),
                translation: Vector3 { x: t, y: 0.0, z: 0.0 },
                rotation: Quaternion::default(),
            }],
        };
        rec.foxglove("/tf", t, &tf).unwrap();
        let pose = PoseInFrame { timestamp: Timestamp::from_secs(t), frame_id: "world".into(), pose: Pose::default() };
        rec.foxglove("/base/pose", t, &pose).unwrap();
        rec.foxglove("/scene", t, &SceneUpdate::default()).unwrap();
        rec.json("/plot/clearance", t, &serde_json::json!({"clearance_m": 1.0})).unwrap();
    }
    rec.finish().unwrap();
    let out = Command::new("python3").arg("-c").arg(CHECK).arg(&path).output().unwrap();
    std::fs::remove_file(&path).ok();
    assert!(out.status.success(), "python reader failed: {}", String::from_utf8_lossy(&out.stderr));
    let counts: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for topic in ["/tf", "/base/pose", "/scene", "/plot/clearance"] {
        assert_eq!(counts[topic], 25, "{topic}: {counts}");
    }
}
