//! MCAP recordings of runs, in one of two forms, and a reader that gives the
//! messages back for rebuilding reports:
//!
//! - **ROS 2** ([`Recorder::create_ros2`], [`Recorder::create_bag`]): as
//!   rosbag2 writes MCAP: the `ros2` profile, `ros2msg` schemas (the
//!   complete `.msg` text, [`recell_msgs::MsgDefinition::ros2msg`]), `cdr`
//!   messages (the 4-byte encapsulation header `00 01 00 00`, little-endian
//!   CDR), each channel's `offered_qos_profiles`; a bag directory also gets
//!   rosbag2's `metadata.yaml` (version 9, [`crate::rosbag`]). JSON values
//!   go in as `std_msgs/msg/String` holding the JSON text.
//! - **Foxglove JSON** ([`Recorder::create`]): Foxglove schemas in JSON
//!   encoding and schema-less JSON channels.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use recell_msgs::{RosDefinition, StringMessage};
use serde::Serialize;
use serde_json::Value;
use thiserror::Error;

use crate::foxglove::{FoxgloveSchema, Timestamp};
use crate::mcap_sink::{Background, Sink};
use crate::rosbag::{Qos, TopicSummary};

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
    /// A message could not be encoded as CDR.
    #[error("CDR on topic {topic}: {reason}")]
    Cdr {
        /// Topic of the message.
        topic: String,
        /// Cause.
        reason: String,
    },
    /// A message of the other form than the recording's (a Foxglove JSON
    /// message in a ROS 2 recording, a CDR message in a JSON one).
    #[error("topic {topic}: {reason}")]
    Form {
        /// Topic of the message.
        topic: String,
        /// What does not fit.
        reason: String,
    },
}

/// Which form a recording is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordingForm {
    /// ROS 2 messages in CDR, as rosbag2 writes them.
    Ros2,
    /// Foxglove schemas and plain values in JSON.
    FoxgloveJson,
}

/// Writes an MCAP file: one channel per topic. A recorder made by
/// [`Recorder::create`], [`Recorder::create_ros2`] or [`Recorder::create_bag`]
/// compresses and writes on a thread of its own (the caller only encodes
/// each message); one made by [`Recorder::with_form`] on the caller's
/// thread. Both write the same bytes.
pub struct Recorder<W: Write + Seek> {
    writer: Sink<W>,
    form: RecordingForm,
    channels: HashMap<String, u16>,
    topics: Vec<TopicSummary>,
    topic_of_channel: HashMap<u16, usize>,
    sequence: u32,
    buffer: Vec<u8>,
    bag: Option<(PathBuf, String)>,
}

impl Recorder<BufWriter<File>> {
    /// Creates (or truncates) `path` and writes the MCAP header: a
    /// Foxglove JSON recording.
    pub fn create(path: &Path) -> Result<Self, RecordingError> {
        Self::open(path, RecordingForm::FoxgloveJson)
    }

    /// Creates (or truncates) `path` as a ROS 2 MCAP file (no bag directory
    /// around it).
    pub fn create_ros2(path: &Path) -> Result<Self, RecordingError> {
        Self::open(path, RecordingForm::Ros2)
    }

    /// Creates the bag directory `dir` (it must not hold a bag already) with
    /// its MCAP file `<name>_0.mcap`; [`Recorder::finish`] writes its
    /// `metadata.yaml`.
    pub fn create_bag(dir: &Path) -> Result<Self, RecordingError> {
        let io = |source| RecordingError::Io { path: dir.display().to_string(), source };
        if dir.join("metadata.yaml").exists() {
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "holds a bag already (metadata.yaml); remove it or record elsewhere",
            )));
        }
        std::fs::create_dir_all(dir).map_err(io)?;
        let name = dir.file_name().and_then(|n| n.to_str()).filter(|n| !n.is_empty()).unwrap_or("recording");
        let file = format!("{name}_0.mcap");
        let mut recorder = Self::open(&dir.join(&file), RecordingForm::Ros2)?;
        recorder.bag = Some((dir.to_path_buf(), file));
        Ok(recorder)
    }

    fn open(path: &Path, form: RecordingForm) -> Result<Self, RecordingError> {
        let io = |source| RecordingError::Io { path: path.display().to_string(), source };
        let file = File::create(path).map_err(io)?;
        let writer = mcap_writer(BufWriter::new(file), form)?;
        Ok(Self::with_sink(Sink::Background(Background::spawn(writer, path.display().to_string()).map_err(io)?), form))
    }
}

