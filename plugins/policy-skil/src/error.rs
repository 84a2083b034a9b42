//! The crate's error type.

use std::path::PathBuf;

/// Why building, training, loading or running the SKIL policy failed. Every variant names the
/// field, tensor, shape, episode or file involved.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// A configuration value is invalid.
    #[error("invalid policy configuration `{field}`: {message}")]
    Config {
        /// The field or key path.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// An input has the wrong shape.
    #[error("{what}: expected {expected}, got {actual}")]
    Shape {
        /// Which input.
        what: String,
        /// The expected shape.
        expected: String,
        /// The given shape.
        actual: String,
    },
    /// A non-finite value in a training or validation batch.
    #[error(
        "step {step}: {field} of episode {episode} frame {frame} is {value} (non-finite value in the batch)"
    )]
    NonFinite {
        /// The optimiser step being assembled.
        step: usize,
        /// Which array (`descriptors`, `state`, `action`).
        field: String,
        /// The episode's label.
        episode: String,
        /// The frame within the episode.
        frame: usize,
        /// The offending value.
        value: f32,
    },
    /// The loss became non-finite although the batch was finite (divergence).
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
        /// The windows of the batch as (episode label, first frame, possibly negative when padded).
        windows: Vec<(String, i64)>,
    },
    /// A checkpoint lacks a tensor the network needs.
    #[error("checkpoint {}: tensor `{name}` (shape {expected:?}) is missing", path.display())]
    MissingTensor {
        /// The checkpoint file.
        path: PathBuf,
        /// The tensor name in the file.
        name: String,
        /// The shape the network needs.
        expected: Vec<usize>,
    },
    /// A checkpoint was made with another configuration than the one expected.
    #[error("checkpoint {}: `{field}` is {found} in the checkpoint but {expected} here (a checkpoint of another config or spec)", path.display())]
    Mismatch {
        /// The checkpoint file.
        path: PathBuf,
        /// The differing field.
        field: String,
        /// The value expected here.
        expected: String,
        /// The value in the checkpoint.
        found: String,
    },
    /// A checkpoint could not be read or parsed.
    #[error("checkpoint {}: {message}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        message: String,
    },
    /// A `skil-nn` block failed.
    #[error(transparent)]
    Nn(#[from] skil_nn::NnError),
}

impl PolicyError {
    /// A [`Shape`](Self::Shape) error: `what` should be `expected` but is `actual`.
    pub fn shape(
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

    /// An [`Io`](Self::Io) error at `path`.
    pub fn io(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}
