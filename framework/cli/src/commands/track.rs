//! `skil track SPEC --dataset DIR`: the keypoints of each episode's first frame tracked through
//! the episode by a point tracker and lifted to 3-D, written to `DIR/tracks/<tracker>.safetensors`
//! (SKIL-H's trajectory labels). With `--accuracy` the tracks of a simulated dataset are also
//! compared with the ground truth, in `DIR/tracks/<tracker>.md` and `.json`.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_pipeline::{Pipeline, TrackOptions};

/// Arguments of `skil track`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML) with `[features]`, `[keypoints]` and optionally `[tracker]`.
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
    /// The dataset.
    #[arg(long, value_name = "DIR")]
    dataset: PathBuf,
    /// The reference (default: `DIR/reference.safetensors`, else
    /// `runs/<task>/reference.safetensors`).
    #[arg(long, value_name = "FILE")]
    reference: Option<PathBuf>,
    /// A tracker other than the spec's `[tracker]` (default `lucas-kanade`), with its default
    /// parameters: `lucas-kanade`, `ground-truth` or a library path.
    #[arg(long, value_name = "NAME")]
    tracker: Option<String>,
    /// Only the first E episodes.
    #[arg(long, value_name = "E")]
    episodes: Option<usize>,
    /// Compare with the simulator's ground-truth tracks (a dataset the simulator recorded).
    #[arg(long)]
    accuracy: bool,
    /// The report to write (default `DIR/tracks/<tracker>.md`; the JSON goes beside it).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
}

/// Runs `skil track`.
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    let report = skil_pipeline::track(
        pipeline,
        &TrackOptions {
            spec: args.spec.clone(),
            dataset: args.dataset.clone(),
            reference: args.reference.clone(),
            tracker: args.tracker.clone(),
            episodes: args.episodes,
            accuracy: args.accuracy,
        },
    )?;
    let md_path = args
        .out
        .clone()
        .unwrap_or_else(|| report.file.with_extension("md"));
    let md = super::write_report(&md_path, report.markdown(), report.json()?)?;
    println!("{md}\nwrote {} (and .json)", md_path.display());
    Ok(ExitCode::SUCCESS)
}