/// The MCAP writer of a recording of `form`: its profile, lz4 chunks (a
/// tenth of the size of the plain JSON and CDR, whose scenes repeat
/// themselves, read by rosbag2, Foxglove and the Python `mcap` and
/// `rosbags` readers alike).
fn mcap_writer<W: Write + Seek>(sink: W, form: RecordingForm) -> Result<mcap::Writer<W>, RecordingError> {
    let profile = match form {
        RecordingForm::Ros2 => "ros2",
        RecordingForm::FoxgloveJson => "",
    };
    Ok(mcap::WriteOptions::new().profile(profile).compression(Some(mcap::Compression::Lz4)).create(sink)?)
}

impl<W: Write + Seek> Recorder<W> {
    /// A Foxglove JSON recorder writing to any seekable sink.
    pub fn new(sink: W) -> Result<Self, RecordingError> {
        Self::with_form(sink, RecordingForm::FoxgloveJson)
    }

    /// A recorder of the given form writing to any seekable sink.
    pub fn with_form(sink: W, form: RecordingForm) -> Result<Self, RecordingError> {
        Ok(Self::with_sink(Sink::Direct(Box::new(mcap_writer(sink, form)?)), form))
    }

    fn with_sink(writer: Sink<W>, form: RecordingForm) -> Self {
        Self {
            writer,
            form,
            channels: HashMap::new(),
            topics: Vec::new(),
            topic_of_channel: HashMap::new(),
            sequence: 0,
            buffer: Vec::with_capacity(4096),
            bag: None,
        }
    }

    /// The recording's form.
    pub fn form(&self) -> RecordingForm {
        self.form
    }

