//! Errors of loading and checking a planning instance.

use thiserror::Error;

/// Everything that can be wrong with task tables, cell files and instances.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlanError {
    /// A file could not be read.
    #[error("{path}: {message}")]
    Io {
        /// File being read.
        path: String,
        /// What the operating system said.
        message: String,
    },
    /// A file could not be parsed: wrong column type, missing column, bad syntax.
    #[error("{source_name}{}: {message}", location(*row, field.as_deref()))]
    Parse {
        /// File (or description of the source) being parsed.
        source_name: String,
        /// Data row (1-based, the header is row 1 in spreadsheets and CSV).
        row: Option<usize>,
        /// Column or field name.
        field: Option<String>,
        /// What was expected.
        message: String,
    },
    /// Two items of the same kind share an id.
    #[error("duplicate {what} id `{id}`")]
    DuplicateId {
        /// "task", "zone", "agent".
        what: &'static str,
        /// The repeated id.
        id: String,
    },
    /// A reference names an item that does not exist.
    #[error("{referrer}: unknown {what} `{id}`")]
    UnknownId {
        /// "zone", "predecessor", "start zone", ...
        what: &'static str,
        /// The unknown id.
        id: String,
        /// Who refers to it ("task D3", "agent robot").
        referrer: String,
    },
    /// The precedence relation has a cycle; the ids along it, first repeated at the end.
    #[error("precedence cycle: {}", cycle.join(" -> "))]
    Cycle {
        /// Task ids along the cycle, e.g. `[D3, D5, D3]`.
        cycle: Vec<String>,
    },
    /// No agent of the cell has a duration for this task.
    #[error("task {task}: no agent can do it (durations for: {kinds}; agents in the cell: {agents})")]
    NoCapableAgent {
        /// Task id.
        task: String,
        /// Kinds with a duration, e.g. "robot".
        kinds: String,
        /// Kinds present in the cell.
        agents: String,
    },
    /// A zone used for travel has no coordinates and no travel-time matrix covers it.
    #[error("zone {zone}: no coordinates (x_m, y_m) and no travel_time_s row for it")]
    NoCoordinates {
        /// Zone id.
        zone: String,
    },
    /// A number is NaN, infinite or outside its range.
    #[error("{what}: {}: expected {expected}", recell_core::limits::show(*value))]
    BadNumber {
        /// Which field ("task D3 human_s").
        what: String,
        /// The value as given.
        value: f64,
        /// The range, e.g. "a finite number in [0, 1000000] s".
        expected: String,
    },
    /// An error about one item of a file, with where the item is.
    #[error("{file}{}: {source}", location(*row, field.as_deref()))]
    At {
        /// The file.
        file: String,
        /// Row (CSV, spreadsheet) or line (TOML) of the item.
        row: Option<usize>,
        /// Column or field.
        field: Option<String>,
        /// What is wrong.
        source: Box<PlanError>,
    },
    /// The instance is empty or otherwise unusable.
    #[error("{0}")]
    Invalid(String),
}

fn location(row: Option<usize>, field: Option<&str>) -> String {
    match (row, field) {
        (Some(r), Some(f)) => format!(" row {r}, column {f}"),
        (Some(r), None) => format!(" row {r}"),
        (None, Some(f)) => format!(" field {f}"),
        (None, None) => String::new(),
    }
}
