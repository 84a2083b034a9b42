//! The crate's error type.

use std::path::{Path, PathBuf};

/// Why building, training, loading or running the image Diffusion Policy failed. Every variant
/// names the key, tensor, episode or file involved.
#[derive(Debug, thiserror::Error)]
pub enum DpError {
    /// A configuration value is invalid.
    #[error("invalid dp policy configuration `{field}`: {message}")]
    Config {
        /// The field or spec key.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// An input has the wrong shape or size.
    #[error("{what}: expected {expected}, got {actual}")]
    Shape {
        /// Which input.
        what: String,
        /// The expected shape.
        expected: String,
        /// The given shape.
        actual: String,
    },
    /// An episode of the dataset cannot be trained on.
    #[error("{episode}: {message}")]
    Data {
        /// The episode's label.
        episode: String,
        /// What is wrong.
        message: String,
    },
    /// The loss became non-finite (divergence).
    #[error(
        "step {step}: the {what} loss is {loss}; the batch held windows (episode, first frame) {windows:?}"
    )]
    NonFiniteLoss {
        /// The optimiser step.
        step: usize,
        /// `training` or `validation`.
        what: String,
        /// The loss value.
        loss: f32,
        /// The batch's windows as (episode label, first frame; negative when padded).
        windows: Vec<(String, i64)>,
    },
    /// A checkpoint is unreadable or does not fit.
    #[error("checkpoint {}: {message}", path.display())]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A network block refused its input or configuration.
    #[error(transparent)]
    Nn(#[from] skil_nn::NnError),
    /// The training bookkeeping shared with SKIL refused a setting.
    #[error(transparent)]
    Training(#[from] skil_policy_skil::PolicyError),
    /// The dataset could not be read.
    #[error(transparent)]
    Dataset(#[from] skil_dataset::DatasetError),
}

impl DpError {
    pub(crate) fn config(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Config {
            field: field.into(),
            message: message.into(),
        }
    }

    pub(crate) fn shape(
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

    pub(crate) fn checkpoint(path: &Path, message: impl Into<String>) -> Self {
        Self::Checkpoint {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
