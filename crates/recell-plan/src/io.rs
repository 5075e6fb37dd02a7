//! File formats: task tables as CSV, XLSX (or any spreadsheet calamine reads)
//! and TOML; the cell as TOML.
//!
//! **Task table columns** (CSV and spreadsheets, first row = header, any
//! order, other columns ignored): `id`, `zone`, `predecessors` (ids separated
//! by `;`, `,` or spaces; empty = none), `human_s` and `human_tool` (empty =
//! humans cannot do it), `robot_s` and `robot_tool` (empty = robots cannot),
//! optional `description`, `na`, `taa`.
//!
//! **Task TOML**: `[[task]]` tables with `id`, `zone`, `predecessors = [..]`,
//! optional `description`, `na`, `taa`, and `human = { duration_s, tool }`,
//! `robot = { duration_s, tool }`.
//!
//! **Cell TOML**: `[[zone]]` (`id`, `x_m`, `y_m`, optional `z_m`),
//! `[[agent]]` (`id`, `kind = "human" | "robot"`, `start_zone`,
//! `speed_m_per_s`, `tool_change_s`), optional `[travel_time_s]` with `zones =
//! [..]` and `time_s = [[..], ..]` (seconds, row = from, column = to).

use std::path::Path;

use serde::Deserialize;

use crate::error::PlanError;
use crate::model::{CellSpec, ModeSpec, TaskSpec};

/// One spreadsheet or CSV cell.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// No value.
    Empty,
    /// Text (CSV cells are always text).
    Text(String),
    /// A number stored as a number (spreadsheets).
    Number(f64),
}

impl Cell {
    fn text(&self) -> String {
        match self {
            Cell::Empty => String::new(),
            Cell::Text(s) => s.trim().to_string(),
            Cell::Number(x) => {
                if x.fract() == 0.0 && x.abs() < 1e15 {
                    format!("{}", *x as i64)
                } else {
                    format!("{x}")
                }
            }
        }
    }
}

/// Builds task specs from a header and rows of cells. `source` names the file
/// in messages; `first_data_row` is the row number of `rows[0]` (2 when the
/// header is row 1).
pub fn tasks_from_rows(
    source: &str,
    header: &[String],
    rows: &[Vec<Cell>],
    first_data_row: usize,
) -> Result<Vec<TaskSpec>, PlanError> {
    located_rows(source, header, rows, first_data_row).map(|t| t.tasks)
}

/// A task table with where each task was read.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskTable {
    /// The file, for messages.
    pub source: String,
    /// The tasks in file order.
    pub tasks: Vec<TaskSpec>,
    /// Row (CSV, spreadsheet) or line (TOML) of each task.
    pub rows: Vec<usize>,
}

