//! `skil reference SPEC`: the one-time reference keypoints (paper, "One-time Reference Features
//! Generation"): features of one reference image, the task objects' mask, N proposed keypoints,
//! and their features, saved as `reference.safetensors` with a picture `reference.png`.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_pipeline::{Pipeline, ReferenceOptions};

/// Arguments of `skil reference`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML) with `[features]` and `[keypoints]`.
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
    /// Build the reference from this image (an 8-bit RGB PNG of the camera's size).
    #[arg(long, value_name = "PNG", conflicts_with_all = ["dataset", "seed"])]
    image: Option<PathBuf>,
    /// Build the reference from a frame of this dataset.
    #[arg(long, value_name = "DIR", conflicts_with = "seed")]
    dataset: Option<PathBuf>,
    /// Episode of the dataset (default: `[keypoints.reference] episode`, else 0).
    #[arg(long, value_name = "E", requires = "dataset")]
    episode: Option<usize>,
    /// Frame of that episode (default: `[keypoints.reference] frame`, else 0).
    #[arg(long, value_name = "F", requires = "dataset")]
    frame: Option<usize>,
    /// Build the reference from a fresh simulator render of the episode with this seed
    /// (training instances, no environment change).
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// Output folder (default: the dataset's folder when one is given, else `runs/<task>/`).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Replace an existing `reference.safetensors` / `reference.png` in the output folder.
    #[arg(long)]
    overwrite: bool,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
}

/// Builds the reference: `skil reference` (the pipeline's reporter prints what it built).
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    skil_pipeline::reference(
        pipeline,
        &ReferenceOptions {
            spec: args.spec.clone(),
            image: args.image.clone(),
            dataset: args.dataset.clone(),
            episode: args.episode,
            frame: args.frame,
            seed: args.seed,
            out: args.out.clone(),
            overwrite: args.overwrite,
        },
    )?;
    Ok(ExitCode::SUCCESS)
}
