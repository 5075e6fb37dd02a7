//! The driver's side of the live view: after each tick, a snapshot when one
//! is due, offered to a bounded channel that never blocks.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};

use recell_cell::{CellOutput, CellRuntime, Event};
use serde::Serialize;

use crate::snapshot::{Scene, Snapshot};

/// Events kept while the channel is full; beyond, the oldest are dropped.
pub const MAX_PENDING_EVENTS: usize = 4096;

/// What the feed sent and dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct FeedStats {
    /// Scenes handed to the server.
    pub scenes_sent: u64,
    /// Scenes dropped because the channel was full (or the server gone).
    pub scenes_dropped: u64,
    /// Events handed to the server.
    pub events_sent: u64,
    /// Events dropped (more than [`MAX_PENDING_EVENTS`] waiting).
    pub events_dropped: u64,
}

/// Builds the live view's snapshots from the runtime after each tick and
/// offers them to the server without ever waiting: a scene every
/// `period_s` of the cell's time (from the first tick on), the events as
/// they come. A full channel drops the scene and keeps the events for the
/// next snapshot.
pub struct LiveFeed {
    tx: SyncSender<Snapshot>,
    period_s: f64,
    next_s: f64,
    aligned: bool,
    pending: Vec<Event>,
    stats: FeedStats,
}

impl LiveFeed {
    /// A feed with a scene every `period_s` (clamped to at least 1 ms) and
    /// room for `capacity` snapshots (at least one), and the server's end.
    pub fn channel(period_s: f64, capacity: usize) -> (Self, Receiver<Snapshot>) {
        let (tx, rx) = sync_channel(capacity.max(1));
        let period_s = if period_s.is_finite() { period_s.max(1e-3) } else { 1.0 };
        let feed = Self {
            tx,
            period_s,
            next_s: f64::NEG_INFINITY,
            aligned: false,
            pending: Vec::new(),
            stats: FeedStats::default(),
        };
        (feed, rx)
    }

    /// After a tick that commanded `out`: `events` are the events that tick
    /// logged ([`CellRuntime::take_new_events`]). Builds the scene from
    /// [`CellRuntime::state`] only when one is due.
    pub fn observe(&mut self, runtime: &CellRuntime, out: &CellOutput, events: &[Event]) {
        let t = runtime.metrics().sim_time_s;
        for e in events {
            if self.pending.len() == MAX_PENDING_EVENTS {
                self.pending.remove(0);
                self.stats.events_dropped += 1;
            }
            self.pending.push(e.clone());
        }
        // Scenes from the first tick; the grid starts again at the first
        // tick that measured the cell (its first sample), so that the
        // scenes fall on the recorder's instants.
        if !self.aligned && runtime.sampled() {
            self.aligned = true;
            self.next_s = f64::NEG_INFINITY;
        }
        let due = t >= self.next_s;
        if !due && self.pending.is_empty() {
            return;
        }
        let scene = due.then(|| {
            self.next_s = if self.next_s.is_finite() {
                self.next_s + self.period_s * ((t - self.next_s) / self.period_s).floor().max(0.0) + self.period_s
            } else {
                t + self.period_s
            };
            Scene::of(&runtime.state(), out)
        });
        let had_scene = scene.is_some();
        let events = std::mem::take(&mut self.pending);
        let count = events.len() as u64;
        match self.tx.try_send(Snapshot { scene, events }) {
            Ok(()) => {
                self.stats.scenes_sent += u64::from(had_scene);
                self.stats.events_sent += count;
            }
            Err(TrySendError::Full(back) | TrySendError::Disconnected(back)) => {
                self.stats.scenes_dropped += u64::from(had_scene);
                self.pending = back.events;
            }
        }
    }

    /// Ends the feed after the run: the events still waiting are handed
    /// over, waiting for room now that no tick is waiting (unless the
    /// server is gone). The final counts.
    pub fn close(mut self) -> FeedStats {
        let events = std::mem::take(&mut self.pending);
        let count = events.len() as u64;
        if count > 0 {
            match self.tx.send(Snapshot { scene: None, events }) {
                Ok(()) => self.stats.events_sent += count,
                Err(_) => self.stats.events_dropped += count,
            }
        }
        self.stats
    }

