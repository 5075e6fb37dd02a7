//! Output for people and for scripts, and the exit-code classification.

use std::fmt;
use std::io::Write;

use serde::Serialize;

/// Marks an error as the user's input being wrong (exit code 2).
#[derive(Debug)]
pub struct BadInput(pub String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// An error that names bad input (exit code 2).
pub fn bad_input(message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(BadInput(message.into()))
}

/// Where results go: a JSON document or human-readable text on stdout.
pub struct Output {
    json: bool,
}

impl Output {
    /// Output in JSON (`--json`) or text.
    pub fn new(json: bool) -> Self {
        Self { json }
    }

    /// Prints `value` as JSON, or the text made by `text`. A reader that
    /// closed the pipe early (`recell … | head`) is not an error.
    pub fn emit<T: Serialize>(&self, value: &T, text: impl FnOnce() -> String) -> anyhow::Result<()> {
        let body = if self.json { serde_json::to_string_pretty(value)? + "\n" } else { text() };
        let mut stdout = std::io::stdout().lock();
        match stdout.write_all(body.as_bytes()).and_then(|()| stdout.flush()) {
            Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
            _ => Ok(()),
        }
    }

    /// A progress or status line on stderr, suppressed in JSON mode.
    pub fn status(&self, line: &str) {
        if !self.json {
            eprintln!("{line}");
        }
    }
}
