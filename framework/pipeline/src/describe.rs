//! Describe: the descriptors of every frame of every episode, computed once and cached beside
//! the dataset (`DIR/descriptors/<key>.safetensors`, keyed by backbone, weights and reference;
//! see `skil_keypoints::cache`), where training finds them.
//!
//! Every episode file is checked against its hash in `meta.json` first, so a changed episode
//! fails at once (as it does in training); only episodes that are new or changed are described.

use std::path::PathBuf;
use std::time::Instant;

use skil_core::plugin::{BackboneId, FeatureExtractor};
use skil_core::spec::TaskSpec;
use skil_dataset::Dataset;
use skil_keypoints::{CacheStatus, DepthConfig, DepthEvents, DescriptorCache, Reference};

use crate::Pipeline;
use crate::report::{ProgressEvent, Reporter, Stage};
use crate::spec::{dt, extractor, load_reference, load_spec, reference_path};

/// Which dataset to describe (`skil describe`).
#[derive(Debug, Clone, PartialEq)]
pub struct DescribeOptions {
    /// Task spec (TOML) with `[features]`.
    pub spec: PathBuf,
    /// The dataset.
    pub dataset: PathBuf,
    /// The reference (default: `DIR/reference.safetensors`, else
    /// `runs/<task>/reference.safetensors`).
    pub reference: Option<PathBuf>,
}

impl DescribeOptions {
    /// The dataset `dataset` of `spec`, with the reference beside it.
    pub fn new(spec: impl Into<PathBuf>, dataset: impl Into<PathBuf>) -> Self {
        Self {
            spec: spec.into(),
            dataset: dataset.into(),
            reference: None,
        }
    }
}

/// What [`describe()`] did.
#[derive(Debug, Clone)]
pub struct DescribeReport {
    /// Whether the cache was reused, computed or updated.
    pub status: CacheStatus,
    /// The cache file.
    pub file: PathBuf,
    /// The cache key.
    pub key: String,
    /// The backbone and weights the descriptors come from.
    pub backbone: BackboneId,
    /// SHA-256 of the reference.
    pub reference_hash: String,
    /// The reference file.
    pub reference: PathBuf,
    /// Keypoints N.
    pub keypoints: usize,
    /// Episodes described.
    pub episodes: usize,
    /// Frames described.
    pub frames: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// How depth holes were filled, over all frames.
    pub depth_events: DepthEvents,
}

/// The descriptor cache of `data` (computed or updated when it is missing or stale), reporting
/// frames described as [`Stage::Describe`] progress.
pub fn descriptors(
    spec: &TaskSpec,
    data: &Dataset,
    extractor: &mut dyn FeatureExtractor,
    reference: &Reference,
    reporter: &dyn Reporter,
) -> anyhow::Result<(DescriptorCache, CacheStatus)> {
    let total = data.meta().total_frames() as u64;
    let result = DescriptorCache::load_or_compute(
        data,
        extractor,
        reference,
        &DepthConfig::default(),
        dt(spec),
        &mut |done, _| {
            reporter.progress(&ProgressEvent {
                stage: Stage::Describe,
                done: done as u64,
                total,
                message: "describing",
            })
        },
    );
    reporter.progress_done(Stage::Describe);
    Ok(result?)
}

/// Describes the dataset (when its cache is not current).
pub fn describe(pipeline: &Pipeline, args: &DescribeOptions) -> anyhow::Result<DescribeReport> {
    let registry = pipeline.registry();
    let spec = load_spec(pipeline, &args.spec)?;
    let data = Dataset::open(&args.dataset)?;
    let mut extractor = extractor(&spec, registry)?;
    let ref_path = reference_path(&spec, args.reference.as_deref(), Some(&args.dataset));
    let reference = load_reference(&spec, &ref_path, extractor.as_ref())?;
    let total = data.meta().total_frames();
    let t0 = Instant::now();
    let (cache, status) = descriptors(
        &spec,
        &data,
        extractor.as_mut(),
        &reference,
        pipeline.reporter(),
    )?;
    let secs = t0.elapsed().as_secs_f64();
    let events = cache
        .episodes()
        .iter()
        .fold(DepthEvents::default(), |mut acc, e| {
            acc.add(&e.events());
            acc
        });
    Ok(DescribeReport {
        status,
        file: cache.file().to_path_buf(),
        key: cache.cache_key().to_string(),
        backbone: cache.backbone().clone(),
        reference_hash: cache.reference_hash().to_string(),
        reference: ref_path,
        keypoints: reference.count(),
        episodes: cache.episodes().len(),
        frames: total,
        seconds: secs,
        depth_events: events,
    })
}
