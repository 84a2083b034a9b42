//! Why a descriptor cache could not be computed, written or read ([`CacheError`]).

use std::path::PathBuf;

use crate::KeypointError;
use skil_core::plugin::PluginError;
use skil_dataset::DatasetError;

/// Why a descriptor cache could not be computed, written or read.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// Reading the dataset (or writing the cache file) failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The backbone failed on a frame.
    #[error("episode {episode}, frame {frame}: {source}")]
    Backbone {
        /// Episode index.
        episode: usize,
        /// Frame index.
        frame: usize,
        /// The backbone's error.
        source: PluginError,
    },
    /// Matching or describing failed (e.g. the reference was made with another backbone).
    #[error("{context}{source}")]
    Keypoints {
        /// Where, e.g. `episode 3, frame 12: ` (empty for checks before any frame).
        context: String,
        /// What went wrong.
        source: KeypointError,
    },
    /// The cache file exists but does not hold what the format says.
    #[error("{}: {message} (delete the file to recompute it)", path.display())]
    Format {
        /// The cache file.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
}
