//! LeRobot dataset v3, both ways: [`export()`] writes a SKIL dataset as a LeRobot v3 dataset and
//! [`import()`] reads one (LeRobot's own, or one SKIL exported) into a SKIL dataset.
//!
//! A LeRobot v3 dataset is a folder:
//!
//! ```text
//! meta/info.json                                 codebase version, fps, features, file templates
//! meta/stats.json                                per-feature statistics (LeRobot's normalisation)
//! meta/tasks.parquet                             task texts (pandas index `task`) → `task_index`
//! meta/episodes/chunk-000/file-000.parquet       one row per episode: length, data file, stats
//! data/chunk-000/file-000.parquet                one row per frame, many episodes per file
//! ```
//!
//! Parquet goes through the `arrow` and `parquet` crates. The column layouts are those Hugging
//! Face `datasets` gives LeRobot's features (see [`columns`]), so LeRobot's reader and pyarrow
//! read an export as they read LeRobot's own datasets.

pub mod columns;
mod error;
pub mod export;
pub mod import;
pub mod info;
mod output;
pub mod stats;

#[cfg(test)]
mod tests;

pub use error::LerobotError;
pub use export::{ExportOptions, ExportSummary, export};
pub use import::{ImportOptions, import};
pub use info::{CODEBASE_VERSION, Info, keys};
