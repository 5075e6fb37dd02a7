//! What makes an MCAP recording a rosbag2 bag: the CDR encapsulation header,
//! the QoS profiles a player republishes with, and the bag directory's
//! `metadata.yaml` (rosbag2's format version 9, ROS 2 Jazzy's), which
//! `ros2 bag play DIR`, `ros2 bag info DIR` and the `rosbags` reader open.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::recording::RecordingError;

/// The encapsulation header of a little-endian plain-CDR message
/// (representation `CDR_LE`, options 0), before the CDR body.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A topic's QoS as a bag records it (`offered_qos_profiles`): what a
/// player offers when it republishes the topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Reliable (else best effort).
    pub reliable: bool,
    /// Transient local: late subscribers get the last samples (`/tf_static`).
    pub transient_local: bool,
    /// Keep-last depth.
    pub depth: u32,
}

impl Qos {
    /// ROS 2's default profile: reliable, volatile, keep last 10.
    pub const DEFAULT: Qos = Qos { reliable: true, transient_local: false, depth: 10 };
    /// A latched topic (`/tf_static`): reliable, transient local, keep last 1.
    pub const LATCHED: Qos = Qos { reliable: true, transient_local: true, depth: 1 };
}

/// One topic of a recording: what `metadata.yaml` lists.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicSummary {
    /// Topic name.
    pub name: String,
    /// Message type (`tf2_msgs/msg/TFMessage`; the schema name of a JSON channel).
    pub type_name: String,
    /// Message encoding (`cdr`, `json`).
    pub encoding: String,
    /// The QoS it is offered with.
    pub qos: Qos,
    /// Messages written.
    pub message_count: u64,
    /// Log time of the first message, ns (`u64::MAX` when none).
    pub first_ns: u64,
    /// Log time of the last message, ns.
    pub last_ns: u64,
}

/// ROS 2's "infinite" duration as rmw writes it in a bag (`sec`, `nsec`).
const INFINITE: (u64, u64) = (9_223_372_036, 854_775_807);

/// A list of QoS profiles in rosbag2's version-9 YAML (also what a channel's
/// `offered_qos_profiles` metadata holds), indented by `indent` spaces.
fn qos_list(profiles: &[Qos], indent: usize) -> String {
    let pad = " ".repeat(indent);
    let mut out = String::new();
    let duration =
        |name: &str| format!("{pad}  {name}:\n{pad}    sec: {}\n{pad}    nsec: {}\n", INFINITE.0, INFINITE.1);
    for q in profiles {
        let _ = write!(
            out,
            "{pad}- history: keep_last\n{pad}  depth: {}\n{pad}  reliability: {}\n{pad}  durability: {}\n",
            q.depth,
            if q.reliable { "reliable" } else { "best_effort" },
            if q.transient_local { "transient_local" } else { "volatile" },
        );
        out.push_str(&duration("deadline"));
        out.push_str(&duration("lifespan"));
        let _ = writeln!(out, "{pad}  liveliness: automatic");
        out.push_str(&duration("liveliness_lease_duration"));
        let _ = writeln!(out, "{pad}  avoid_ros_namespace_conventions: false");
    }
    out
}

/// The QoS profiles as a channel's `offered_qos_profiles` metadata value.
pub fn qos_yaml(profiles: &[Qos]) -> String {
    qos_list(profiles, 0)
}

/// A YAML double-quoted string.
fn quoted(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
}

/// The `metadata.yaml` of a bag holding `file` with `topics`.
pub fn metadata_yaml(file: &str, topics: &[TopicSummary]) -> String {
    let count: u64 = topics.iter().map(|t| t.message_count).sum();
    let start = topics.iter().filter(|t| t.message_count > 0).map(|t| t.first_ns).min().unwrap_or(0);
    let end = topics.iter().filter(|t| t.message_count > 0).map(|t| t.last_ns).max().unwrap_or(0);
    let duration = end.saturating_sub(start);
    let mut y = String::new();
    y.push_str("rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n");
    let _ = write!(y, "  duration:\n    nanoseconds: {duration}\n");
    let _ = write!(y, "  starting_time:\n    nanoseconds_since_epoch: {start}\n");
    let _ = writeln!(y, "  message_count: {count}");
    y.push_str("  topics_with_message_count:\n");
    for t in topics {
        let _ = write!(
            y,
            "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: {}\n",
            quoted(&t.name),
            quoted(&t.type_name),
            quoted(&t.encoding)
        );
        y.push_str("        offered_qos_profiles:\n");
        y.push_str(&qos_list(&[t.qos], 10));
        y.push_str("        type_description_hash: \"\"\n");
        let _ = writeln!(y, "      message_count: {}", t.message_count);
    }
    y.push_str("  compression_format: \"\"\n  compression_mode: \"\"\n");
    let _ = write!(y, "  relative_file_paths:\n    - {}\n", quoted(file));
    let _ = write!(
        y,
        "  files:\n    - path: {}\n      starting_time:\n        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {duration}\n      message_count: {count}\n",
        quoted(file)
    );
    y.push_str("  custom_data: ~\n  ros_distro: jazzy\n");
    y
}

/// Writes `dir/metadata.yaml` for the bag file `file` in it.
pub fn write_metadata(dir: &Path, file: &str, topics: &[TopicSummary]) -> Result<(), RecordingError> {
    let path = dir.join("metadata.yaml");
    std::fs::write(&path, metadata_yaml(file, topics))
        .map_err(|source| RecordingError::Io { path: path.display().to_string(), source })
}

/// The MCAP files of a bag directory, in name order.
pub fn bag_files(dir: &Path) -> Result<Vec<PathBuf>, RecordingError> {
    let io = |source| RecordingError::Io { path: dir.display().to_string(), source };
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(RecordingError::Read {
            path: dir.display().to_string(),
            message: "a directory without MCAP files: not a bag".into(),
        });
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_lists_every_topic_with_its_count_and_the_span() {
        let topics = vec![
            TopicSummary {
                name: "/tf".into(),
                type_name: "tf2_msgs/msg/TFMessage".into(),
                encoding: "cdr".into(),
                qos: Qos::DEFAULT,
                message_count: 3,
                first_ns: 1_000,
                last_ns: 5_000,
            },
            TopicSummary {
                name: "/tf_static".into(),
                type_name: "tf2_msgs/msg/TFMessage".into(),
                encoding: "cdr".into(),
                qos: Qos::LATCHED,
                message_count: 1,
                first_ns: 0,
                last_ns: 0,
            },
        ];
        let y = metadata_yaml("run_0.mcap", &topics);
        assert!(y.contains("  message_count: 4\n"), "{y}");
        assert!(y.contains("nanoseconds: 5000\n") && y.contains("nanoseconds_since_epoch: 0\n"), "{y}");
        assert!(y.contains("durability: transient_local") && y.contains("durability: volatile"), "{y}");
        assert!(y.contains("name: \"/tf_static\"") && y.contains("- \"run_0.mcap\""), "{y}");
        assert_eq!(y.matches("- topic_metadata:").count(), 2);
    }
}
