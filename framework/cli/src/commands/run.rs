//! `skil run SPEC`: the main job — collect → reference → describe → train → eval — with each
//! stage skipped when its output exists and is current (same spec hash, same backbone), ending
//! with the report's path and a one-screen summary.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_pipeline::{Pipeline, RunOptions};

/// Arguments of `skil run`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML) with `[expert]`, `[features]`, `[keypoints]` and `[policy]`.
    #[arg(value_name = "SPEC")]
    pub spec: PathBuf,
    /// Output folder (default: `runs/<task name>`).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Demonstrations to collect (default: `[policy.train] demos`).
    #[arg(long, value_parser = positive())]
    demos: Option<usize>,
    /// Train this many steps at most (a quick run, as `skil train --max-steps`: its
    /// learning-rate schedule is fitted to the shortened run).
    #[arg(long, value_parser = positive())]
    max_steps: Option<usize>,
    /// Evaluation episodes on the unseen test instances.
    #[arg(long, default_value_t = 10, value_parser = positive())]
    eval_episodes: usize,
    /// Cap evaluation episodes at this many ticks (default: `[task] max_steps`).
    #[arg(long, value_name = "TICKS", value_parser = clap::value_parser!(u32).range(1..))]
    eval_max_steps: Option<u32>,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
    #[command(flatten)]
    pub rerun: super::rerun_args::RerunArgs,
}

/// A count of at least 1 (0 demonstrations, steps or episodes is a usage error).
fn positive() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(1..)
}

/// Runs the main job; each stage prints as it ends, then a one-screen summary.
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    let report = skil_pipeline::run(
        pipeline,
        &RunOptions {
            spec: args.spec.clone(),
            out: args.out.clone(),
            demos: args.demos,
            max_steps: args.max_steps,
            eval_episodes: args.eval_episodes,
            eval_max_steps: args.eval_max_steps,
        },
    )?;
    println!("\n== skil run {} ({:.0} s)", report.task, report.seconds);
    for l in &report.log {
        println!("  {l}");
    }
    println!("report: {}", report.report.display());
    Ok(ExitCode::SUCCESS)
}
