//! `skil collect SPEC --episodes N --out DIR`: expert demonstrations into a dataset folder.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use skil_core::plugin::Registry;
use skil_core::spec::TaskSpec;
use skil_sim::{CollectOptions, SimRun, collect};

use super::reference::load_spec;
use super::sim_args::SplitArg;

/// Arguments of `skil collect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML).
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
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
    #[arg(long)]
    overwrite: bool,
}

/// Runs the expert and writes the dataset, with a progress bar and a summary.
pub fn run(args: &Args, registry: &Registry) -> anyhow::Result<ExitCode> {
    let spec: TaskSpec = load_spec(&args.spec, registry)?;
    let mut task = SimRun::from_spec(&spec, registry)
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("building the simulator of {}", args.spec.display()))?;
    if !task.has_expert() {
        anyhow::bail!(
            "{}: the spec has no [[expert.phase]] program to collect demonstrations with",
            args.spec.display()
        );
    }
    let options = CollectOptions {
        episodes: args.episodes,
        split: args.split.into(),
        situation: args.situation,
        seed: args.seed,
        keep_failures: args.keep_failures,
        overwrite: args.overwrite,
        max_attempts: 0,
    };
    let bar = crate::progress::bar(
        args.episodes as u64,
        "{spinner} collect [{bar:30}] {pos}/{len} episodes {msg} ({elapsed}, ETA {eta})",
    );
    let t0 = Instant::now();
    let summary = collect(
        &spec,
        &mut task,
        &args.out,
        &options,
        |written, attempts, _| {
            bar.set_position(written as u64);
            bar.set_message(format!("({attempts} tried)"));
        },
    );
    bar.finish_and_clear();
    let summary = summary.with_context(|| format!("collecting into {}", args.out.display()))?;
    let secs = t0.elapsed().as_secs_f64();
    println!(
        "{}: {} episodes written to {} ({} of {} expert attempts succeeded), {} frames, {:.1} MB, {:.1} s ({:.0} frames/s)",
        spec.task.name,
        summary.written,
        args.out.display(),
        summary.successes,
        summary.attempts,
        summary.frames,
        summary.bytes as f64 / 1e6,
        secs,
        summary.frames as f64 / secs.max(1e-9)
    );
    for (seed, reason) in &summary.failures {
        println!("  failed: seed {seed}: {reason}");
    }
    Ok(ExitCode::SUCCESS)
}