fn located_rows(
    source: &str,
    header: &[String],
    rows: &[Vec<Cell>],
    first_data_row: usize,
) -> Result<TaskTable, PlanError> {
    let col = |name: &str| header.iter().position(|h| h.trim().eq_ignore_ascii_case(name));
    let required = |name: &str| {
        col(name).ok_or_else(|| PlanError::Parse {
            source_name: source.to_string(),
            row: Some(1),
            field: Some(name.to_string()),
            message: format!("missing column `{name}` in the header"),
        })
    };
    let c_id = required("id")?;
    let c_zone = required("zone")?;
    let c_pred = required("predecessors")?;
    let c_hs = required("human_s")?;
    let c_ht = required("human_tool")?;
    let c_rs = required("robot_s")?;
    let c_rt = required("robot_tool")?;
    let (c_desc, c_na, c_taa) = (col("description"), col("na"), col("taa"));
    let mut out = Vec::with_capacity(rows.len());
    let mut out_rows = Vec::with_capacity(rows.len());
    for (k, row) in rows.iter().enumerate() {
        let row_no = first_data_row + k;
        let get = |c: usize| row.get(c).cloned().unwrap_or(Cell::Empty);
        if row.iter().all(|c| c.text().is_empty()) {
            continue;
        }
        let err = |field: &str, message: String| PlanError::Parse {
            source_name: source.to_string(),
            row: Some(row_no),
            field: Some(field.to_string()),
            message,
        };
        let number = |c: usize, field: &str| -> Result<Option<f64>, PlanError> {
            match get(c) {
                Cell::Empty => Ok(None),
                Cell::Number(x) => Ok(Some(x)),
                Cell::Text(s) if s.trim().is_empty() => Ok(None),
                Cell::Text(s) => s
                    .trim()
                    .parse::<f64>()
                    .map(Some)
                    .map_err(|_| err(field, format!("expected a number, found `{}`", s.trim()))),
            }
        };
        let text_only = |c: usize, field: &str| -> Result<String, PlanError> {
            match get(c) {
                Cell::Number(x) => Err(err(field, format!("expected text, found the number {x}"))),
                other => Ok(other.text()),
            }
        };
        let id = get(c_id).text();
        if id.is_empty() {
            return Err(err("id", "empty task id".into()));
        }
        let zone = text_only(c_zone, "zone")?;
        if zone.is_empty() {
            return Err(err("zone", format!("task {id} has no zone")));
        }
        let predecessors = text_only(c_pred, "predecessors")?
            .split(|c: char| c == ';' || c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(str::to_string)
            .collect();
        let mode = |cs: usize, ct: usize, fs: &str, ft: &str| -> Result<Option<ModeSpec>, PlanError> {
            let d = number(cs, fs)?;
            let tool = text_only(ct, ft)?;
            match d {
                None if tool.is_empty() => Ok(None),
                None => Err(err(fs, format!("task {id} has a {ft} but no duration"))),
                Some(_) if tool.is_empty() => Err(err(ft, format!("task {id} has a duration but no tool"))),
                Some(d) => Ok(Some(ModeSpec { duration_s: d, tool })),
            }
        };
        let human = mode(c_hs, c_ht, "human_s", "human_tool")?;
        let robot = mode(c_rs, c_rt, "robot_s", "robot_tool")?;
        out_rows.push(row_no);
        out.push(TaskSpec {
            description: c_desc.map(|c| get(c).text()).unwrap_or_default(),
            zone,
            predecessors,
            human,
            robot,
            na: c_na.map(|c| number(c, "na")).transpose()?.flatten(),
            taa: c_taa.map(|c| number(c, "taa")).transpose()?.flatten(),
            id,
        });
    }
    Ok(TaskTable { source: source.to_string(), tasks: out, rows: out_rows })
}

/// Parses a CSV task table from text.
pub fn tasks_from_csv_str(source: &str, text: &str) -> Result<Vec<TaskSpec>, PlanError> {
    table_from_csv_str(source, text).map(|t| t.tasks)
}

/// [`tasks_from_csv_str`] with the row of every task.
pub fn table_from_csv_str(source: &str, text: &str) -> Result<TaskTable, PlanError> {
    let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(text.as_bytes());
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| PlanError::Parse {
            source_name: source.into(),
            row: Some(1),
            field: None,
            message: e.to_string(),
        })?
        .iter()
        .map(str::to_string)
        .collect();
    // Check the header even when there are no rows.
    tasks_from_rows(source, &header, &[], 2)?;
    let mut table = TaskTable { source: source.to_string(), tasks: Vec::new(), rows: Vec::new() };
    for record in reader.records() {
        let record = record.map_err(|e| PlanError::Parse {
            source_name: source.into(),
            row: e.position().map(|p| p.line() as usize),
            field: None,
            message: e.to_string(),
        })?;
        let line = record.position().map(|p| p.line() as usize).unwrap_or(table.rows.len() + 2);
        // Keep row numbers exact even with multi-line quoted cells: one call per row.
        let cells: Vec<Cell> = record.iter().map(|s| Cell::Text(s.to_string())).collect();
        let one = located_rows(source, &header, &[cells], line)?;
        table.tasks.extend(one.tasks);
        table.rows.extend(one.rows);
    }
    Ok(table)
}

/// Parses a TOML task file (`[[task]]` tables) from text.
pub fn tasks_from_toml_str(source: &str, text: &str) -> Result<Vec<TaskSpec>, PlanError> {
    table_from_toml_str(source, text).map(|t| t.tasks)
}

