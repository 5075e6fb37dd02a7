//! The bundled Chevrolet Bolt 2017 instance (Table 2.2 extended; see
//! `data/README.md` for every assumption).

use crate::io::{cell_from_toml_str, tasks_from_csv_str};
use crate::model::{CellSpec, Instance, TaskSpec};

/// Table 2.2 as published: step, items, kind, count, description, NA, TAA.
pub const BOLT_STEPS_CSV: &str = include_str!("../data/chevy_bolt_2017_steps.csv");
/// The unit times per operation the durations derive from.
pub const UNIT_TIMES_CSV: &str = include_str!("../data/unit_times.csv");
/// The bundled task table (Table 2.2 + zone, operation, precedence, tools, durations).
pub const BOLT_TASKS_CSV: &str = include_str!("../data/chevy_bolt_2017_tasks.csv");
/// The bundled cell: zones with coordinates, one operator, one robot.
pub const BOLT_CELL_TOML: &str = include_str!("../data/bolt_cell.toml");
/// The bundled task table as a spreadsheet (the same rows as the CSV).
pub const BOLT_TASKS_XLSX: &[u8] = include_bytes!("../data/chevy_bolt_2017_tasks.xlsx");

/// The bundled task table.
pub fn bolt_tasks() -> Vec<TaskSpec> {
    tasks_from_csv_str("bundled chevy_bolt_2017_tasks.csv", BOLT_TASKS_CSV).expect("bundled task table parses")
}

/// The bundled cell.
pub fn bolt_cell() -> CellSpec {
    cell_from_toml_str("bundled bolt_cell.toml", BOLT_CELL_TOML).expect("bundled cell parses")
}

/// The bundled instance: 46 tasks, one operator, one robot.
pub fn bolt() -> Instance {
    Instance::new(&bolt_tasks(), &bolt_cell()).expect("bundled instance is valid")
}
