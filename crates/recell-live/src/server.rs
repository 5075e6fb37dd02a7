//! The live view's server: Foxglove's WebSocket server (the `foxglove`
//! SDK) on its own threads, publishing what the feed hands over.
//!
//! Channels, as a Foxglove client sees them advertised:
//!
//! | topic | encoding, schema | what |
//! |---|---|---|
//! | `/tf`, `/tf_static` | `cdr`, `ros2msg` `tf2_msgs/msg/TFMessage` | the robot's frames and the operator's capsules; the fixed frames, again every second for viewers that join late |
//! | `/diagnostics` | `cdr`, `ros2msg` `diagnostic_msgs/msg/DiagnosticArray` | the supervisors' state and the reason of the last stop |
//! | `/recell/safety_markers` | `cdr`, `ros2msg` `visualization_msgs/msg/MarkerArray` | the robot's spheres, the operator's capsules, the SSM protective distance, the verdict |
//! | `/recell/live` | `json`, `jsonschema` `recell.LiveValues` | the plot values ([`LiveValues`](crate::LiveValues)) |
//! | `/recell/events` | `protobuf`, `foxglove.Log` | the events, one line each |
//!
//! Every message's log time is its stamp on the cell's clock, so that the
//! 3D panel finds the transforms at the markers' time.

use std::net::{IpAddr, SocketAddr};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use foxglove::schemas::log::Level;
use foxglove::schemas::{Log, Timestamp};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Channel, Context, PartialMetadata, RawChannel, Schema, WebSocketServerHandle};
use recell_cell::log::topics as ros_topics;
use recell_msgs::{DiagnosticArray, MarkerArray, RosDefinition, TFMessage};
use serde::Serialize;

use crate::feed::{FeedStats, LiveFeed};
use crate::snapshot::{EventLevel, LiveValues, Snapshot, event_level, event_text};
use crate::{LiveError, topics};

/// How often the fixed frames go out again, and how long the server waits
/// for a snapshot before it does.
pub const STATIC_EVERY: Duration = Duration::from_secs(1);
/// How long the server keeps serving connected viewers after the run, so
/// that what is queued for them reaches them.
pub const LINGER: Duration = Duration::from_secs(1);
/// Messages queued for each viewer before the oldest are dropped.
pub const BACKLOG: usize = 4096;

/// What the server published.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ServerStats {
    /// Scenes published.
    pub scenes: u64,
    /// Events published.
    pub events: u64,
}

/// The channels of the live view.
struct Channels {
    tf: Arc<RawChannel>,
    tf_static: Arc<RawChannel>,
    diagnostics: Arc<RawChannel>,
    markers: Arc<RawChannel>,
    values: Arc<RawChannel>,
    events: Channel<Log>,
}

fn ros_channel<M: RosDefinition>(ctx: &Arc<Context>, topic: &str) -> Result<Arc<RawChannel>, foxglove::FoxgloveError> {
    let schema = Schema::new(M::type_name(), "ros2msg", M::DEFINITION.ros2msg().into_bytes());
    ctx.channel_builder(topic).message_encoding("cdr").schema(schema).build_raw()
}

impl Channels {
    fn new(ctx: &Arc<Context>) -> Result<Self, foxglove::FoxgloveError> {
        let values_schema = serde_json::to_vec(&LiveValues::json_schema()).unwrap_or_default();
        Ok(Self {
            tf: ros_channel::<TFMessage>(ctx, ros_topics::TF)?,
            tf_static: ros_channel::<TFMessage>(ctx, ros_topics::TF_STATIC)?,
            diagnostics: ros_channel::<DiagnosticArray>(ctx, ros_topics::DIAGNOSTICS)?,
            markers: ros_channel::<MarkerArray>(ctx, ros_topics::SAFETY_MARKERS)?,
            values: ctx
                .channel_builder(topics::VALUES)
                .message_encoding("json")
                .schema(Schema::new(LiveValues::SCHEMA_NAME, "jsonschema", values_schema))
                .build_raw()?,
            events: ctx.channel_builder(topics::EVENTS).build::<Log>(),
        })
    }
}

