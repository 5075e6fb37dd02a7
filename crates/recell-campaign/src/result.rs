//! The result file of one shard and the exact merge of several.
//!
//! A result file is one JSON document: a header that says which sweep the
//! rows belong to (`kind`, the sweep's full definition in `sweep`, its total
//! number of samples) and which shard wrote them, then one row per sample
//! with the sample's index. The summary of a sweep is a function of its
//! rows in index order, so the merge of the shards' rows gives the summary
//! one large run gives, to the bit.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::shard::Shard;

/// The `format` field of every result file.
pub const FORMAT: &str = "recell-sweep-result";
/// The version of the layout.
pub const VERSION: u32 = 1;

/// One sample's outcome and its index in the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row<R> {
    /// Index of the sample in the sweep, 0-based.
    pub index: usize,
    /// What the sample gave.
    pub outcome: R,
}

/// What one shard writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultFile<R> {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// The kind of sweep (`base`, `arm`, `cell`): which rows and summary.
    pub kind: String,
    /// The sweep's definition (scenario, overrides, ranges, seed, …): two
    /// files merge only when theirs are equal.
    pub sweep: serde_json::Value,
    /// Samples in the whole sweep.
    pub samples: usize,
    /// The shard that wrote the rows.
    pub shard: Shard,
    /// The rows, in index order.
    pub rows: Vec<Row<R>>,
}

/// Why files do not merge, or a file does not read.
#[derive(Debug, Error)]
pub enum MergeError {
    /// The file could not be read or written.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The file is not a result file of this layout.
    #[error("{path}: not a recell sweep result: {message}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// Two files belong to different sweeps.
    #[error("{path}: {field} differs from {first}'s: the files are from different sweeps")]
    Mismatch {
        /// The file that differs.
        path: String,
        /// The first file.
        first: String,
        /// The header field that differs.
        field: &'static str,
    },
    /// A sample is in two files.
    #[error("sample {index} is in {first} and in {path}")]
    Duplicate {
        /// The sample.
        index: usize,
        /// Where it was first.
        first: String,
        /// Where again.
        path: String,
    },
    /// Samples are in no file.
    #[error("{count} of {total} samples are in no file (first missing: {ranges}): a shard is missing or failed")]
    Missing {
        /// How many.
        count: usize,
        /// Of how many.
        total: usize,
        /// The first missing index ranges, `a..b`.
        ranges: String,
    },
    /// No file given.
    #[error("no result files given")]
    Empty,
}

impl<R: Serialize + DeserializeOwned> ResultFile<R> {
    /// A shard's file.
    pub fn new(kind: &str, sweep: serde_json::Value, samples: usize, shard: Shard, rows: Vec<Row<R>>) -> Self {
        Self { format: FORMAT.into(), version: VERSION, kind: kind.into(), sweep, samples, shard, rows }
    }

    /// Writes the file (compact JSON: a shard may hold many rows).
    pub fn write(&self, path: &Path) -> Result<(), MergeError> {
        let io =
            |e: &dyn std::fmt::Display| MergeError::Io { path: path.display().to_string(), message: e.to_string() };
        let text = serde_json::to_string(self).map_err(|e| io(&e))?;
        std::fs::write(path, text).map_err(|e| io(&e))
    }

    /// Reads a file and checks its layout.
    pub fn read(path: &Path) -> Result<Self, MergeError> {
        let name = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|e| MergeError::Io { path: name.clone(), message: e.to_string() })?;
        Self::from_json(&text, &name)
    }

    /// Parses a file's text; `name` names it in errors.
    pub fn from_json(text: &str, name: &str) -> Result<Self, MergeError> {
        let format = |message: String| MergeError::Format { path: name.into(), message };
        let head: Header = serde_json::from_str(text).map_err(|e| format(e.to_string()))?;
        head.check().map_err(format)?;
        serde_json::from_str(text).map_err(|e| format(e.to_string()))
    }
}

/// The header fields alone, to tell a file's kind before reading its rows.
#[derive(Debug, Clone, Deserialize)]
pub struct Header {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// The kind of sweep.
    pub kind: String,
}

impl Header {
    /// Reads the header of a result file.
    pub fn read(path: &Path) -> Result<Self, MergeError> {
        let name = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|e| MergeError::Io { path: name.clone(), message: e.to_string() })?;
        let head: Header = serde_json::from_str(&text)
            .map_err(|e| MergeError::Format { path: name.clone(), message: e.to_string() })?;
        head.check().map_err(|message| MergeError::Format { path: name, message })?;
        Ok(head)
    }

    fn check(&self) -> Result<(), String> {
        if self.format != FORMAT {
            return Err(format!("`format` is `{}`, expected `{FORMAT}`", self.format));
        }
        if self.version != VERSION {
            return Err(format!("`version` is {}, this program reads {VERSION}", self.version));
        }
        Ok(())
    }
}

/// Merges the files of one sweep (each with the name it is reported by):
/// the header of the whole sweep (shard 1/1) and every row in index order.
/// Refuses files of different sweeps, a sample in two files, and a sample
/// in none.
pub fn merge<R: Serialize + DeserializeOwned>(
    files: Vec<(String, ResultFile<R>)>,
) -> Result<ResultFile<R>, MergeError> {
    merge_rows(files, false).map(|(f, _)| f)
}