/// Lines of the `[[name]]` headers of a TOML text, in order.
pub fn toml_table_lines(text: &str, name: &str) -> Vec<usize> {
    let header = format!("[[{name}]]");
    text.lines().enumerate().filter(|(_, l)| l.trim_start().starts_with(&header)).map(|(i, _)| i + 1).collect()
}

/// [`tasks_from_toml_str`] with the line of every `[[task]]`.
pub fn table_from_toml_str(source: &str, text: &str) -> Result<TaskTable, PlanError> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct TaskFile {
        task: Vec<TaskSpec>,
    }
    let file: TaskFile = toml::from_str(text).map_err(|e| toml_error(source, text, e))?;
    Ok(TaskTable { source: source.to_string(), tasks: file.task, rows: toml_table_lines(text, "task") })
}

/// Parses a cell file from TOML text.
pub fn cell_from_toml_str(source: &str, text: &str) -> Result<CellSpec, PlanError> {
    toml::from_str(text).map_err(|e| toml_error(source, text, e))
}

fn toml_error(source: &str, text: &str, e: toml::de::Error) -> PlanError {
    let row = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
    PlanError::Parse { source_name: source.into(), row, field: None, message: e.message().to_string() }
}

/// Reads the first worksheet of a spreadsheet (XLSX, XLSM, XLS, ODS).
pub fn tasks_from_spreadsheet(path: &Path) -> Result<Vec<TaskSpec>, PlanError> {
    table_from_spreadsheet(path).map(|t| t.tasks)
}

/// [`tasks_from_spreadsheet`] with the row of every task.
pub fn table_from_spreadsheet(path: &Path) -> Result<TaskTable, PlanError> {
    let source = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| PlanError::Io { path: source.clone(), message: e.to_string() })?;
    table_from_spreadsheet_bytes(&source, bytes)
}

/// A spreadsheet's first worksheet from its bytes (XLSX, XLSM, XLS, ODS);
/// `source` names it in messages.
pub fn table_from_spreadsheet_bytes(source: &str, bytes: Vec<u8>) -> Result<TaskTable, PlanError> {
    use calamine::{Data, Reader, open_workbook_auto_from_rs};
    if bytes.starts_with(b"PK") {
        return table_from_xlsx_bytes(source, bytes);
    }
    let source = source.to_string();
    let mut wb = open_workbook_auto_from_rs(std::io::Cursor::new(bytes))
        .map_err(|e| PlanError::Io { path: source.clone(), message: format!("cannot open spreadsheet: {e}") })?;
    let range = wb
        .worksheet_range_at(0)
        .ok_or_else(|| PlanError::Parse {
            source_name: source.clone(),
            row: None,
            field: None,
            message: "no worksheet".into(),
        })?
        .map_err(|e| PlanError::Parse {
            source_name: source.clone(),
            row: None,
            field: None,
            message: e.to_string(),
        })?;
    let first_row = range.start().map(|(r, _)| r as usize + 1).unwrap_or(1);
    let cell = |d: &Data| match d {
        Data::Empty => Cell::Empty,
        Data::String(s) => Cell::Text(s.clone()),
        Data::Float(x) => Cell::Number(*x),
        Data::Int(i) => Cell::Number(*i as f64),
        Data::Bool(b) => Cell::Text(b.to_string()),
        other => Cell::Text(other.to_string()),
    };
    let mut rows = range.rows();
    let header: Vec<String> = rows.next().map(|r| r.iter().map(|d| cell(d).text()).collect()).unwrap_or_default();
    let data: Vec<Vec<Cell>> = rows.map(|r| r.iter().map(cell).collect()).collect();
    located_rows(&source, &header, &data, first_row + 1)
}

/// The most columns a spreadsheet task table may use.
pub const MAX_SHEET_COLUMNS: u32 = 64;

