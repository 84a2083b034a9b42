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

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{DepthConfig, DepthEvents, Describer, KeypointError, Matcher, Reference};
use skil_core::plugin::{BackboneId, FeatureExtractor, PluginError};
use skil_core::types::{DescriptorFrame, Pixel, ShapeError};
use skil_dataset::{Dataset, DatasetError, remove_stale_temporaries, write_atomic};
use skil_tensor_io::{TensorFile, TensorWriter};

/// The folder, inside a dataset's folder, that holds its descriptor caches.
pub const CACHE_DIR: &str = "descriptors";

const FORMAT: &str = "skil-descriptors";
const VERSION: u32 = 1;
const META_KEY: &str = "skil";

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
    frames: usize,
    count: usize,
    descriptors: Vec<f32>,
    pixels: Vec<Pixel>,
    events: DepthEvents,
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

fn hex(bytes: &[u8]) -> String {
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

/// The episodes of an existing cache file, one slot per episode of the dataset: `Some` where the
/// file holds descriptors computed from the episode's current file.
type Reusable = Vec<Option<EpisodeDescriptors>>;

/// What an existing cache file offers: the reusable episodes, and whether the file holds exactly
/// the dataset's episodes (else it must be rewritten even when nothing is computed).
struct Existing {
    reusable: Reusable,
    exact: bool,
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

    /// What the cache file at `path` holds for `dataset`'s episodes (`None`: no file). The
    /// episode files are assumed checked against `meta.json`.
    fn read_existing(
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
                let matches = matcher
                    .match_features(&features, &backbone, reference)
                    .map_err(at)?;
                let described = describer.describe(&frame, &matches).map_err(at)?;
                events.add(&described.events);
                descriptors.extend_from_slice(described.descriptors.as_slice());
                pixels.extend_from_slice(matches.pixels());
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

    fn write(&self, dataset: &Dataset, depth: &DepthConfig, n: usize) -> Result<(), CacheError> {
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
