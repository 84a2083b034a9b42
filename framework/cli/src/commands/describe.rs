//! `skil describe SPEC --dataset DIR`: the descriptors of every frame of every episode, computed
//! once and cached beside the dataset (`DIR/descriptors/<key>.safetensors`, keyed by backbone,
//! weights and reference; see `skil_keypoints::cache`), where training finds them.
//!
//! Every episode file is checked against its hash in `meta.json` first, so a changed episode fails
//! at once (as it does in `skil train`); only episodes that are new or changed are described.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_keypoints::CacheStatus;
use skil_pipeline::{DescribeOptions, Pipeline};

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
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
}

/// Runs `skil describe`.
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    let r = skil_pipeline::describe(
        pipeline,
        &DescribeOptions {
            spec: args.spec.clone(),
            dataset: args.dataset.clone(),
            reference: args.reference.clone(),
        },
    )?;
    let (total, secs) = (r.frames, r.seconds);
    let episodes = match r.episodes {
        1 => "1 episode".to_string(),
        n => format!("{n} episodes"),
    };
    match r.status {
        CacheStatus::Reused => println!(
            "descriptors up to date ({episodes}, {total} frames): {}",
            r.file.display()
        ),
        CacheStatus::Computed => {
            println!(
                "described {episodes}, {total} frames in {secs:.1} s ({:.0} ms per frame)",
                secs * 1e3 / total.max(1) as f64
            );
            println!("wrote {}", r.file.display());
        }
        CacheStatus::Updated { recomputed, reused } => {
            println!(
                "described {recomputed} new or changed of {episodes} in {secs:.1} s, reused the \
                 descriptors of the other {reused}"
            );
            println!("wrote {}", r.file.display());
        }
    }
    println!(
        "  key {} = backbone {} + weights {} + reference {} ({})",
        r.key,
        r.backbone.model,
        &r.backbone.weights[..r.backbone.weights.len().min(16)],
        &r.reference_hash[..16],
        r.reference.display()
    );
    println!(
        "  N = {} keypoints, tokens of {} values; depth holes filled: {} from the window median, \
         {} from the previous position, {} from a widened window",
        r.keypoints,
        r.keypoints + 3,
        r.depth_events.window_median,
        r.depth_events.previous,
        r.depth_events.widened
    );
    Ok(ExitCode::SUCCESS)
}