/// A message in CDR as rosbag2 and DDS carry it (little-endian
/// encapsulation header first).
fn cdr<M: Serialize>(message: &M) -> Result<Vec<u8>, String> {
    let mut out = recell_io::rosbag::CDR_LE_HEADER.to_vec();
    out.extend(cdr_encoding::to_vec::<M, byteorder::LittleEndian>(message).map_err(|e| e.to_string())?);
    Ok(out)
}

/// Nanoseconds of a time on the cell's clock (negative and non-finite: 0).
fn nanos(t_s: f64) -> u64 {
    if t_s.is_finite() { (t_s.max(0.0) * 1e9).round() as u64 } else { 0 }
}

fn level(level: EventLevel) -> Level {
    match level {
        EventLevel::Info => Level::Info,
        EventLevel::Warning => Level::Warning,
        EventLevel::Error => Level::Error,
    }
}

/// Watches the viewers' subscriptions to the events.
#[derive(Default)]
struct Watch {
    event_subscribers: Mutex<usize>,
    changed: Condvar,
}

impl ServerListener for Watch {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        if channel.topic() == topics::EVENTS
            && let Ok(mut n) = self.event_subscribers.lock()
        {
            *n += 1;
            self.changed.notify_all();
        }
    }

    fn on_unsubscribe(&self, _client: Client, channel: ChannelView) {
        if channel.topic() == topics::EVENTS
            && let Ok(mut n) = self.event_subscribers.lock()
        {
            *n = n.saturating_sub(1);
        }
    }
}

/// The running server (see the module's documentation).
pub struct LiveServer {
    address: SocketAddr,
    handle: WebSocketServerHandle,
    thread: JoinHandle<Result<ServerStats, String>>,
    watch: Arc<Watch>,
    // The server and the channels hold their context weakly: it lives as
    // long as the server.
    context: Arc<Context>,
}

impl LiveServer {
    /// Starts serving on `address` (checked by [`crate::live_address`];
    /// port 0 picks a free one) what arrives on `snapshots`, with the
    /// fixed frames `tf_static`.
    pub fn start(address: SocketAddr, tf_static: &TFMessage, snapshots: Receiver<Snapshot>) -> Result<Self, LiveError> {
        let fail = |reason: String| LiveError::Server { address, reason };
        let ctx = Context::new();
        let channels = Channels::new(&ctx).map_err(|e| fail(e.to_string()))?;
        let static_bytes = cdr(tf_static).map_err(|e| fail(format!("{}: {e}", ros_topics::TF_STATIC)))?;
        let watch = Arc::new(Watch::default());
        let host = match address.ip() {
            IpAddr::V4(ip) => ip.to_string(),
            IpAddr::V6(ip) => format!("[{ip}]"),
        };
        let handle = ctx
            .websocket_server()
            .name("recell")
            .bind(host, address.port())
            .message_backlog_size(BACKLOG)
            .listener(watch.clone())
            .start_blocking()
            .map_err(|e| fail(e.to_string()))?;
        let address = SocketAddr::new(address.ip(), handle.port());
        let thread = std::thread::Builder::new()
            .name("recell-live".into())
            .spawn(move || serve(&channels, &static_bytes, &snapshots))
            .map_err(|e| fail(format!("starting the publishing thread: {e}")))?;
        Ok(Self { address, handle, thread, watch, context: ctx })
    }

    /// The address served (with the port picked for port 0).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// The address as a viewer opens it (`ws://127.0.0.1:8765`).
    pub fn url(&self) -> String {
        format!("ws://{}", self.address)
    }

    /// Waits until a viewer subscribes to the events (so that it misses
    /// none), at most `timeout`; whether one did.
    pub fn wait_for_viewer(&self, timeout: Duration) -> bool {
        let Ok(n) = self.watch.event_subscribers.lock() else { return false };
        match self.watch.changed.wait_timeout_while(n, timeout, |n| *n == 0) {
            Ok((n, _)) => *n > 0,
            Err(_) => false,
        }
    }

