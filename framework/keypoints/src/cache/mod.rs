//! The descriptor cache: the descriptors `χ` of every frame of every episode of a dataset,
//! computed once (`skil describe`) and reused by training.
//!
//! Every use of a cache first hashes every episode file against the sha256 that the dataset's
//! `meta.json` records ([`check_episode_files`]), so a truncated or altered episode is reported
//! before any descriptor is computed or reused, as `train` reports it. Then the cache's episodes
//! whose recorded hash is that of the dataset's episode are reused and only the others computed.
//!
//! A cache sits in the dataset's folder as `descriptors/<key>.safetensors`. The key is a hash of
//! what determines the descriptors: the backbone (model and weights hash), the reference
//! ([`Reference::fingerprint`]) and the depth settings, so a cache made with other weights or
//! another reference is never mistaken for this one. The file also records the sha256 of every
//! episode file it was computed from; when the dataset's episodes change, the cache is stale and
//! [`DescriptorCache::load`] returns `None`.
//!
//! ```text
//! episode_00000.descriptors  F32 [T, N, N+3]   χ per frame, rows [s_i, p_i]
//! episode_00000.pixels       U32 [T, N, 2]     matched (u, v) per frame
//! …
//! __metadata__ { "skil": JSON }   format, version, key, backbone, reference hash, depth
//!                                 settings, and per episode: sha256, frames, depth-hole events
//! ```

mod episodes;
mod error;
mod format;

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use super::{DepthConfig, DepthEvents, Describer, KeypointError, Matcher, Reference, locate};
use format::{FORMAT, Reusable, VERSION, hex};
use skil_core::plugin::{BackboneId, FeatureExtractor};
use skil_core::types::ShapeError;
use skil_dataset::{Dataset, remove_stale_temporaries};

pub use episodes::{CacheStatus, EpisodeDescriptors, check_episode_files};
pub use error::CacheError;

/// The folder, inside a dataset's folder, that holds its descriptor caches.
pub const CACHE_DIR: &str = "descriptors";

/// Descriptors of every frame of every episode of a dataset, for one backbone, reference and
/// depth setting.
#[derive(Debug, Clone, PartialEq)]
pub struct DescriptorCache {
    key: String,
    path: PathBuf,
    backbone: BackboneId,
    reference_hash: String,
    episodes: Vec<EpisodeDescriptors>,
}

impl DescriptorCache {
    /// The cache key of descriptors made by `backbone` against `reference` with `depth`: 16 hex
    /// digits of a sha256 over the backbone model, its weights hash, the reference's fingerprint
    /// and the depth settings.
    pub fn key(backbone: &BackboneId, reference: &Reference, depth: &DepthConfig) -> String {
        let mut h = Sha256::new();
        for s in [
            FORMAT,
            &backbone.model,
            &backbone.weights,
            &reference.fingerprint(),
        ] {
            h.update((s.len() as u64).to_le_bytes());
            h.update(s.as_bytes());
        }
        h.update(VERSION.to_le_bytes());
        h.update(depth.window_radius.to_le_bytes());
        h.update(depth.max_depth.to_bits().to_le_bytes());
        hex(&h.finalize())[..16].to_string()
    }

    /// Where the cache of `key` for the dataset in `dataset_dir` lives.
    pub fn path(dataset_dir: &Path, key: &str) -> PathBuf {
        dataset_dir
            .join(CACHE_DIR)
            .join(format!("{key}.safetensors"))
    }

    /// The cache of `dataset` for `backbone`, `reference` and `depth`, if one exists and was
    /// computed from the dataset's current episodes; `None` when there is none or it is stale.
    /// An episode file that does not match `meta.json`, or a file that exists under the key but
    /// does not decode, is an error.
    pub fn load(
        dataset: &Dataset,
        backbone: &BackboneId,
        reference: &Reference,
        depth: &DepthConfig,
    ) -> Result<Option<Self>, CacheError> {
        check_episode_files(dataset)?;
        let key = Self::key(backbone, reference, depth);
        let path = Self::path(dataset.dir(), &key);
        let Some(existing) = Self::read_existing(dataset, backbone, reference, depth, &path)?
        else {
            return Ok(None);
        };
        if !existing.exact {
            return Ok(None);
        }
        let Some(episodes) = existing.reusable.into_iter().collect::<Option<Vec<_>>>() else {
            return Ok(None);
        };
        Ok(Some(Self {
            key,
            path,
            backbone: backbone.clone(),
            reference_hash: reference.fingerprint(),
            episodes,
        }))
    }

