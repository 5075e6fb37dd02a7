//! The outputs any ROS user expects, on the wire: `/tf`, `/tf_static`
//! (transient local, so that a late RViz still gets the fixed frames),
//! `/diagnostics` and the safety markers (`/recell/safety_markers`), built by
//! [`recell_cell::ros_outputs`] from the runtime's state, the same builder
//! the recorder uses.

use std::time::{Duration, Instant};

use recell_cell::ros_outputs::RosOutputs;
use ros2_client::dds::{Node, Publisher};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{MessageTypeName, QosProfile};

use crate::bridge::{BridgeError, setup, topic_name};
use crate::msg::{DiagnosticArray, MarkerArray, RosMessage, TFMessage, Time};

/// Topic of the safety markers.
pub const SAFETY_MARKERS_TOPIC: &str = "/recell/safety_markers";

/// The publishers of the cell's state.
pub struct OutputPublishers {
    tf: Publisher<TFMessage>,
    tf_static: Publisher<TFMessage>,
    diagnostics: Publisher<DiagnosticArray>,
    markers: Publisher<MarkerArray>,
    period: Duration,
    last: Option<Instant>,
}

fn qos(depth: usize, transient_local: bool) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(if transient_local { Durability::TransientLocal } else { Durability::Volatile })
        .history(History::KeepLast { depth })
}

fn publisher<M: RosMessage + serde::Serialize>(
    node: &mut Node,
    name: &str,
    qos: &QosProfile,
) -> Result<Publisher<M>, BridgeError> {
    let topic = node.create_topic(&topic_name(name)?, MessageTypeName::new(M::PACKAGE, M::NAME), qos).map_err(setup)?;
    node.create_publisher(&topic, Some(qos.clone())).map_err(setup)
}

impl OutputPublishers {
    /// The four publishers on `node`, sending at most `rate_hz` times a
    /// second (`/tf` keeps the last 100 like tf2's broadcaster; `/tf_static`
    /// is transient local with depth 1 like tf2's static broadcaster).
    pub fn new(node: &mut Node, rate_hz: f64) -> Result<Self, BridgeError> {
        Ok(Self {
            tf: publisher(node, "/tf", &qos(100, false))?,
            tf_static: publisher(node, "/tf_static", &qos(1, true))?,
            diagnostics: publisher(node, "/diagnostics", &qos(10, false))?,
            markers: publisher(node, SAFETY_MARKERS_TOPIC, &qos(10, false))?,
            period: Duration::from_secs_f64(1.0 / rate_hz.clamp(0.1, 1000.0)),
            last: None,
        })
    }

    /// Publishes the fixed frames once (late subscribers get them too).
    pub fn publish_static(&self, tf_static: TFMessage) -> Result<(), BridgeError> {
        self.tf_static
            .publish(tf_static)
            .map_err(|e| BridgeError::Publish { topic: "/tf_static".into(), reason: format!("{e:?}") })
    }

    /// Whether the next state is due at `now` (the rate given to [`Self::new`]).
    pub fn due(&self, now: Instant) -> bool {
        self.last.is_none_or(|last| now.saturating_duration_since(last) >= self.period)
    }

    /// Publishes `outputs` and notes the time.
    pub fn publish(&mut self, outputs: RosOutputs, now: Instant) -> Result<(), BridgeError> {
        self.last = Some(now);
        fn fail(topic: &str, e: impl std::fmt::Debug) -> BridgeError {
            BridgeError::Publish { topic: topic.into(), reason: format!("{e:?}") }
        }
        self.tf.publish(outputs.tf).map_err(|e| fail("/tf", e))?;
        self.diagnostics.publish(outputs.diagnostics).map_err(|e| fail("/diagnostics", e))?;
        self.markers.publish(outputs.markers).map_err(|e| fail(SAFETY_MARKERS_TOPIC, e))
    }
}

/// Adds `offset_ns` to a stamp (the runtime's clock starts at the run's
/// start; ROS tools expect the wall clock's epoch).
pub fn shift(stamp: &mut Time, offset_ns: i64) {
    let ns = i64::from(stamp.sec) * 1_000_000_000 + i64::from(stamp.nanosec) + offset_ns;
    let sec = ns.div_euclid(1_000_000_000);
    *stamp = Time {
        sec: sec.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
        nanosec: ns.rem_euclid(1_000_000_000) as u32,
    };
}

/// Moves every stamp of `outputs` by `offset_ns`.
pub fn shift_outputs(outputs: &mut RosOutputs, offset_ns: i64) {
    for t in &mut outputs.tf.transforms {
        shift(&mut t.header.stamp, offset_ns);
    }
    shift(&mut outputs.diagnostics.header.stamp, offset_ns);
    for m in &mut outputs.markers.markers {
        shift(&mut m.header.stamp, offset_ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_move_to_the_nanosecond() {
        let mut t = Time { sec: 2, nanosec: 900_000_000 };
        shift(&mut t, 1_700_000_000_200_000_000);
        assert_eq!(t, Time { sec: 1_700_000_003, nanosec: 100_000_000 });
        shift(&mut t, -1_700_000_003_100_000_001);
        assert_eq!(t, Time { sec: -1, nanosec: 999_999_999 });
    }
}
