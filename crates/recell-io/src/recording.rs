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

/// Reads every message of an MCAP file written by [`Recorder`], in file order.
pub fn read_recording(path: &Path) -> Result<Vec<RecordedMessage>, RecordingError> {
    let bytes =
        std::fs::read(path).map_err(|source| RecordingError::Io { path: path.display().to_string(), source })?;
    let mut out = Vec::new();
    for message in mcap::MessageStream::new(&bytes)? {
        let message = message?;
        let topic = message.channel.topic.clone();
        let value = serde_json::from_slice(&message.data)
            .map_err(|source| RecordingError::Json { topic: topic.clone(), source })?;
        out.push(RecordedMessage {
            topic,
            schema: message.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
            t_s: message.log_time as f64 * 1e-9,
            value,
        });
    }
    Ok(out)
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

    #[test]
    fn missing_file_is_named() {
        let err = read_recording(Path::new("/nonexistent/run.mcap")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/run.mcap"));
    }
}