/// An XLSX workbook's first worksheet, read cell by cell so that a cell
/// placed far away (`XFD1048576`) cannot make the table huge: cells beyond
/// [`MAX_SHEET_COLUMNS`] columns or [`crate::model::MAX_ITEMS`] rows are an
/// error naming the cell.
fn table_from_xlsx_bytes(source: &str, bytes: Vec<u8>) -> Result<TaskTable, PlanError> {
    use calamine::{DataRef, Reader, Xlsx};
    let source = source.to_string();
    let parse = |message: String, row: Option<usize>| PlanError::Parse {
        source_name: source.clone(),
        row,
        field: None,
        message,
    };
    let bytes = defused_zip(&source, &bytes)?;
    let mut wb: Xlsx<_> = Xlsx::new(std::io::Cursor::new(bytes))
        .map_err(|e| PlanError::Io { path: source.clone(), message: format!("cannot open spreadsheet: {e}") })?;
    let name = wb.sheet_names().first().cloned().ok_or_else(|| parse("no worksheet".into(), None))?;
    let mut reader = wb.worksheet_cells_reader(&name).map_err(|e| parse(e.to_string(), None))?;
    let mut cells: Vec<((u32, u32), Cell)> = Vec::new();
    while let Some(c) = reader.next_cell().map_err(|e| parse(e.to_string(), None))? {
        let (r, col) = c.get_position();
        if col >= MAX_SHEET_COLUMNS || r as usize > crate::model::MAX_ITEMS {
            return Err(parse(
                format!(
                    "a cell at row {}, column {} is outside the {MAX_SHEET_COLUMNS} columns and {} rows a task table may use",
                    r as u64 + 1,
                    col as u64 + 1,
                    crate::model::MAX_ITEMS + 1
                ),
                Some(r as usize + 1),
            ));
        }
        let v = match c.get_value() {
            DataRef::Empty => Cell::Empty,
            DataRef::String(s) => Cell::Text(s.clone()),
            DataRef::SharedString(s) => Cell::Text((*s).to_string()),
            DataRef::Float(x) => Cell::Number(*x),
            DataRef::Int(i) => Cell::Number(*i as f64),
            DataRef::Bool(b) => Cell::Text(b.to_string()),
            other => Cell::Text(format!("{other:?}")),
        };
        cells.push(((r, col), v));
    }
    let Some(first_row) = cells.iter().map(|((r, _), _)| *r).min() else {
        return located_rows(&source, &[], &[], 2);
    };
    let first_col = cells.iter().map(|((_, c), _)| *c).min().unwrap_or(0);
    let last_row = cells.iter().map(|((r, _), _)| *r).max().unwrap_or(first_row);
    let last_col = cells.iter().map(|((_, c), _)| *c).max().unwrap_or(first_col);
    let width = (last_col - first_col + 1) as usize;
    let mut grid = vec![vec![Cell::Empty; width]; (last_row - first_row + 1) as usize];
    for ((r, c), v) in cells {
        grid[(r - first_row) as usize][(c - first_col) as usize] = v;
    }
    let mut rows = grid.into_iter();
    let header: Vec<String> = rows.next().map(|r| r.iter().map(Cell::text).collect()).unwrap_or_default();
    let data: Vec<Vec<Cell>> = rows.collect();
    located_rows(&source, &header, &data, first_row as usize + 2)
}

/// The most entries the zip container of a spreadsheet task table may hold.
pub const MAX_ZIP_ENTRIES: usize = 10_000;

/// The most bytes the entries of a spreadsheet task table may inflate to,
/// all together (256 MiB: a task table at its row and column bounds is far
/// smaller).
pub const MAX_ZIP_INFLATED_BYTES: u64 = 256 << 20;

