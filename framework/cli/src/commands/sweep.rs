//! `skil sweep SPEC --set KEY=V1,V2 … --out DIR`: the grid of runs over spec keys (the paper's
//! ablations), sharing datasets and descriptor caches, with one table (`DIR/sweep.md`, `.json`)
//! and one plot (`DIR/sweep.svg`). See `skil_pipeline::sweep`.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_pipeline::{Pipeline, SweepAxis, SweepOptions};

/// Arguments of `skil sweep`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The base task spec (TOML).
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
    /// A spec key and its values, e.g. `keypoints.count=10,20,30` or
    /// `keypoints.proposer=kmeans,random`; repeat for a grid over several keys.
    #[arg(long = "set", value_name = "KEY=V1,V2", required = true, value_parser = parse_axis)]
    sets: Vec<SweepAxis>,
    /// Output folder: one subfolder per grid point, the shared datasets, the table and plot.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Train each point at most this many steps (a quick sweep).
    #[arg(long, value_name = "STEPS", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    max_steps: Option<usize>,
    /// Evaluation episodes per point on the unseen test instances.
    #[arg(long, default_value_t = 10, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    episodes: usize,
    /// Episodes per object instance in the evaluations (default: the spec's).
    #[arg(long, value_name = "E", value_parser = clap::value_parser!(u64).range(1..))]
    episodes_per_instance: Option<u64>,
    /// Cap evaluation episodes at this many ticks (default: `[task] max_steps`).
    #[arg(long, value_name = "TICKS", value_parser = clap::value_parser!(u32).range(1..))]
    eval_max_steps: Option<u32>,
}

fn parse_axis(text: &str) -> Result<SweepAxis, String> {
    SweepAxis::parse(text).map_err(|e| e.to_string())
}

/// Runs `skil sweep` and prints the table.
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    let report = skil_pipeline::sweep(
        pipeline,
        &SweepOptions {
            spec: args.spec.clone(),
            axes: args.sets.clone(),
            out: args.out.clone(),
            max_steps: args.max_steps,
            eval_episodes: args.episodes,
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
