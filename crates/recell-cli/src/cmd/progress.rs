//! The progress bar of long jobs (on stderr, hidden when it is not a terminal).

use std::sync::atomic::{AtomicU64, Ordering};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar of `len` steps named `what` (`runs`, `cell runs`), redrawn every
/// `every` steps (the counter itself is one atomic add per step).
pub struct Ticker {
    bar: ProgressBar,
    done: AtomicU64,
    every: u64,
}

impl Ticker {
    /// A new bar.
    pub fn new(len: u64, what: &str, every: u64) -> Self {
        let bar = ProgressBar::new(len);
        if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            bar.set_draw_target(ProgressDrawTarget::hidden());
        }
        bar.set_style(
            ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {what}, {{per_sec}}, eta {{eta}}"))
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Self { bar, done: AtomicU64::new(0), every: every.max(1) }
    }

    /// One step done (from any thread).
    pub fn tick(&self) {
        let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if n.is_multiple_of(self.every) {
            self.bar.set_position(n);
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
