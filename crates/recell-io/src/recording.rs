//! MCAP recordings of runs, with Foxglove schemas in JSON encoding so that
//! Foxglove (and other MCAP viewers) open them as they are, and a reader that
//! gives the messages back for rebuilding reports.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use serde::Serialize;
use serde_json::Value;
use thiserror::Error;

use crate::foxglove::{FoxgloveSchema, Timestamp};

/// A recording could not be written or read.
#[derive(Debug, Error)]
pub enum RecordingError {
    /// File system error, with the path.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The MCAP library reported an error.
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A recording that is not a readable MCAP file (the message names the
    /// file and the message where reading stopped).
    #[error("{path}: {message}")]
    Read {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A message could not be encoded or decoded as JSON.
    #[error("JSON on topic {topic}: {source}")]
    Json {
        /// Topic of the message.
        topic: String,
        /// Cause.
        source: serde_json::Error,
    },
}

/// Writes an MCAP file: one channel per topic, JSON-encoded messages.
pub struct Recorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: HashMap<String, u16>,
    sequence: u32,
    buffer: Vec<u8>,
}

impl Recorder<BufWriter<File>> {
    /// Creates (or truncates) `path` and writes the MCAP header.
    pub fn create(path: &Path) -> Result<Self, RecordingError> {
        let file =
            File::create(path).map_err(|source| RecordingError::Io { path: path.display().to_string(), source })?;
        Self::new(BufWriter::new(file))
    }
}

impl<W: Write + Seek> Recorder<W> {
    /// A recorder writing to any seekable sink.
    pub fn new(sink: W) -> Result<Self, RecordingError> {
        let writer = mcap::WriteOptions::new().profile("").create(sink)?;
        Ok(Self { writer, channels: HashMap::new(), sequence: 0, buffer: Vec::with_capacity(4096) })
    }

    fn channel(&mut self, topic: &str, schema_name: &str, schema: Option<Value>) -> Result<u16, RecordingError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let schema_id = match schema {
            Some(s) => {
                let bytes =
                    serde_json::to_vec(&s).map_err(|source| RecordingError::Json { topic: topic.into(), source })?;
                self.writer.add_schema(schema_name, "jsonschema", &bytes)?
            }
            None => 0,
        };
        let id = self.writer.add_channel(schema_id, topic, "json", &BTreeMap::new())?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn write_json(
        &mut self,
        channel_id: u16,
        topic: &str,
        t_s: f64,
        value: &impl Serialize,
    ) -> Result<(), RecordingError> {
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, value)
            .map_err(|source| RecordingError::Json { topic: topic.into(), source })?;
        let time = Timestamp::from_secs(t_s).nanos();
        self.sequence = self.sequence.wrapping_add(1);
        let header =
            mcap::records::MessageHeader { channel_id, sequence: self.sequence, log_time: time, publish_time: time };
        self.writer.write_to_known_channel(&header, &self.buffer)?;
        Ok(())
    }

    /// Records a Foxglove message (scene update, transforms, pose) on `topic`
    /// at simulation time `t_s` seconds.
    pub fn foxglove<M: FoxgloveSchema>(&mut self, topic: &str, t_s: f64, message: &M) -> Result<(), RecordingError> {
        let id = self.channel(topic, M::NAME, Some(M::json_schema()))?;
        self.write_json(id, topic, t_s, message)
    }

    /// Records any serialisable value as JSON on `topic` (plot channels,
    /// decisions, settings). Viewers plot its numeric fields.
    pub fn json(&mut self, topic: &str, t_s: f64, value: &impl Serialize) -> Result<(), RecordingError> {
        let id = self.channel(topic, "", None)?;
        self.write_json(id, topic, t_s, value)
    }

    /// Writes the summary and footer; the file is complete after this.
    pub fn finish(mut self) -> Result<(), RecordingError> {
        self.writer.finish()?;
        Ok(())
    }
}

/// One message read back from a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedMessage {
    /// Channel topic.
    pub topic: String,
    /// Schema name (empty for schema-less JSON channels).
    pub schema: String,
    /// Log time in seconds.
    pub t_s: f64,
    /// The decoded JSON message.
    pub value: Value,
}

