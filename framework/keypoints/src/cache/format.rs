//! The cache file's format: its metadata JSON, its tensor names, and reading an existing file
//! and writing one.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::episodes::EpisodeDescriptors;
use super::error::CacheError;
use super::{CACHE_DIR, DescriptorCache};
use crate::{DepthConfig, DepthEvents, Reference};
use skil_core::plugin::BackboneId;
use skil_core::types::Pixel;
use skil_dataset::{Dataset, write_atomic};
use skil_tensor_io::{TensorFile, TensorWriter};

pub(super) const FORMAT: &str = "skil-descriptors";
pub(super) const VERSION: u32 = 1;
const META_KEY: &str = "skil";

/// The JSON in the cache file's metadata.
#[derive(Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct Meta {
    format: String,
    version: u32,
    key: String,
    backbone_model: String,
    backbone_weights: String,
    reference_hash: String,
    count: usize,
    depth_window_radius: u32,
    /// `None` for no range limit (JSON has no infinity).
    depth_max_depth: Option<f32>,
    episodes: Vec<EpisodeEntry>,
}

#[derive(Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct EpisodeEntry {
    index: usize,
    sha256: String,
    frames: usize,
    window_median: u64,
    previous: u64,
    widened: u64,
}

pub(super) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn max_depth_field(depth: &DepthConfig) -> Option<f32> {
    depth.max_depth.is_finite().then_some(depth.max_depth)
}

/// `episode_00003.descriptors`: the tensor `suffix` of episode `index`.
fn tensor_name(index: usize, suffix: &str) -> String {
    let file = skil_dataset::episode_file_name(index);
    let stem = file.strip_suffix(".safetensors").unwrap_or(&file);
    format!("{stem}.{suffix}")
}

/// The episodes of an existing cache file, one slot per episode of the dataset: `Some` where the
/// file holds descriptors computed from the episode's current file.
pub(super) type Reusable = Vec<Option<EpisodeDescriptors>>;

/// What an existing cache file offers: the reusable episodes, and whether the file holds exactly
/// the dataset's episodes (else it must be rewritten even when nothing is computed).
pub(super) struct Existing {
    pub(super) reusable: Reusable,
    pub(super) exact: bool,
}

impl DescriptorCache {
    /// What the cache file at `path` holds for `dataset`'s episodes (`None`: no file). The
    /// episode files are assumed checked against `meta.json`.
    pub(super) fn read_existing(
        dataset: &Dataset,
        backbone: &BackboneId,
        reference: &Reference,
        depth: &DepthConfig,
        path: &Path,
    ) -> Result<Option<Existing>, CacheError> {
        let key = Self::key(backbone, reference, depth);
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => {
                return Err(CacheError::Format {
                    path: path.to_path_buf(),
                    message: format!("cannot read: {e}"),
                });
            }
        };
        let format = |message: String| CacheError::Format {
            path: path.to_path_buf(),
            message,
        };
        let file = TensorFile::parse(&bytes).map_err(|e| format(e.to_string()))?;
        let json = file
            .metadata(META_KEY)
            .ok_or_else(|| format(format!("no `{META_KEY}` metadata")))?;
        let meta: Meta =
            serde_json::from_str(json).map_err(|e| format(format!("cache metadata: {e}")))?;
        if meta.format != FORMAT || meta.version != VERSION {
            return Err(format(format!(
                "format {} version {}, expected {FORMAT} version {VERSION}",
                meta.format, meta.version
            )));
        }
        let expected = (
            key.as_str(),
            backbone.model.as_str(),
            backbone.weights.as_str(),
            reference.fingerprint(),
            reference.count(),
            depth.window_radius,
            max_depth_field(depth),
        );
        let found = (
            meta.key.as_str(),
            meta.backbone_model.as_str(),
            meta.backbone_weights.as_str(),
            meta.reference_hash.clone(),
            meta.count,
            meta.depth_window_radius,
            meta.depth_max_depth,
        );
        if expected != found {
            return Err(format(format!(
                "its metadata (key, backbone, reference, depth settings) is not that of key {key}"
            )));
        }
        let mut reusable: Reusable = vec![None; dataset.len()];
        // Entries out of order mean a file this code did not write: reuse nothing from it.
        if meta.episodes.iter().enumerate().any(|(i, e)| e.index != i) {
            return Ok(Some(Existing {
                reusable,
                exact: false,
            }));
        }
        let n = meta.count;
        for (e, current) in meta.episodes.iter().zip(&dataset.meta().episodes) {
            if e.sha256 != current.sha256 || e.frames != current.frames {
                continue;
            }
            let t = e.frames;
            let descriptors: Vec<f32> = file
                .values(&tensor_name(e.index, "descriptors"), &[t, n, n + 3])
                .map_err(|e| format(e.to_string()))?;
            let coords: Vec<u32> = file
                .values(&tensor_name(e.index, "pixels"), &[t, n, 2])
                .map_err(|e| format(e.to_string()))?;
            reusable[e.index] = Some(EpisodeDescriptors {
                frames: t,
                count: n,
                descriptors,
                pixels: coords
                    .chunks_exact(2)
                    .map(|c| Pixel::new(c[0], c[1]))
                    .collect(),
                events: DepthEvents {
                    window_median: e.window_median,
                    previous: e.previous,
                    widened: e.widened,
                },
            });
        }
        let exact = meta.episodes.len() == dataset.len() && reusable.iter().all(Option::is_some);
        Ok(Some(Existing { reusable, exact }))
    }

    pub(super) fn write(
        &self,
        dataset: &Dataset,
        depth: &DepthConfig,
        n: usize,
    ) -> Result<(), CacheError> {
        let format = |message: String| CacheError::Format {
            path: self.path.clone(),
            message,
        };
        let mut file = TensorWriter::new();
        for (i, e) in self.episodes.iter().enumerate() {
            let pixels: Vec<u32> = e.pixels.iter().flat_map(|p| [p.u, p.v]).collect();
            file.push(
                tensor_name(i, "descriptors"),
                &[e.frames, n, n + 3],
                &e.descriptors,
            )
            .and_then(|f| f.push(tensor_name(i, "pixels"), &[e.frames, n, 2], &pixels))
            .map_err(|e| format(format!("tensor layout: {e}")))?;
        }
        let meta = Meta {
            format: FORMAT.into(),
            version: VERSION,
            key: self.key.clone(),
            backbone_model: self.backbone.model.clone(),
            backbone_weights: self.backbone.weights.clone(),
            reference_hash: self.reference_hash.clone(),
            count: n,
            depth_window_radius: depth.window_radius,
            depth_max_depth: max_depth_field(depth),
            episodes: dataset
                .meta()
                .episodes
                .iter()
                .zip(&self.episodes)
                .map(|(m, e)| EpisodeEntry {
                    index: m.index,
                    sha256: m.sha256.clone(),
                    frames: e.frames,
                    window_median: e.events.window_median,
                    previous: e.events.previous,
                    widened: e.events.widened,
                })
                .collect(),
        };
        let json = serde_json::to_string(&meta).map_err(|e| format(format!("metadata: {e}")))?;
        file.metadata(META_KEY, json);
        let bytes = file
            .to_bytes()
            .map_err(|e| format(format!("safetensors: {e}")))?;
        let dir = dataset.dir().join(CACHE_DIR);
        std::fs::create_dir_all(&dir)
            .map_err(|e| format(format!("cannot create the folder: {e}")))?;
        write_atomic(&self.path, &bytes)?;
        Ok(())
    }
}