    fn channel(
        &mut self,
        topic: &str,
        schema: Option<(&str, &str, &[u8])>,
        encoding: &str,
        qos: Option<Qos>,
    ) -> Result<u16, RecordingError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let schema_id = match schema {
            Some((name, schema_encoding, data)) => self.writer.add_schema(name, schema_encoding, data)?,
            None => 0,
        };
        let mut metadata = BTreeMap::new();
        if let Some(q) = qos {
            metadata.insert("offered_qos_profiles".to_string(), crate::rosbag::qos_yaml(&[q]));
        }
        let id = self.writer.add_channel(schema_id, topic, encoding, &metadata)?;
        self.channels.insert(topic.to_string(), id);
        self.topic_of_channel.insert(id, self.topics.len());
        self.topics.push(TopicSummary {
            name: topic.to_string(),
            type_name: schema.map(|s| s.0.to_string()).unwrap_or_default(),
            encoding: encoding.to_string(),
            qos: qos.unwrap_or(Qos::DEFAULT),
            message_count: 0,
            first_ns: u64::MAX,
            last_ns: 0,
        });
        Ok(id)
    }

    fn write_buffer(&mut self, channel_id: u16, t_s: f64) -> Result<(), RecordingError> {
        let time = Timestamp::from_secs(t_s).nanos();
        self.sequence = self.sequence.wrapping_add(1);
        let header =
            mcap::records::MessageHeader { channel_id, sequence: self.sequence, log_time: time, publish_time: time };
        self.writer.write(&header, &self.buffer)?;
        if let Some(t) = self.topic_of_channel.get(&channel_id).and_then(|&k| self.topics.get_mut(k)) {
            t.message_count += 1;
            t.first_ns = t.first_ns.min(time);
            t.last_ns = t.last_ns.max(time);
        }
        Ok(())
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
        self.write_buffer(channel_id, t_s)
    }

    /// Records a ROS 2 message on `topic` at time `t_s` seconds, offered
    /// with `qos` (what a player republishes it with). Only in a ROS 2
    /// recording.
    pub fn ros<M: RosDefinition + Serialize>(
        &mut self,
        topic: &str,
        t_s: f64,
        message: &M,
        qos: Qos,
    ) -> Result<(), RecordingError> {
        if self.form != RecordingForm::Ros2 {
            return Err(RecordingError::Form {
                topic: topic.into(),
                reason: format!("a ROS 2 message ({}) in a Foxglove JSON recording", M::type_name()),
            });
        }
        let id = match self.channels.get(topic) {
            Some(&id) => id,
            None => {
                let schema = M::DEFINITION.ros2msg();
                self.channel(topic, Some((&M::type_name(), "ros2msg", schema.as_bytes())), "cdr", Some(qos))?
            }
        };
        self.buffer.clear();
        self.buffer.extend_from_slice(&crate::rosbag::CDR_LE_HEADER);
        let body = cdr_encoding::to_vec::<M, byteorder::LittleEndian>(message)
            .map_err(|e| RecordingError::Cdr { topic: topic.into(), reason: e.to_string() })?;
        self.buffer.extend_from_slice(&body);
        self.write_buffer(id, t_s)
    }

    /// Records a Foxglove message (scene update, transforms, pose) on `topic`
    /// at simulation time `t_s` seconds. Only in a Foxglove JSON recording.
    pub fn foxglove<M: FoxgloveSchema>(&mut self, topic: &str, t_s: f64, message: &M) -> Result<(), RecordingError> {
        if self.form != RecordingForm::FoxgloveJson {
            return Err(RecordingError::Form {
                topic: topic.into(),
                reason: format!("a Foxglove JSON message ({}) in a ROS 2 recording", M::NAME),
            });
        }
        let id = match self.channels.get(topic) {
            Some(&id) => id,
            None => {
                let schema = serde_json::to_vec(&M::json_schema())
                    .map_err(|source| RecordingError::Json { topic: topic.into(), source })?;
                self.channel(topic, Some((M::NAME, "jsonschema", &schema)), "json", None)?
            }
        };
        self.write_json(id, topic, t_s, message)
    }

    /// Records any serialisable value as JSON on `topic` (plot channels,
    /// decisions, settings): a schema-less JSON channel in a Foxglove JSON
    /// recording, a `std_msgs/msg/String` holding the JSON text in a ROS 2
    /// one.
    pub fn json(&mut self, topic: &str, t_s: f64, value: &impl Serialize) -> Result<(), RecordingError> {
        match self.form {
            RecordingForm::FoxgloveJson => {
                let id = self.channel(topic, None, "json", None)?;
                self.write_json(id, topic, t_s, value)
            }
            RecordingForm::Ros2 => {
                let data = serde_json::to_string(value)
                    .map_err(|source| RecordingError::Json { topic: topic.into(), source })?;
                self.ros(topic, t_s, &StringMessage { data }, Qos::DEFAULT)
            }
        }
    }

    /// Writes the summary and footer (and a bag directory's
    /// `metadata.yaml`); the recording is complete after this. Returns
    /// what each topic holds.
    pub fn finish(self) -> Result<Vec<TopicSummary>, RecordingError> {
        self.writer.finish()?;
        if let Some((dir, file)) = &self.bag {
            crate::rosbag::write_metadata(dir, file, &self.topics)?;
        }
        Ok(self.topics)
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
    /// The message encoding: `json` or `cdr`.
    pub encoding: String,
    /// The decoded JSON message: a JSON channel's message, or the JSON text
    /// of a `std_msgs/msg/String` (its text as a JSON string when it is not
    /// JSON); null for other CDR messages.
    pub value: Value,
    /// A CDR message as recorded (encapsulation header included); empty
    /// for JSON.
    pub data: Vec<u8>,
}