/// [`merge`] of the shards done so far of a sweep still running: the rows
/// there are, and how many samples are in no file yet.
pub fn merge_partial<R: Serialize + DeserializeOwned>(
    files: Vec<(String, ResultFile<R>)>,
) -> Result<(ResultFile<R>, usize), MergeError> {
    merge_rows(files, true)
}

fn merge_rows<R: Serialize + DeserializeOwned>(
    files: Vec<(String, ResultFile<R>)>,
    partial: bool,
) -> Result<(ResultFile<R>, usize), MergeError> {
    let mut files = files.into_iter();
    let (first_name, first) = files.next().ok_or(MergeError::Empty)?;
    let mut owner: Vec<Option<usize>> = vec![None; first.samples];
    let mut names = vec![first_name.clone()];
    let mut rows = Vec::with_capacity(first.samples);
    let mut take = |name_index: usize, names: &[String], file_rows: Vec<Row<R>>| -> Result<(), MergeError> {
        for row in file_rows {
            let slot = owner.get_mut(row.index).ok_or_else(|| MergeError::Format {
                path: names[name_index].clone(),
                message: format!("row index {} is beyond the sweep's {} samples", row.index, first.samples),
            })?;
            if let Some(prev) = slot {
                return Err(MergeError::Duplicate {
                    index: row.index,
                    first: names[*prev].clone(),
                    path: names[name_index].clone(),
                });
            }
            *slot = Some(name_index);
            rows.push(row);
        }
        Ok(())
    };
    let ResultFile { format, version, kind, sweep, samples, rows: first_rows, .. } = first;
    take(0, &names, first_rows)?;
    for (name, f) in files {
        let mismatch = |field| MergeError::Mismatch { path: name.clone(), first: first_name.clone(), field };
        if f.kind != kind {
            return Err(mismatch("kind"));
        }
        if f.sweep != sweep {
            return Err(mismatch("sweep"));
        }
        if f.samples != samples {
            return Err(mismatch("samples"));
        }
        names.push(name);
        take(names.len() - 1, &names, f.rows)?;
    }
    let missing: Vec<usize> = (0..samples).filter(|i| owner[*i].is_none()).collect();
    if !missing.is_empty() && !partial {
        let mut ranges = Vec::new();
        let mut start = missing[0];
        for w in missing.windows(2) {
            if w[1] != w[0] + 1 {
                ranges.push(format!("{start}..{}", w[0] + 1));
                start = w[1];
            }
        }
        ranges.push(format!("{start}..{}", missing[missing.len() - 1] + 1));
        ranges.truncate(5);
        return Err(MergeError::Missing { count: missing.len(), total: samples, ranges: ranges.join(", ") });
    }
    rows.sort_by_key(|r| r.index);
    Ok((ResultFile { format, version, kind, sweep, samples, shard: Shard::WHOLE, rows }, missing.len()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn file(shard: Shard, total: usize) -> (String, ResultFile<f64>) {
        let rows = shard.samples(total).map(|i| Row { index: i, outcome: i as f64 * 0.5 }).collect();
        (format!("shard-{shard}"), ResultFile::new("base", json!({"seed": 1}), total, shard, rows))
    }

    #[test]
    fn shards_merge_back_into_the_whole_sweep() {
        let whole = file(Shard::WHOLE, 23).1;
        let parts: Vec<_> = (1..=4).rev().map(|k| file(Shard { index: k, count: 4 }, 23)).collect();
        assert_eq!(merge(parts).unwrap(), whole);
    }

    #[test]
    fn merge_refuses_other_sweeps_duplicates_and_gaps() {
        let a = file(Shard { index: 1, count: 2 }, 10);
        let mut b = file(Shard { index: 2, count: 2 }, 10);
        b.1.sweep = json!({"seed": 2});
        assert!(matches!(merge(vec![a.clone(), b]), Err(MergeError::Mismatch { field: "sweep", .. })));
        let e = merge(vec![a.clone(), a.clone()]).unwrap_err();
        assert!(matches!(e, MergeError::Duplicate { index: 0, .. }), "{e}");
        let e = merge(vec![a.clone()]).unwrap_err().to_string();
        assert!(e.contains("5 of 10") && e.contains("5..10"), "{e}");
        assert!(matches!(merge::<f64>(vec![]), Err(MergeError::Empty)));
        let (part, missing) = merge_partial(vec![a]).unwrap();
        assert_eq!((part.rows.len(), missing), (5, 5));
    }

    #[test]
    fn files_round_trip_and_bad_files_are_named() {
        let dir = std::env::temp_dir().join(format!("recell-campaign-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.json");
        let (_, f) = file(Shard { index: 2, count: 3 }, 9);
        f.write(&path).unwrap();
        assert_eq!(ResultFile::<f64>::read(&path).unwrap(), f);
        assert_eq!(Header::read(&path).unwrap().kind, "base");
        std::fs::write(&path, r#"{"format": "other", "version": 1, "kind": "base"}"#).unwrap();
        let e = ResultFile::<f64>::read(&path).unwrap_err().to_string();
        assert!(e.contains("a.json") && e.contains("format"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
