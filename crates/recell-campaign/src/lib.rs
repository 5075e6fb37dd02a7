//! Safety evidence at scale: what a sweep split over many machines needs to
//! give the same answer as one large run, and what turns its runs into a
//! claim.
//!
//! - [`shard`]: `K/N` shards and the contiguous block of samples each runs;
//!   [`shard::sample_seed`] makes sample `i` a function of the sweep's seed
//!   and `i` alone, so the samples do not depend on the number of shards.
//! - [`result`]: the result file each shard writes (a header that says which
//!   sweep it belongs to, and one row per sample) and the exact merge of
//!   such files.
//! - [`float`]: infinite and NaN values in result files.
//! - [`stats`]: Clopper–Pearson intervals, rates per hour, histograms and
//!   empirical CDFs.
//! - [`cem`]: the cross-entropy method that searches the varied parameters
//!   for the smallest separation instead of sampling them.
#![warn(missing_docs)]

pub mod cem;
pub mod float;
pub mod result;
pub mod shard;
pub mod stats;

pub use result::{MergeError, ResultFile, Row, merge, merge_partial};
pub use shard::{Shard, sample_seed};
