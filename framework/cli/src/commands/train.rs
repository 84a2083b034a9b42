//! `skil train SPEC --dataset DIR`: the `[policy]` plugin (any trainable policy; for SKIL, from
//! the dataset's descriptors, computed and cached first when missing), with a progress bar,
//! periodic atomic checkpoints, the best-validation checkpoint, `--resume` after a kill, and
//! (SKIL) a loss-curve PNG.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_pipeline::{Pipeline, TrainOptions};

/// Arguments of `skil train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML) with `[policy]` (and `[features]`, `[keypoints]` for a keypoint policy).
    #[arg(value_name = "SPEC")]
    pub spec: PathBuf,
    /// The dataset (from `skil collect`).
    #[arg(long, value_name = "DIR")]
    dataset: PathBuf,
    /// The reference (default: `DIR/reference.safetensors`).
    #[arg(long, value_name = "FILE")]
    reference: Option<PathBuf>,
    /// Output folder for checkpoints and the loss curve (default: `DIR/policy`).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Continue from `OUT/last.safetensors`.
    #[arg(long, conflicts_with = "overwrite")]
    resume: bool,
    /// Replace the checkpoints and loss curve of an earlier run in the output folder (they are
    /// removed before training starts).
    #[arg(long)]
    overwrite: bool,
    /// Train this many optimiser steps at most (a quick run). The run is shortened, not cut:
    /// its learning-rate schedule is fitted to these steps (warm-up, then cosine decay to the
    /// end), and `--resume` needs the same value.
    #[arg(long, value_name = "STEPS", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    max_steps: Option<usize>,
    /// Train on the first N episodes with actions only (default: `[policy.train] robot_demos`,
    /// else all), e.g. the 10- and 20-demonstration points of a study on one dataset of 30.
    /// Action-free videos of another embodiment go only to a policy that learns from them
    /// (SKIL-H: the first `[policy.train] human_demos`).
    #[arg(long, value_name = "N", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    demos: Option<usize>,
    /// The tracker whose trajectory labels (`skil track`) a policy that reads them trains on
    /// (default: the spec's `[tracker] plugin`).
    #[arg(long, value_name = "NAME")]
    tracker: Option<String>,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
    #[command(flatten)]
    pub rerun: super::rerun_args::RerunArgs,
}

/// Runs `skil train` (the pipeline's reporter prints the summary).
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    skil_pipeline::train(
        pipeline,
        &TrainOptions {
            spec: args.spec.clone(),
            dataset: args.dataset.clone(),
            reference: args.reference.clone(),
            out: args.out.clone(),
            resume: args.resume,
            overwrite: args.overwrite,
            max_steps: args.max_steps,
            demos: args.demos,
            tracker: args.tracker.clone(),
        },
    )?;
    Ok(ExitCode::SUCCESS)
}