    /// Computes the descriptors of every frame of every episode of `dataset` with `extractor`
    /// against `reference`, and writes the cache file atomically. `dt` is the control period
    /// (seconds per frame, for the frames' time stamps); `progress(done, total)` is called after
    /// each frame.
    ///
    /// Fails before any work when the reference was made with another backbone or weights than
    /// `extractor`, or for another feature dimension.
    pub fn compute(
        dataset: &Dataset,
        extractor: &mut dyn FeatureExtractor,
        reference: &Reference,
        depth: &DepthConfig,
        dt: f64,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Self, CacheError> {
        check_episode_files(dataset)?;
        let none = vec![None; dataset.len()];
        Self::compute_missing(dataset, extractor, reference, depth, dt, none, progress)
    }

    /// Computes the episodes that `reusable` has no descriptors for, keeps the others, and writes
    /// the cache file; `progress(done, total)` counts the computed frames only.
    fn compute_missing(
        dataset: &Dataset,
        extractor: &mut dyn FeatureExtractor,
        reference: &Reference,
        depth: &DepthConfig,
        dt: f64,
        reusable: Reusable,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Self, CacheError> {
        let backbone = extractor.backbone_id();
        let early = |source: KeypointError| CacheError::Keypoints {
            context: String::new(),
            source,
        };
        reference.check_backbone(&backbone).map_err(early)?;
        if extractor.feature_dim() != reference.dim() {
            return Err(early(
                ShapeError::new(
                    "backbone feature dimension D",
                    format!("{} (the reference's)", reference.dim()),
                    extractor.feature_dim(),
                )
                .into(),
            ));
        }
        let key = Self::key(&backbone, reference, depth);
        let path = Self::path(dataset.dir(), &key);
        let total: usize = dataset
            .meta()
            .episodes
            .iter()
            .zip(&reusable)
            .filter(|(_, r)| r.is_none())
            .map(|(e, _)| e.frames)
            .sum();
        let n = reference.count();
        let mut matcher = Matcher::new();
        let mut describer = Describer::new(*depth);
        let mut done = 0;
        let mut episodes = Vec::with_capacity(dataset.len());
        for (index, reused) in reusable.into_iter().enumerate() {
            if let Some(e) = reused {
                episodes.push(e);
                continue;
            }
            let data = dataset.load_episode(index)?;
            describer.reset();
            let frames = data.frames();
            let mut descriptors = Vec::with_capacity(frames * n * (n + 3));
            let mut pixels = Vec::with_capacity(frames * n);
            let mut events = DepthEvents::default();
            for t in 0..frames {
                let at = |source: KeypointError| CacheError::Keypoints {
                    context: format!("episode {index}, frame {t}: "),
                    source,
                };
                let frame = dataset.camera_frame(index, &data, t, dt)?;
                let features =
                    extractor
                        .extract(&frame.rgb)
                        .map_err(|source| CacheError::Backbone {
                            episode: index,
                            frame: t,
                            source,
                        })?;
                let size = (frame.rgb.width(), frame.rgb.height());
                if features.image_size() != size {
                    return Err(at(ShapeError::new(
                        format!("feature map image size from backbone `{}`", backbone.model),
                        format!("{}×{} (the camera frame's)", size.0, size.1),
                        format!("{}×{}", features.image_size().0, features.image_size().1),
                    )
                    .into()));
                }
                let located = locate(
                    &mut matcher,
                    &mut describer,
                    &frame,
                    &features,
                    &backbone,
                    reference,
                )
                .map_err(at)?;
                events.add(&located.described.events);
                descriptors.extend_from_slice(located.described.descriptors.as_slice());
                pixels.extend_from_slice(located.matches.pixels());
                done += 1;
                progress(done, total);
            }
            episodes.push(EpisodeDescriptors {
                frames,
                count: n,
                descriptors,
                pixels,
                events,
            });
        }
        let cache = Self {
            key,
            path,
            backbone,
            reference_hash: reference.fingerprint(),
            episodes,
        };
        cache.write(dataset, depth, n)?;
        Ok(cache)
    }

    /// [`DescriptorCache::load`], else [`DescriptorCache::compute`]; says which happened. First
    /// removes the temporaries that killed runs left in the cache folder.
    pub fn load_or_compute(
        dataset: &Dataset,
        extractor: &mut dyn FeatureExtractor,
        reference: &Reference,
        depth: &DepthConfig,
        dt: f64,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<(Self, CacheStatus), CacheError> {
        // A describe killed while writing a cache file left its temporary; even when the cache
        // is reused, this run cleans it up.
        remove_stale_temporaries(&dataset.dir().join(CACHE_DIR))?;
        let backbone = extractor.backbone_id();
        reference
            .check_backbone(&backbone)
            .map_err(|source| CacheError::Keypoints {
                context: String::new(),
                source,
            })?;
        // Every file is checked before anything is computed, so a changed episode is reported
        // at once rather than after the episodes before it.
        check_episode_files(dataset)?;
        let key = Self::key(&backbone, reference, depth);
        let path = Self::path(dataset.dir(), &key);
        let (reusable, exact) =
            match Self::read_existing(dataset, &backbone, reference, depth, &path)? {
                Some(e) => (e.reusable, e.exact),
                None => (vec![None; dataset.len()], false),
            };
        let reused = reusable.iter().filter(|e| e.is_some()).count();
        let recomputed = reusable.len() - reused;
        if exact {
            let episodes = reusable.into_iter().flatten().collect();
            let cache = Self {
                key,
                path,
                backbone,
                reference_hash: reference.fingerprint(),
                episodes,
            };
            return Ok((cache, CacheStatus::Reused));
        }
        let cache =
            Self::compute_missing(dataset, extractor, reference, depth, dt, reusable, progress)?;
        let status = if reused == 0 {
            CacheStatus::Computed
        } else {
            CacheStatus::Updated { recomputed, reused }
        };
        Ok((cache, status))
    }

    /// The cache key.
    pub fn cache_key(&self) -> &str {
        &self.key
    }
    /// The cache file.
    pub fn file(&self) -> &Path {
        &self.path
    }
    /// The backbone the descriptors come from.
    pub fn backbone(&self) -> &BackboneId {
        &self.backbone
    }
    /// The fingerprint of the reference the descriptors were matched against.
    pub fn reference_hash(&self) -> &str {
        &self.reference_hash
    }
    /// The episodes, in the dataset's order.
    pub fn episodes(&self) -> &[EpisodeDescriptors] {
        &self.episodes
    }
    /// Episode `index`, if it exists.
    pub fn episode(&self, index: usize) -> Option<&EpisodeDescriptors> {
        self.episodes.get(index)
    }
}