    /// What was sent and dropped so far (events still waiting count as
    /// neither).
    pub fn stats(&self) -> FeedStats {
        self.stats
    }

    /// Events still waiting for room in the channel.
    pub fn pending_events(&self) -> usize {
        self.pending.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use recell_cell::{Cell, SimOptions};

    /// Runs the bundled cell's first task, observing its first `ticks`
    /// ticks (`between` after each); the events of those ticks.
    fn run(feed: &mut LiveFeed, ticks: usize, mut between: impl FnMut(usize)) -> Vec<Event> {
        let cell = Cell::bundled().unwrap().with_first_tasks(1).unwrap();
        let schedule = recell_cell::plan(&cell);
        let mut observed = Vec::new();
        let mut n = 0;
        let options = SimOptions::default();
        recell_cell::run::simulate_observed(&cell, &schedule, &options, None, &mut |runtime, out| {
            let events = runtime.take_new_events().to_vec();
            if n < ticks {
                observed.extend(events.iter().cloned());
                feed.observe(runtime, out, &events);
                between(n);
            }
            n += 1;
        })
        .unwrap();
        observed
    }

    #[test]
    fn scenes_come_at_the_period_and_events_in_order() {
        let (mut feed, rx) = LiveFeed::channel(0.5, 100_000);
        let events = run(&mut feed, 1000, |_| {});
        let got: Vec<Snapshot> = rx.try_iter().collect();
        let scenes: Vec<&Scene> = got.iter().filter_map(|s| s.scene.as_ref()).collect();
        // 1000 ticks of 10 ms: a scene at the first tick, then every 0.5 s
        // from the first measured one.
        assert!((19..=21).contains(&scenes.len()), "{}", scenes.len());
        for w in scenes.windows(2).skip(1) {
            let gap = w[1].t_s() - w[0].t_s();
            assert!((gap - 0.5).abs() < 0.011, "{gap}");
        }
        let last = scenes[scenes.len() - 1];
        assert!(last.outputs.tf.transforms.iter().any(|t| t.child_frame_id == "base_link"));
        assert!(last.outputs.markers.markers.iter().any(|m| m.ns == "robot_spheres"));
        assert_eq!(last.outputs.diagnostics.status.len(), 5);
        assert_eq!(last.values.t_s, last.t_s());
        // Every event of the observed ticks, once and in order.
        let sent: Vec<Event> = got.iter().flat_map(|s| s.events.iter().cloned()).collect();
        assert!(!events.is_empty());
        assert_eq!(sent, events);
        let stats = feed.close();
        assert_eq!((stats.scenes_sent, stats.scenes_dropped, stats.events_dropped), (scenes.len() as u64, 0, 0));
        assert_eq!(stats.events_sent as usize, sent.len());
    }

    #[test]
    fn a_full_channel_drops_scenes_but_keeps_the_events() {
        // Room for one snapshot, and nobody reading for the first 600 ticks.
        let (mut feed, rx) = LiveFeed::channel(0.1, 1);
        let mut received = Vec::new();
        let events = run(&mut feed, 2000, |n| {
            if n >= 600 {
                received.extend(rx.try_iter());
            }
        });
        let before_close = feed.stats();
        assert!(before_close.scenes_dropped > 40, "{before_close:?}");
        // The events still waiting go out when the feed closes.
        let reader = std::thread::spawn(move || rx.iter().collect::<Vec<_>>());
        let stats = feed.close();
        received.extend(reader.join().unwrap());
        let sent: Vec<Event> = received.iter().flat_map(|s| s.events.iter().cloned()).collect();
        assert_eq!(sent, events);
        assert_eq!((stats.events_sent as usize, stats.events_dropped), (events.len(), 0));
        let scenes = received.iter().filter(|s| s.scene.is_some()).count() as u64;
        assert_eq!(scenes, stats.scenes_sent);
    }
}
