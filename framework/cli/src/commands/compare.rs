//! `skil compare SPEC --policies skil,dp,dp3 [--demos 10,20] [--situations 0,1,2,3]
//! [--splits train,test] --out DIR`: trains what is missing (sharing the dataset and caches),
//! evaluates every policy on the same seeds in every cell, and writes one table
//! (`DIR/compare.md`, `.json`) and one chart (`DIR/compare.svg` and `.png`). See
//! `skil_pipeline::compare`.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_pipeline::{CompareOptions, Pipeline};

use super::sim_args::SplitArg;

/// Arguments of `skil compare`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The task spec (TOML); its `[policy] plugin` is replaced by each compared policy.
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
    /// The policy plugins to compare, e.g. `skil,dp,dp3`.
    #[arg(long, value_delimiter = ',', required = true)]
    policies: Vec<String>,
    /// Demonstration counts, e.g. `10,20` (default: the spec's `policy.train.demos`).
    #[arg(long, value_delimiter = ',', value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    demos: Vec<usize>,
    /// The paper's situations to evaluate in: 0 none, 1 distractors, 2 colours, 3 both.
    #[arg(long, value_delimiter = ',', default_value = "0", value_parser = clap::value_parser!(u8).range(0..=3))]
    situations: Vec<u8>,
    /// The splits to evaluate on.
    #[arg(long, value_delimiter = ',', default_value = "test")]
    splits: Vec<SplitArg>,
    /// Output folder: one subfolder per policy (and demonstration count), the shared dataset,
    /// the table and the chart.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Train each policy at most this many steps (a quick comparison).
    #[arg(long, value_name = "STEPS", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    max_steps: Option<usize>,
    /// Evaluation episodes per cell (split and situation).
    #[arg(long, default_value_t = 10, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    episodes: usize,
    /// Episodes per object instance in the evaluations (default: the spec's).
    #[arg(long, value_name = "E", value_parser = clap::value_parser!(u64).range(1..))]
    episodes_per_instance: Option<u64>,
    /// Cap evaluation episodes at this many ticks (default: `[task] max_steps`).
    #[arg(long, value_name = "TICKS", value_parser = clap::value_parser!(u32).range(1..))]
    eval_max_steps: Option<u32>,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
}

/// Runs `skil compare` and prints the table.
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    let report = skil_pipeline::compare(
        pipeline,
        &CompareOptions {
            spec: args.spec.clone(),
            policies: args.policies.clone(),
            demos: args.demos.clone(),
            situations: args.situations.clone(),
            splits: args.splits.iter().map(|s| (*s).into()).collect(),
            out: args.out.clone(),
            max_steps: args.max_steps,
            episodes: args.episodes,
            episodes_per_instance: args.episodes_per_instance,
            eval_max_steps: args.eval_max_steps,
        },
    )?;
    println!("{}", report.markdown());
    for f in &report.files {
        println!("wrote {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
