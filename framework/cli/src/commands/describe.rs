//! `skil describe SPEC --dataset DIR`: the descriptors of every frame of every episode, computed
//! once and cached beside the dataset (`DIR/descriptors/<key>.safetensors`, keyed by backbone,
//! weights and reference; see `skil_core::keypoints::cache`), where training finds them.
//!
//! Every episode file is checked against its hash in `meta.json` first, so a changed episode fails
//! at once (as it does in `skil train`); only episodes that are new or changed are described.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use skil_core::dataset::Dataset;
use skil_core::keypoints::{CacheStatus, DepthConfig, DescriptorCache};
use skil_core::plugin::Registry;

use super::keypoints::progress;
use super::reference::{dt, extractor, load_reference, load_spec, reference_path};

/// Arguments of `skil describe`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML) with `[features]`.
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
    /// The dataset.
    #[arg(long, value_name = "DIR")]
    dataset: PathBuf,
    /// The reference (default: `DIR/reference.safetensors`, else
    /// `runs/<task>/reference.safetensors`).
    #[arg(long, value_name = "FILE")]
    reference: Option<PathBuf>,
}

/// Runs `skil describe`.
pub fn run(args: &Args, registry: &Registry) -> anyhow::Result<ExitCode> {
    let spec = load_spec(&args.spec, registry)?;
    let data = Dataset::open(&args.dataset)?;
    let mut extractor = extractor(&spec, registry)?;
    let ref_path = reference_path(&spec, args.reference.as_deref(), Some(&args.dataset));
    let reference = load_reference(&ref_path, extractor.as_ref())?;
    let depth = DepthConfig::default();
    let total = data.meta().total_frames();
    let bar = progress(total as u64, "describing");
    let t0 = Instant::now();
    let (cache, status) = DescriptorCache::load_or_compute(
        &data,
        extractor.as_mut(),
        &reference,
        &depth,
        dt(&spec),
        &mut |done, _| bar.set_position(done as u64),
    )?;
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let events = cache.episodes().iter().fold(
        Default::default(),
        |mut acc: skil_core::keypoints::DepthEvents, e| {
            acc.add(&e.events());
            acc
        },
    );
    let episodes = match cache.episodes().len() {
        1 => "1 episode".to_string(),
        n => format!("{n} episodes"),
    };
    match status {
        CacheStatus::Reused => println!(
            "descriptors up to date ({episodes}, {total} frames): {}",
            cache.file().display()
        ),
        CacheStatus::Computed => {
            println!(
                "described {episodes}, {total} frames in {secs:.1} s ({:.0} ms per frame)",
                secs * 1e3 / total.max(1) as f64
            );
            println!("wrote {}", cache.file().display());
        }
        CacheStatus::Updated { recomputed, reused } => {
            println!(
                "described {recomputed} new or changed of {episodes} in {secs:.1} s, reused the \
                 descriptors of the other {reused}"
            );
            println!("wrote {}", cache.file().display());
        }
    }
    println!(
        "  key {} = backbone {} + weights {} + reference {} ({})",
        cache.cache_key(),
        cache.backbone().model,
        &cache.backbone().weights[..cache.backbone().weights.len().min(16)],
        &cache.reference_hash()[..16],
        ref_path.display()
    );
    println!(
        "  N = {} keypoints, tokens of {} values; depth holes filled: {} from the window median, \
         {} from the previous position, {} from a widened window",
        reference.count(),
        reference.count() + 3,
        events.window_median,
        events.previous,
        events.widened
    );
    Ok(ExitCode::SUCCESS)
}