/// A spreadsheet's zip container checked against zip bombs and repacked
/// without compression, so that the spreadsheet reader inflates nothing: the
/// entry count and the declared uncompressed sizes are checked before
/// anything is inflated ([`MAX_ZIP_ENTRIES`], [`MAX_ZIP_INFLATED_BYTES`]),
/// and each entry is inflated through a reader that stops one byte past its
/// declared size, so an entry that lies about its size is refused after at
/// most that many bytes.
fn defused_zip(source: &str, bytes: &[u8]) -> Result<Vec<u8>, PlanError> {
    use std::io::{Read, Write};
    let bad = |message: String| PlanError::Parse { source_name: source.to_string(), row: None, field: None, message };
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| bad(format!("cannot open spreadsheet: not a valid zip container: {e}")))?;
    if archive.len() > MAX_ZIP_ENTRIES {
        return Err(bad(format!(
            "the zip container holds {} entries; a spreadsheet task table may hold at most {MAX_ZIP_ENTRIES}",
            archive.len()
        )));
    }
    let mut declared_total = 0u64;
    for i in 0..archive.len() {
        let entry = archive.by_index_raw(i).map_err(|e| bad(format!("cannot read zip entry {i}: {e}")))?;
        declared_total = declared_total.saturating_add(entry.size());
        if declared_total > MAX_ZIP_INFLATED_BYTES {
            return Err(bad(format!(
                "the zip container declares more than {MAX_ZIP_INFLATED_BYTES} bytes (256 MiB) uncompressed \
                 (entry '{}' alone {} bytes): the bound for a spreadsheet task table",
                entry.name(),
                entry.size()
            )));
        }
    }
    let mut out = zip::ZipWriter::new(std::io::Cursor::new(Vec::with_capacity(bytes.len())));
    let stored = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    let mut data = Vec::new();
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).map_err(|e| bad(format!("cannot read zip entry {i}: {e}")))?;
        let (name, declared) = (entry.name().to_string(), entry.size());
        if entry.is_dir() {
            out.add_directory(name.as_str(), stored).map_err(|e| bad(format!("zip entry '{name}': {e}")))?;
            continue;
        }
        data.clear();
        (&mut entry)
            .take(declared + 1)
            .read_to_end(&mut data)
            .map_err(|e| bad(format!("zip entry '{name}': cannot inflate: {e}")))?;
        if data.len() as u64 > declared {
            return Err(bad(format!(
                "zip entry '{name}' inflates to more than the {declared} bytes it declares: refused (a zip bomb?)"
            )));
        }
        out.start_file(name.as_str(), stored)
            .and_then(|()| out.write_all(&data).map_err(zip::result::ZipError::from))
            .map_err(|e| bad(format!("zip entry '{name}': {e}")))?;
    }
    out.finish().map(std::io::Cursor::into_inner).map_err(|e| bad(format!("cannot repack the zip container: {e}")))
}

/// A text file's contents; bytes that are not UTF-8 are a parse error
/// naming the line.
pub fn read_text(path: &Path) -> Result<String, PlanError> {
    let source = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| PlanError::Io { path: source.clone(), message: e.to_string() })?;
    recell_core::limits::utf8(&bytes).map(str::to_string).map_err(|e| PlanError::Parse {
        source_name: source,
        row: Some(e.line),
        field: None,
        message: e.to_string(),
    })
}

/// Loads a task table, choosing the format by extension (`.csv`, `.toml`,
/// `.xlsx`/`.xlsm`/`.xls`/`.ods`).
pub fn load_tasks(path: &Path) -> Result<Vec<TaskSpec>, PlanError> {
    load_task_table(path).map(|t| t.tasks)
}

/// [`load_tasks`] with the row of every task, for messages.
pub fn load_task_table(path: &Path) -> Result<TaskTable, PlanError> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let source = path.display().to_string();
    match ext.as_str() {
        "csv" => table_from_csv_str(&source, &read_text(path)?),
        "toml" => table_from_toml_str(&source, &read_text(path)?),
        "xlsx" | "xlsm" | "xls" | "xlsb" | "ods" => table_from_spreadsheet(path),
        _ => Err(PlanError::Parse {
            source_name: source,
            row: None,
            field: None,
            message: "unknown task-table format: use .csv, .toml or .xlsx".into(),
        }),
    }
}

/// Loads a cell file (TOML).
pub fn load_cell(path: &Path) -> Result<CellSpec, PlanError> {
    cell_from_toml_str(&path.display().to_string(), &read_text(path)?)
}

/// The lines of a cell file's `[[zone]]` and `[[agent]]` tables, for
/// [`Origins`](crate::model::Origins).
pub fn cell_origins(origins: &mut crate::model::Origins, source: &str, text: &str) {
    origins.cell_file = source.to_string();
    origins.zone_rows = toml_table_lines(text, "zone");
    origins.agent_rows = toml_table_lines(text, "agent");
}
