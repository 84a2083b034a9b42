//! Errors of LeRobot export and import: each names the file, and the field where one is at fault.

use std::path::PathBuf;

use skil_dataset::DatasetError;

/// Why a LeRobot dataset could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum LerobotError {
    /// A file could not be read, written or renamed.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's message.
        message: String,
    },
    /// A file does not hold what LeRobot's v3 format says: a missing or mistyped field, a wrong
    /// version, a truncated parquet file.
    #[error("{}: `{field}`: {message}", path.display())]
    Schema {
        /// The file.
        path: PathBuf,
        /// The field (a JSON key path or a parquet column).
        field: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// The dataset uses something this build cannot read (video features without a decoder).
    #[error("{}: `{field}`: {message}", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// The feature.
        field: String,
        /// What is missing and what to do instead.
        message: String,
    },
    /// The output folder exists and is not empty.
    #[error("{}: exists and is not empty; choose a new folder", path.display())]
    OutputExists {
        /// The folder.
        path: PathBuf,
    },
    /// Reading the SKIL dataset or writing the imported one failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
}

impl LerobotError {
    pub(crate) fn io(path: impl Into<PathBuf>, e: impl std::fmt::Display) -> Self {
        Self::Io {
            path: path.into(),
            message: e.to_string(),
        }
    }

    pub(crate) fn schema(
        path: impl Into<PathBuf>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Self::Schema {
            path: path.into(),
            field: field.into(),
            message: message.into(),
        }
    }
}
