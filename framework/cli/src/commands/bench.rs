//! `skil bench SPEC`: the latency of one control tick, per system set and per stage, with the
//! trained policy in the simulator through the runtime (as `skil eval` runs it), and of policy
//! inference alone: one sample (batch 1) and the batched test-time ensemble.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_pipeline::{BenchOptions, Pipeline};

/// Arguments of `skil bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML) with `[features]`, `[keypoints]` and `[policy]`.
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
    /// The trained policy (default: `runs/<task>/data/policy/best.safetensors`, where
    /// `skil run` writes it).
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// The reference keypoints (default: `runs/<task>/data/reference.safetensors`).
    #[arg(long, value_name = "FILE")]
    reference: Option<PathBuf>,
    /// Control ticks to time (episodes restart when one ends).
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u64).range(1..))]
    ticks: u64,
    /// Timed policy calls per setting (after two untimed warm-up calls).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..))]
    iters: u64,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 10_000)]
    seed: u64,
    /// Also write the figures as JSON to this file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Replace the `--json` file when it exists.
    #[arg(long)]
    overwrite: bool,
    /// Time a checkpoint trained with an earlier version of this spec whose dimensions and
    /// network settings still match (as `skil eval --allow-spec-change`).
    #[arg(long)]
    allow_spec_change: bool,
    /// Also run `--ticks` real-time ticks at each rate with perception and the policy off the
    /// tick (asynchronous inference), and report the tick period's jitter, e.g. `10,100`.
    #[arg(long, value_name = "HZ", value_delimiter = ',')]
    async_hz: Vec<f64>,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
}

/// Runs `skil bench`: the report as Markdown on stdout.
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    let report = skil_pipeline::bench(
        pipeline,
        &BenchOptions {
            spec: args.spec.clone(),
            checkpoint: args.checkpoint.clone(),
            reference: args.reference.clone(),
            ticks: args.ticks,
            iters: args.iters,
            seed: args.seed,
            json: args.json.clone(),
            overwrite: args.overwrite,
            allow_spec_change: args.allow_spec_change,
            async_hz: args.async_hz.clone(),
        },
    )?;
    print!("{}", skil_pipeline::bench::markdown(&report));
    if let Some(path) = &args.json {
        println!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
