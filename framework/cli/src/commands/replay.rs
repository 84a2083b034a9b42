//! `skil replay SPEC --checkpoint C --dataset DIR`: the demonstrations through the policy, open
//! loop — each recorded observation window in, the first predicted action against the
//! demonstrated one — so a policy that has not learned its demonstrations is told apart from one
//! that drifts in closed loop. See `skil_pipeline::replay`.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_pipeline::{Pipeline, ReplayOptions};

/// Arguments of `skil replay`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML).
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
    /// The trained policy.
    #[arg(long, value_name = "FILE")]
    checkpoint: PathBuf,
    /// The demonstrations (a dataset from `skil collect`).
    #[arg(long, value_name = "DIR")]
    dataset: PathBuf,
    /// The reference (default: `DIR/reference.safetensors`).
    #[arg(long, value_name = "FILE")]
    reference: Option<PathBuf>,
    /// Replay only the first N episodes.
    #[arg(long, value_name = "N", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    episodes: Option<usize>,
    /// Replay only the first N frames of each episode (1: just the start, where every episode
    /// begins from the same robot state).
    #[arg(long, value_name = "N", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    frames: Option<usize>,
    /// The Markdown report to write (default: `replay.md` beside the checkpoint); the JSON goes
    /// beside it.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
}

/// Runs `skil replay` and prints the report.
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    let report = skil_pipeline::replay(
        pipeline,
        &ReplayOptions {
            spec: args.spec.clone(),
            checkpoint: args.checkpoint.clone(),
            dataset: args.dataset.clone(),
            reference: args.reference.clone(),
            episodes: args.episodes,
            frames: args.frames,
        },
    )?;
    let md_path = args.out.clone().unwrap_or_else(|| {
        args.checkpoint
            .parent()
            .map_or_else(|| PathBuf::from("replay.md"), |d| d.join("replay.md"))
    });
    let md = super::write_report(&md_path, report.markdown(), report.json()?)?;
    println!("{md}\nwrote {} (and .json)", md_path.display());
    Ok(ExitCode::SUCCESS)
}
