//! `skil collect SPEC --episodes N --out DIR`: expert demonstrations into a dataset folder.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_pipeline::{CollectOptions, Pipeline};

use super::sim_args::{EmbodimentArg, SplitArg};

/// Arguments of `skil collect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML).
    #[arg(value_name = "SPEC")]
    pub spec: PathBuf,
    /// Successful episodes to write (≥ 1).
    #[arg(long, default_value_t = 10, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    episodes: usize,
    /// Object instances: the task's training or unseen test instances.
    #[arg(long, value_enum, default_value_t = SplitArg::Train)]
    split: SplitArg,
    /// The paper's situation: 0 none, 1 distractors, 2 colours, 3 both.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=3))]
    situation: u8,
    /// Seed of the first episode (episode k tries seeds from `seed + k` on).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Keep failed expert episodes too (marked `success: false` in meta.json).
    #[arg(long)]
    keep_failures: bool,
    /// Replace the dataset in a non-empty folder.
    #[arg(long, conflicts_with = "append")]
    overwrite: bool,
    /// Add the episodes after those of the dataset in the folder (same task, spec, robot and
    /// camera): human videos after robot demonstrations.
    #[arg(long)]
    append: bool,
    /// Who performs the task: the spec's robot, or a human hand (videos without robot state or
    /// actions, SKIL-H's human demonstrations).
    #[arg(long, value_enum, default_value_t = EmbodimentArg::Robot)]
    embodiment: EmbodimentArg,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
    #[command(flatten)]
    pub rerun: super::rerun_args::RerunArgs,
}

/// Runs `skil collect` (the pipeline's reporter prints the summary).
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    skil_pipeline::collect(
        pipeline,
        &CollectOptions {
            spec: args.spec.clone(),
            episodes: args.episodes,
            split: args.split.into(),
            situation: args.situation,
            seed: args.seed,
            out: args.out.clone(),
            keep_failures: args.keep_failures,
            overwrite: args.overwrite,
            append: args.append,
            embodiment: args.embodiment.into(),
        },
    )?;
    Ok(ExitCode::SUCCESS)
}