    /// Ends the live view after the run: closes `feed` (its waiting events
    /// go out), lets the server publish what it holds, serves connected viewers [`LINGER`] longer,
    /// and stops.
    pub fn finish(self, feed: LiveFeed) -> Result<(ServerStats, FeedStats), LiveError> {
        let address = self.address;
        let feed_stats = feed.close();
        let published = self.thread.join();
        if self.handle.client_count() > 0 {
            std::thread::sleep(LINGER);
        }
        self.handle.stop().wait_blocking();
        drop(self.context);
        match published {
            Ok(Ok(stats)) => Ok((stats, feed_stats)),
            Ok(Err(reason)) => Err(LiveError::Server { address, reason }),
            Err(_) => Err(LiveError::Server { address, reason: "the publishing thread panicked".into() }),
        }
    }
}

/// The publishing thread: every snapshot until the feed closes, the fixed
/// frames every [`STATIC_EVERY`].
fn serve(channels: &Channels, static_bytes: &[u8], snapshots: &Receiver<Snapshot>) -> Result<ServerStats, String> {
    let mut stats = ServerStats::default();
    let mut last_static: Option<Instant> = None;
    let mut now_ns = 0;
    loop {
        if last_static.is_none_or(|at| at.elapsed() >= STATIC_EVERY) {
            channels.tf_static.log_with_meta(static_bytes, PartialMetadata { log_time: Some(now_ns) });
            last_static = Some(Instant::now());
        }
        match snapshots.recv_timeout(STATIC_EVERY) {
            Ok(snapshot) => now_ns = publish(channels, &snapshot, &mut stats)?.max(now_ns),
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return Ok(stats),
        }
    }
}

/// Publishes one snapshot; the latest cell time in it, ns.
fn publish(channels: &Channels, snapshot: &Snapshot, stats: &mut ServerStats) -> Result<u64, String> {
    let mut latest_ns = 0;
    for e in &snapshot.events {
        let ns = nanos(e.t_s);
        latest_ns = latest_ns.max(ns);
        let stamp = Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32);
        let log = Log {
            timestamp: Some(stamp),
            level: level(event_level(e)) as i32,
            message: event_text(e),
            name: "recell".into(),
            file: String::new(),
            line: 0,
        };
        channels.events.log_with_meta(&log, PartialMetadata { log_time: Some(ns) });
        stats.events += 1;
    }
    if let Some(scene) = &snapshot.scene {
        let ns = nanos(scene.t_s());
        latest_ns = latest_ns.max(ns);
        let meta = PartialMetadata { log_time: Some(ns) };
        let o = &scene.outputs;
        let encoded = |topic: &str, bytes: Result<Vec<u8>, String>| bytes.map_err(|e| format!("{topic}: {e}"));
        channels.tf.log_with_meta(&encoded(ros_topics::TF, cdr(&o.tf))?, meta);
        channels.diagnostics.log_with_meta(&encoded(ros_topics::DIAGNOSTICS, cdr(&o.diagnostics))?, meta);
        channels.markers.log_with_meta(&encoded(ros_topics::SAFETY_MARKERS, cdr(&o.markers))?, meta);
        let values = serde_json::to_vec(&scene.values).map_err(|e| format!("{}: {e}", topics::VALUES))?;
        channels.values.log_with_meta(&values, meta);
        stats.scenes += 1;
    }
    Ok(latest_ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_times_become_nanoseconds() {
        assert_eq!(nanos(1.5), 1_500_000_000);
        assert_eq!(nanos(-2.0), 0);
        assert_eq!(nanos(f64::NAN), 0);
        assert_eq!(nanos(0.010_000_000_4), 10_000_000);
    }

    #[test]
    fn ros_messages_are_cdr_with_the_encapsulation_header() {
        let bytes = cdr(&TFMessage { transforms: Vec::new() }).unwrap();
        // Header, then the sequence length 0.
        assert_eq!(bytes, [0, 1, 0, 0, 0, 0, 0, 0]);
    }
}