/// Reads every message of a recording, in file order, up to the last whole
/// record (see [`read_recording_checked`] to learn whether the file was cut).
pub fn read_recording(path: &Path) -> Result<Vec<RecordedMessage>, RecordingError> {
    read_recording_checked(path).map(|r| r.messages)
}

/// A recording read back: its messages and, when the file ends in the middle
/// of a record (a run that was killed, a copy cut short), what was lost.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The messages of every whole record, in file order.
    pub messages: Vec<RecordedMessage>,
    /// `Some(description)` when the file ends mid-record or without its
    /// summary and end magic.
    pub truncated: Option<String>,
}

/// Reads a recording, tolerating a file that ends mid-record.
pub fn read_recording_checked(path: &Path) -> Result<Recording, RecordingError> {
    let bytes =
        std::fs::read(path).map_err(|source| RecordingError::Io { path: path.display().to_string(), source })?;
    parse_recording(&bytes, &path.display().to_string())
}

/// Parses the bytes of a recording; `name` names the file in errors.
///
/// Record lengths are checked against the bytes there are before anything is
/// read, so a corrupt length (up to 2⁶⁴ − 1) ends the reading like a cut
/// file instead of allocating or overflowing.
pub fn parse_recording(bytes: &[u8], name: &str) -> Result<Recording, RecordingError> {
    use mcap::sans_io::{LinearReaderOptions, MessageReadEvent, MessageReader};
    let fail = |message: String| RecordingError::Read { path: name.to_string(), message };
    let mut reader =
        MessageReader::new_with_options(LinearReaderOptions::default().with_record_length_limit(bytes.len()));
    let mut fed = 0usize;
    let mut out: Vec<RecordedMessage> = Vec::new();
    let mut truncated = None;
    let last = |out: &[RecordedMessage]| match out.last() {
        Some(m) => format!("after message {} ({} at {:.3} s)", out.len(), m.topic, m.t_s),
        None => "before the first message".to_string(),
    };
    while let Some(event) = reader.next_event() {
        match event {
            Ok(MessageReadEvent::ReadRequest(want)) => {
                let n = want.min(bytes.len() - fed);
                reader.insert(n).copy_from_slice(&bytes[fed..fed + n]);
                reader.notify_read(n);
                fed += n;
            }
            Ok(MessageReadEvent::Message(m)) => {
                let topic = m.channel.topic.clone();
                let value = serde_json::from_slice(&m.data).map_err(|e| {
                    fail(format!(
                        "message {} on {topic} at {:.3} s: not JSON: {e}",
                        out.len(),
                        m.log_time as f64 * 1e-9
                    ))
                })?;
                out.push(RecordedMessage {
                    topic,
                    schema: m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
                    t_s: m.log_time as f64 * 1e-9,
                    value,
                });
            }
            Err(mcap::McapError::UnexpectedEof) => {
                truncated = Some(format!("the file ends mid-record {}: read up to the last whole record", last(&out)));
            }
            Err(mcap::McapError::RecordTooLarge { opcode, len }) => {
                truncated = Some(format!(
                    "a record (opcode 0x{opcode:02x}) {} claims {len} bytes, more than the file holds: read up to the last whole record",
                    last(&out)
                ));
            }
            Err(e) => {
                return Err(fail(format!(
                    "{} {}: {e}",
                    if out.is_empty() { "not a readable MCAP file" } else { "corrupt" },
                    last(&out)
                )));
            }
        }
    }
    Ok(Recording { messages: out, truncated })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::foxglove::*;

    #[test]
    fn round_trip_through_an_mcap_file() {
        let path = std::env::temp_dir().join(format!("recell-rec-{}.mcap", std::process::id()));
        let mut rec = Recorder::create(&path).unwrap();
        let red = Color { r: 1.0, g: 0.0, b: 0.0, a: 0.6 };
        for k in 0..10 {
            let t = k as f64 * 0.1;
            let sphere = SpherePrimitive {
                pose: Pose { position: Vector3 { x: t, y: 0.0, z: 0.5 }, orientation: Quaternion::default() },
                size: Vector3 { x: 0.2, y: 0.2, z: 0.2 },
                color: red,
            };
            let update = SceneUpdate {
                deletions: vec![],
                entities: vec![SceneEntity {
                    timestamp: Timestamp::from_secs(t),
                    frame_id: "world".into(),
                    id: "robot".into(),
                    spheres: vec![sphere],
                    ..SceneEntity::default()
                }],
            };
            rec.foxglove("/robot/spheres", t, &update).unwrap();
            rec.json("/metrics", t, &serde_json::json!({"clearance_m": 1.0 - t})).unwrap();
        }
        rec.finish().unwrap();
        let msgs = read_recording(&path).unwrap();
        assert_eq!(msgs.len(), 20);
        let scene: Vec<_> = msgs.iter().filter(|m| m.topic == "/robot/spheres").collect();
        assert_eq!(scene.len(), 10);
        assert_eq!(scene[0].schema, "foxglove.SceneUpdate");
        assert!((scene[3].t_s - 0.3).abs() < 1e-9);
        let x = scene[3].value["entities"][0]["spheres"][0]["pose"]["position"]["x"].as_f64().unwrap();
        assert!((x - 0.3).abs() < 1e-12);
        let metric = msgs.iter().rfind(|m| m.topic == "/metrics").unwrap();
        assert!((metric.value["clearance_m"].as_f64().unwrap() - 0.1).abs() < 1e-12);
        std::fs::remove_file(&path).ok();
    }

    fn small_recording(messages: usize) -> Vec<u8> {
        let mut buf = std::io::Cursor::new(Vec::new());
        let mut rec = Recorder::new(&mut buf).unwrap();
        for k in 0..messages {
            rec.json("/metrics", k as f64 * 0.1, &serde_json::json!({"k": k})).unwrap();
        }
        rec.finish().unwrap();
        buf.into_inner()
    }

    #[test]
    fn a_recording_cut_anywhere_reads_up_to_the_last_whole_record_and_says_so() {
        let whole = small_recording(50);
        let full = parse_recording(&whole, "run.mcap").unwrap();
        assert_eq!(full.messages.len(), 50);
        assert_eq!(full.truncated, None);
        for cut in (0..whole.len()).step_by(7) {
            match parse_recording(&whole[..cut], "run.mcap") {
                Ok(r) => {
                    assert!(r.truncated.is_some(), "cut at {cut} of {} not reported", whole.len());
                    assert!(r.messages.len() <= 50);
                    // What was read is a prefix of the whole.
                    assert_eq!(r.messages[..], full.messages[..r.messages.len()]);
                }
                Err(e) => assert!(e.to_string().contains("run.mcap"), "{e}"),
            }
        }
        // Cut inside the summary, after the data: every message is whole.
        let r = parse_recording(&whole[..whole.len() - 3], "run.mcap").unwrap();
        assert_eq!(r.messages.len(), 50);
        assert!(r.truncated.as_deref().unwrap().contains("after message 50"), "{:?}", r.truncated);
    }

    #[test]
    fn a_record_length_of_two_to_the_64_minus_one_is_refused_without_panicking() {
        // Regression: the mcap crate's chunk flattener panicked on this length.
        let whole = small_recording(5);
        // The header record starts after the 8-byte magic: opcode, then its u64 length.
        let mut bad = whole.clone();
        bad[9..17].copy_from_slice(&u64::MAX.to_le_bytes());
        let r = parse_recording(&bad, "bad.mcap").unwrap();
        assert!(r.messages.is_empty());
        assert!(r.truncated.as_deref().unwrap().contains("18446744073709551615"), "{:?}", r.truncated);
        // The same length on the last record before the data end.
        let mut bad = whole.clone();
        let mut k = bad.len() / 2;
        while k + 9 < bad.len() {
            bad[k + 1..k + 9].copy_from_slice(&u64::MAX.to_le_bytes());
            let _ = parse_recording(&bad, "bad.mcap");
            bad[k + 1..k + 9].copy_from_slice(&whole[k + 1..k + 9]);
            k += 3;
        }
    }

    #[test]
    fn garbage_is_an_error_naming_the_file() {
        let e = parse_recording(b"this is not an MCAP file at all", "junk.mcap").unwrap_err().to_string();
        assert!(e.contains("junk.mcap"), "{e}");
    }

    #[test]
    fn missing_file_is_named() {
        let err = read_recording(Path::new("/nonexistent/run.mcap")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/run.mcap"));
    }
}