impl RecordedMessage {
    /// Decodes a CDR message as `M` (None when it is JSON, of another
    /// endianness than little, or does not decode as `M`).
    pub fn decode<M: serde::de::DeserializeOwned>(&self) -> Option<M> {
        let body = self.data.strip_prefix(&crate::rosbag::CDR_LE_HEADER)?;
        cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(body).ok().map(|(m, _)| m)
    }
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

/// Reads a recording, tolerating a file that ends mid-record. `path` is an
/// MCAP file or a bag directory (its MCAP files in name order, which is
/// rosbag2's split order for fewer than ten files).
pub fn read_recording_checked(path: &Path) -> Result<Recording, RecordingError> {
    let io = |source| RecordingError::Io { path: path.display().to_string(), source };
    if path.is_dir() {
        let files = crate::rosbag::bag_files(path)?;
        let mut all = Recording { messages: Vec::new(), truncated: None };
        for file in files {
            let bytes = std::fs::read(&file)
                .map_err(|source| RecordingError::Io { path: file.display().to_string(), source })?;
            let r = parse_recording(&bytes, &file.display().to_string())?;
            all.messages.extend(r.messages);
            if all.truncated.is_none() {
                all.truncated = r.truncated.map(|t| format!("{}: {t}", file.display()));
            }
        }
        return Ok(all);
    }
    let bytes = std::fs::read(path).map_err(io)?;
    parse_recording(&bytes, &path.display().to_string())
}

/// The largest record, or decompressed chunk content, a recording may hold
/// beyond its file's size, bytes: writers cut chunks near 1 MiB, and one
/// message (an image, a point cloud) may be larger.
const MAX_CHUNK_CONTENT_BYTES: usize = 64 << 20;

/// Parses the bytes of a recording; `name` names the file in errors.
///
/// Record lengths are checked against the bytes there are before anything is
/// read, so a corrupt length (up to 2⁶⁴ − 1) ends the reading like a cut
/// file instead of allocating or overflowing.
pub fn parse_recording(bytes: &[u8], name: &str) -> Result<Recording, RecordingError> {
    use mcap::sans_io::{LinearReaderOptions, MessageReadEvent, MessageReader};
    let fail = |message: String| RecordingError::Read { path: name.to_string(), message };
    // The limit also bounds a compressed chunk's content, which may be far
    // larger than the file (a small recording of repetitive messages).
    let limit = bytes.len().max(MAX_CHUNK_CONTENT_BYTES);
    let mut reader = MessageReader::new_with_options(LinearReaderOptions::default().with_record_length_limit(limit));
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
                let schema = m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
                let at = |why: String| {
                    fail(format!("message {} on {topic} at {:.3} s: {why}", out.len(), m.log_time as f64 * 1e-9))
                };
                let (value, data) = match m.channel.message_encoding.as_str() {
                    "cdr" if schema == "std_msgs/msg/String" => {
                        let text = cdr_string(&m.data).ok_or_else(|| at("not a CDR std_msgs/msg/String".into()))?;
                        let value = serde_json::from_str(&text).unwrap_or(Value::String(text));
                        (value, m.data.into_owned())
                    }
                    "cdr" => (Value::Null, m.data.into_owned()),
                    _ => (serde_json::from_slice(&m.data).map_err(|e| at(format!("not JSON: {e}")))?, Vec::new()),
                };
                out.push(RecordedMessage {
                    topic,
                    schema,
                    t_s: m.log_time as f64 * 1e-9,
                    encoding: m.channel.message_encoding.clone(),
                    value,
                    data,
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

/// The text of a CDR `std_msgs/msg/String` (encapsulation header, u32
/// length including the terminating NUL, the bytes, the NUL), or None.
fn cdr_string(data: &[u8]) -> Option<String> {
    let body = data.strip_prefix(&crate::rosbag::CDR_LE_HEADER)?;
    let len = u32::from_le_bytes(body.get(..4)?.try_into().ok()?) as usize;
    let bytes = body.get(4..4usize.checked_add(len)?)?;
    let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
    String::from_utf8(text.to_vec()).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::foxglove::*;
    use crate::rosbag::Qos;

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
    fn a_ros2_bag_round_trips_cdr_messages_and_json_as_strings() {
        use recell_msgs::{Header, TFMessage, Time, Transform, TransformStamped, Vector3 as V3};
        let dir = std::env::temp_dir().join(format!("recell-bag-{}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        let mut rec = Recorder::create_bag(&dir).unwrap();
        for k in 0..5 {
            let t = k as f64 * 0.5;
            let tf = TFMessage {
                transforms: vec![TransformStamped {
                    header: Header { stamp: Time::from_secs(t), frame_id: "world".into() },
                    child_frame_id: "base_link".into(),
                    transform: Transform { translation: V3 { x: t, y: 0.0, z: 0.0 }, ..Default::default() },
                }],
            };
            rec.ros("/tf", t, &tf, Qos::DEFAULT).unwrap();
            rec.json("/cell/sample", t, &serde_json::json!({"t_s": t})).unwrap();
        }
        // The other form is refused, naming the topic.
        let e = rec.foxglove("/scene", 0.0, &SceneUpdate::default()).unwrap_err().to_string();
        assert!(e.contains("/scene"), "{e}");
        let topics = rec.finish().unwrap();
        assert_eq!(topics.iter().map(|t| t.message_count).sum::<u64>(), 10);
        let yaml = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
        let file = format!("{}_0.mcap", dir.file_name().unwrap().to_str().unwrap());
        assert!(yaml.contains(&file) && yaml.contains("message_count: 10"), "{yaml}");
        let bytes = std::fs::read(dir.join(&file)).unwrap();
        // The header's profile is `ros2`.
        assert_eq!(&bytes[17..21], &4u32.to_le_bytes());
        assert_eq!(&bytes[21..25], b"ros2");
        let msgs = read_recording(&dir).unwrap();
        assert_eq!(msgs.len(), 10);
        let tf: Vec<_> = msgs.iter().filter(|m| m.topic == "/tf").collect();
        assert_eq!(tf[3].schema, "tf2_msgs/msg/TFMessage");
        assert_eq!(&tf[3].data[..4], &[0, 1, 0, 0]);
        let back: TFMessage = tf[3].decode().unwrap();
        assert_eq!(back.transforms[0].transform.translation.x, 1.5);
        assert_eq!(back.transforms[0].child_frame_id, "base_link");
        let sample = msgs.iter().rfind(|m| m.topic == "/cell/sample").unwrap();
        assert_eq!(sample.schema, "std_msgs/msg/String");
        assert_eq!(sample.value["t_s"], 2.0);
        // A second bag in the same directory is refused.
        assert!(Recorder::create_bag(&dir).is_err());
        std::fs::remove_dir_all(&dir).ok();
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
    fn chunks_are_lz4_compressed_and_read_back_whole() {
        let whole = small_recording(2000);
        let summary = mcap::read::Summary::read(&whole).unwrap().expect("a summary");
        assert!(!summary.chunk_indexes.is_empty());
        let (mut packed, mut plain) = (0, 0);
        for c in &summary.chunk_indexes {
            assert_eq!(c.compression, "lz4");
            packed += c.compressed_size;
            plain += c.uncompressed_size;
        }
        // Repetitive JSON packs to well under half its size.
        assert!(packed * 2 < plain, "{packed} of {plain} bytes");
        let back = parse_recording(&whole, "run.mcap").unwrap();
        assert_eq!(back.messages.len(), 2000);
        assert_eq!(back.messages[1234].value["k"], 1234);
        assert_eq!(back.truncated, None);
        // A small file whose chunk holds more than the file's size.
        let mut buf = std::io::Cursor::new(Vec::new());
        let mut rec = Recorder::new(&mut buf).unwrap();
        let text = "the same words again and again ".repeat(400);
        for k in 0..20 {
            rec.json("/notes", k as f64, &serde_json::json!({ "k": k, "text": text })).unwrap();
        }
        rec.finish().unwrap();
        let small = buf.into_inner();
        let summary = mcap::read::Summary::read(&small).unwrap().expect("a summary");
        assert!(summary.chunk_indexes.iter().any(|c| c.uncompressed_size as usize > small.len()));
        let back = parse_recording(&small, "notes.mcap").unwrap();
        assert_eq!((back.messages.len(), back.truncated), (20, None));
    }

    /// Records the same messages of every kind (Foxglove schemas, plain
    /// JSON, CDR) into `rec`, enough for several chunks.
    fn record_many<W: Write + Seek>(mut rec: Recorder<W>) -> Vec<TopicSummary> {
        use recell_msgs::{Header, TFMessage, Time, Transform, TransformStamped, Vector3 as V3};
        let text = "a scene that repeats itself ".repeat(40);
        for k in 0..6000 {
            let t = k as f64 * 0.01;
            match rec.form() {
                RecordingForm::FoxgloveJson => {
                    rec.foxglove("/scene", t, &SceneUpdate::default()).unwrap();
                }
                RecordingForm::Ros2 => {
                    let tf = TFMessage {
                        transforms: vec![TransformStamped {
                            header: Header { stamp: Time::from_secs(t), frame_id: "map".into() },
                            child_frame_id: "base_link".into(),
                            transform: Transform {
                                translation: V3 { x: k as f64, y: 0.0, z: 0.0 },
                                ..Default::default()
                            },
                        }],
                    };
                    rec.ros("/tf", t, &tf, Qos::DEFAULT).unwrap();
                }
            }
            rec.json("/cell/sample", t, &serde_json::json!({ "k": k, "text": text })).unwrap();
        }
        rec.finish().unwrap()
    }

    /// A file recorder compresses and writes on its own thread; the file is
    /// byte for byte the one the caller's thread writes, in both forms.
    #[test]
    fn a_file_is_written_on_the_recorders_thread_byte_for_byte_as_on_the_callers() {
        let dir = std::env::temp_dir().join(format!("recell-rec-thread-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for form in [RecordingForm::FoxgloveJson, RecordingForm::Ros2] {
            let threaded = dir.join("threaded.mcap");
            let rec = match form {
                RecordingForm::FoxgloveJson => Recorder::create(&threaded).unwrap(),
                RecordingForm::Ros2 => Recorder::create_ros2(&threaded).unwrap(),
            };
            assert!(matches!(rec.writer, Sink::Background(_)));
            let summary_threaded = record_many(rec);
            let mut here = std::io::Cursor::new(Vec::new());
            let rec = Recorder::with_form(&mut here, form).unwrap();
            assert!(matches!(rec.writer, Sink::Direct(_)));
            let summary_here = record_many(rec);
            let bytes = std::fs::read(&threaded).unwrap();
            let chunks = mcap::read::Summary::read(&bytes).unwrap().expect("a summary").chunk_indexes.len();
            assert!(chunks > 1, "{form:?}: {chunks} chunk");
            assert!(bytes == here.into_inner(), "{form:?}: the files differ");
            assert_eq!(summary_threaded, summary_here);
            assert_eq!(read_recording(&threaded).unwrap().len(), 12_000);
        }
        // Dropped without `finish` (an error on the way), the file is still
        // whole when the recorder is gone.
        let dropped = dir.join("dropped.mcap");
        let mut rec = Recorder::create(&dropped).unwrap();
        for k in 0..10 {
            rec.json("/notes", k as f64, &serde_json::json!({ "k": k })).unwrap();
        }
        drop(rec);
        let back = read_recording_checked(&dropped).unwrap();
        assert_eq!((back.messages.len(), back.truncated), (10, None));
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A disk that fails under the recorder's thread is an error of a
    /// later write or of `finish`, and nothing panics or hangs.
    #[test]
    fn a_write_failing_on_the_recorders_thread_is_reported() {
        let Ok(mut rec) = Recorder::create(Path::new("/dev/full")) else {
            return; // no /dev/full on this system
        };
        let text = "x".repeat(1000);
        let mut failed = false;
        for k in 0..20_000 {
            if rec.json("/notes", k as f64, &serde_json::json!({ "k": k, "text": text })).is_err() {
                failed = true;
                break;
            }
        }
        let finished = rec.finish();
        assert!(failed || finished.is_err(), "writing to /dev/full succeeded");
        if let Err(e) = finished {
            assert!(e.to_string().contains("/dev/full"), "{e}");
        }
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
