//! `--live`: the cell's live view for `recell demo` and `recell ros`
//! (`recell-live`: Foxglove's WebSocket protocol on loopback). The server
//! needs a build with `--features live`; without it, `--live` is refused
//! with the command that builds it.

use clap::Args;
use recell_cell::{Cell, CellOutput, CellRuntime, Event};
use recell_live::LiveError;
use serde_json::Value;

use crate::output::bad_input;

/// The live view's arguments, shared by `recell demo` and `recell ros`.
#[derive(Debug, Clone, Args)]
pub struct LiveArgs {
    /// Serve the cell's state while it runs with the Foxglove WebSocket
    /// protocol on ADDR (default 127.0.0.1:8765): open it in Foxglove as a
    /// "Foxglove WebSocket" connection. Loopback only, unless
    /// --live-allow-remote. Needs a build with `--features live`.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = recell_live::DEFAULT_ADDRESS)]
    pub live: Option<String>,
    /// Let --live serve on a non-loopback address. The protocol has no
    /// authentication or encryption: anyone who reaches the address sees
    /// the cell.
    #[arg(long, requires = "live")]
    pub live_allow_remote: bool,
}

/// A live-view error as the CLI reports it: a bad address or rate is bad
/// input (exit 2), a server that fails is a failure while running.
pub fn live_error(e: LiveError) -> anyhow::Error {
    match e {
        LiveError::Server { .. } => anyhow::Error::new(e),
        other => bad_input(other.to_string()),
    }
}

/// The live view of one run: the feed the driver calls after each tick,
/// and the server.
#[cfg(feature = "live")]
pub struct LiveView {
    feed: recell_live::LiveFeed,
    server: recell_live::server::LiveServer,
}

/// Without the `live` feature no live view can start: the type has no value.
#[cfg(not(feature = "live"))]
pub enum LiveView {}

/// Snapshots the feed holds before it drops them.
#[cfg(feature = "live")]
const FEED_CAPACITY: usize = 64;

/// Starts the live view that `args` asks for, with a scene every
/// `period_s` of the cell's time; None without `--live`.
pub fn start(args: &LiveArgs, cell: &Cell, period_s: f64) -> anyhow::Result<Option<LiveView>> {
    let Some(text) = &args.live else { return Ok(None) };
    let address = recell_live::live_address(text, args.live_allow_remote).map_err(live_error)?;
    #[cfg(feature = "live")]
    {
        let (feed, snapshots) = recell_live::LiveFeed::channel(period_s, FEED_CAPACITY);
        let tf_static = recell_cell::ros_outputs::tf_static(cell, 0.0);
        let server = recell_live::server::LiveServer::start(address, &tf_static, snapshots).map_err(live_error)?;
        eprintln!("live: serving the cell on {} (Foxglove: open connection, Foxglove WebSocket)", server.url());
        Ok(Some(LiveView { feed, server }))
    }
    #[cfg(not(feature = "live"))]
    {
        let _ = (cell, period_s, address);
        Err(bad_input(
            "--live: this recell was built without the live view; build it with \
             `cargo build --release -p recell-cli --features live`",
        ))
    }
}

#[cfg(feature = "live")]
impl LiveView {
    /// After a tick: the runtime, the tick's commands and its new events.
    pub fn observe(&mut self, runtime: &CellRuntime, out: &CellOutput, events: &[Event]) {
        self.feed.observe(runtime, out, events);
    }

    /// Waits until a viewer subscribes to the events, at most
    /// `timeout_s`; whether one did.
    pub fn wait_for_viewer(&self, timeout_s: f64) -> bool {
        self.server.wait_for_viewer(std::time::Duration::from_secs_f64(timeout_s))
    }

    /// The address served, as a viewer opens it.
    pub fn url(&self) -> String {
        self.server.url()
    }

    /// Ends the live view; its JSON (the address served and the counts).
    pub fn finish(self) -> anyhow::Result<Value> {
        let address = self.server.address();
        let url = self.server.url();
        let (published, fed) = self.server.finish(self.feed).map_err(live_error)?;
        Ok(serde_json::json!({
            "address": address.to_string(),
            "url": url,
            "scenes_sent": fed.scenes_sent,
            "scenes_dropped": fed.scenes_dropped,
            "events_sent": fed.events_sent,
            "events_dropped": fed.events_dropped,
            "scenes_published": published.scenes,
            "events_published": published.events,
        }))
    }
}

#[cfg(not(feature = "live"))]
impl LiveView {
    /// After a tick (no live view without the feature).
    pub fn observe(&mut self, _runtime: &CellRuntime, _out: &CellOutput, _events: &[Event]) {
        match *self {}
    }

    /// Waits for a viewer (no live view without the feature).
    pub fn wait_for_viewer(&self, _timeout_s: f64) -> bool {
        match *self {}
    }

    /// The address served (no live view without the feature).
    pub fn url(&self) -> String {
        match *self {}
    }

    /// Ends the live view (no live view without the feature).
    pub fn finish(self) -> anyhow::Result<Value> {
        match self {}
    }
}
