//! The descriptors of one episode ([`EpisodeDescriptors`]), whether a cache was reused
//! ([`CacheStatus`]), and the check of a dataset's episode files against its `meta.json`
//! ([`check_episode_files`]).

use sha2::{Digest, Sha256};

#[cfg(doc)]
use super::DescriptorCache;
use super::error::CacheError;
use super::format::hex;
use crate::DepthEvents;
use skil_core::types::{DescriptorFrame, Pixel};
use skil_dataset::{Dataset, DatasetError};

/// Whether [`DescriptorCache::load_or_compute`] reused the file or computed the descriptors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CacheStatus {
    /// A cache with the same key and the same episodes existed.
    Reused,
    /// The descriptors were computed and written.
    Computed,
    /// A cache with the same key existed but some episodes had changed or were new: those were
    /// computed, the others reused, and the file rewritten.
    Updated {
        /// Episodes computed.
        recomputed: usize,
        /// Episodes reused from the cache file.
        reused: usize,
    },
}

/// The descriptors of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeDescriptors {
    pub(super) frames: usize,
    pub(super) count: usize,
    pub(super) descriptors: Vec<f32>,
    pub(super) pixels: Vec<Pixel>,
    pub(super) events: DepthEvents,
}

impl EpisodeDescriptors {
    /// Number of frames T.
    pub fn frames(&self) -> usize {
        self.frames
    }
    /// Number of keypoints N.
    pub fn count(&self) -> usize {
        self.count
    }
    /// All descriptors, row-major `T × N × (N + 3)`.
    pub fn as_slice(&self) -> &[f32] {
        &self.descriptors
    }
    /// The descriptors of frame `t` as the policy sees them. Panics when `t ≥ frames()`.
    pub fn frame(&self, t: usize) -> DescriptorFrame {
        let w = self.count * (self.count + 3);
        DescriptorFrame::from_raw(self.count, self.descriptors[t * w..(t + 1) * w].to_vec())
            .expect("cache buffers are checked when built and loaded")
    }
    /// The matched pixels of frame `t`. Panics when `t ≥ frames()`.
    pub fn pixels(&self, t: usize) -> &[Pixel] {
        &self.pixels[t * self.count..(t + 1) * self.count]
    }
    /// Depth-hole events over the episode.
    pub fn events(&self) -> DepthEvents {
        self.events
    }
}

/// Checks every episode file of `dataset` against the sha256 its `meta.json` records, streaming
/// each file once; fails naming the first file that differs and how many others do.
pub fn check_episode_files(dataset: &Dataset) -> Result<(), CacheError> {
    let mut changed: Vec<DatasetError> = Vec::new();
    for e in &dataset.meta().episodes {
        let path = dataset.dir().join(&e.file);
        let io = |err: std::io::Error| DatasetError::Io {
            path: path.clone(),
            message: err.to_string(),
        };
        let mut file = std::fs::File::open(&path).map_err(io)?;
        let mut h = Sha256::new();
        std::io::copy(&mut file, &mut h).map_err(io)?;
        let sha = hex(&h.finalize());
        if sha != e.sha256 {
            changed.push(DatasetError::Format {
                path: path.clone(),
                message: format!(
                    "sha256 is {sha}, but meta.json says {}; the file changed",
                    e.sha256
                ),
            });
        }
    }
    let others = changed.len().saturating_sub(1);
    match changed.into_iter().next() {
        None => Ok(()),
        Some(first) if others == 0 => Err(first.into()),
        Some(DatasetError::Format { path, message }) => Err(DatasetError::Format {
            path,
            message: format!("{message} (and {others} other episode files changed too)"),
        }
        .into()),
        Some(other) => Err(other.into()),
    }
}
