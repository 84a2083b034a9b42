//! Dataset errors: each names the file and what was wrong with it.

use std::path::PathBuf;

/// Why a dataset could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file could not be read, written or renamed.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's message.
        message: String,
    },
    /// A file exists but does not hold what the format says.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What was wrong and what was expected.
        message: String,
    },
    /// The output folder already holds files and overwriting was not asked for.
    #[error(
        "{}: folder is not empty ({entries} entries); choose an empty folder or ask to overwrite",
        path.display()
    )]
    NotEmpty {
        /// The folder.
        path: PathBuf,
        /// How many entries it has.
        entries: usize,
    },
    /// Data given to the writer has the wrong shape.
    #[error("{what}: expected {expected}, got {actual}")]
    Shape {
        /// Which buffer.
        what: String,
        /// The shape the episode's sizes imply.
        expected: String,
        /// What was given.
        actual: String,
    },
}

impl DatasetError {
    pub(super) fn io(path: impl Into<PathBuf>, e: impl std::fmt::Display) -> Self {
        Self::Io {
            path: path.into(),
            message: e.to_string(),
        }
    }

    pub(super) fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Format {
            path: path.into(),
            message: message.into(),
        }
    }

    pub(super) fn shape(
        what: impl Into<String>,
        expected: impl std::fmt::Display,
        actual: impl std::fmt::Display,
    ) -> Self {
        Self::Shape {
            what: what.into(),
            expected: expected.to_string(),
            actual: actual.to_string(),
        }
    }
}
