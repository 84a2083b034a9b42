//! `skil eval SPEC --checkpoint CKPT`: the trained policy in the simulator, through the runtime
//! (camera → features → keypoints → policy → guard → robot → physics → success), and a report
//! (Markdown + JSON): success per split and situation with a 95 % interval, mean steps, guard
//! interventions, per-stage latency; optionally a GIF per episode and a dataset of the
//! episodes. `--expert` evaluates the spec's scripted expert, as a policy under the same runtime.

use std::path::PathBuf;
use std::process::ExitCode;

use skil_pipeline::{EvalOptions, EvalReport, Pipeline};

use super::sim_args::SplitArg;

/// Arguments of `skil eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML).
    #[arg(value_name = "SPEC")]
    pub spec: PathBuf,
    /// The trained policy (`best.safetensors` from `skil train`).
    #[arg(long, value_name = "FILE", required_unless_present = "expert")]
    checkpoint: Option<PathBuf>,
    /// Evaluate the spec's scripted expert (its `[[expert.phase]]` program run as the policy)
    /// instead of a trained one; needs `--out`.
    #[arg(long, conflicts_with_all = ["checkpoint", "reference", "allow_spec_change"], requires = "out")]
    expert: bool,
    /// Also write every evaluated episode (frames, states, actions) as a dataset into DIR, in
    /// the format `skil collect` writes demonstrations in.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// The reference the policy was trained with (default: beside the checkpoint's dataset,
    /// `CKPT/../../reference.safetensors`).
    #[arg(long, value_name = "FILE")]
    reference: Option<PathBuf>,
    /// Episodes per split and situation (≥ 1). Episode k uses instance ⌊k / E⌋ of the split's
    /// list (E = `[policy.eval] episodes_per_instance`), so 50 episodes over 10 test cups with
    /// E = 5 run each cup 5 times.
    #[arg(long, default_value_t = 10, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    episodes: usize,
    /// Episodes per object instance before the next one (default: `[policy.eval]
    /// episodes_per_instance`); 1 runs every instance once in turn.
    #[arg(long, value_name = "E", value_parser = clap::value_parser!(u64).range(1..))]
    episodes_per_instance: Option<u64>,
    /// Index of the instance (in the split's list, below its length) the first episode uses;
    /// with `--seed` it reruns one episode of a report: `--seed 10011 --episodes 1
    /// --first-instance 2`.
    #[arg(long, value_name = "INDEX", default_value_t = 0)]
    first_instance: usize,
    /// Only this split (default: both).
    #[arg(long, value_enum)]
    split: Option<SplitArg>,
    /// Only this situation (default: 0).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=3))]
    situation: u8,
    /// End an episode as a timeout after this many ticks (default: `[task] max_steps`).
    #[arg(long, value_name = "TICKS", value_parser = clap::value_parser!(u32).range(1..))]
    max_steps: Option<u32>,
    /// Seed of the first evaluation episode (collect uses seeds from 0: evaluate elsewhere).
    #[arg(long, default_value_t = 10_000)]
    seed: u64,
    /// Report folder (default: beside the checkpoint).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write a GIF of every episode.
    #[arg(long)]
    gifs: bool,
    /// Replace an existing report (and GIFs) in the report folder.
    #[arg(long)]
    overwrite: bool,
    /// Evaluate a checkpoint trained with an earlier version of this spec (its spec hash
    /// differs) whose dimensions and network settings still match; it warns instead of
    /// refusing. A checkpoint of other dimensions is always refused.
    #[arg(long)]
    allow_spec_change: bool,
    /// Episodes to run at a time, each in its own runtime on its own thread (default:
    /// `SKIL_EVAL_WORKERS`, else the cores available, at most 2). The results do not depend on
    /// it; `--record`, `--rerun`, an environment plugin and a GPU run one at a time.
    #[arg(long, value_name = "N", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    workers: Option<usize>,
    /// Exit with status 1 when any evaluated split and situation succeeds less often than this
    /// (a fraction, `0.9`, or a percentage, `90%`), after writing the report; for CI.
    #[arg(long, value_name = "RATE", value_parser = parse_rate)]
    min_success: Option<f64>,
    #[command(flatten)]
    pub overrides: super::spec_args::SpecOverrides,
    #[command(flatten)]
    pub rerun: super::rerun_args::RerunArgs,
}

/// A success rate given as a fraction in [0, 1] (`0.9`) or a percentage (`90%`).
fn parse_rate(text: &str) -> Result<f64, String> {
    let (number, scale) = match text.trim().strip_suffix('%') {
        Some(p) => (p.trim(), 100.0),
        None => (text.trim(), 1.0),
    };
    let rate = number.parse::<f64>().map_err(|_| {
        format!("`{text}` is not a rate: write a fraction (0.9) or a percentage (90%)")
    })? / scale;
    if (0.0..=1.0).contains(&rate) {
        Ok(rate)
    } else {
        Err(format!("`{text}` is outside 0–1 (0–100 %)"))
    }
}

/// The cells of `report` below `min` (a rate in [0, 1]), described for the error message.
fn below(report: &EvalReport, min: f64) -> Vec<String> {
    report
        .cells
        .iter()
        .filter(|c| c.rate < min)
        .map(|c| {
            format!(
                "{} situation {}: {:.0} % ({}/{})",
                c.split,
                c.situation,
                100.0 * c.rate,
                c.successes,
                c.episodes
            )
        })
        .collect()
}

/// Runs `skil eval` (the pipeline's reporter prints the report).
pub fn run(args: &Args, pipeline: &Pipeline) -> anyhow::Result<ExitCode> {
    let report = skil_pipeline::eval(
        pipeline,
        &EvalOptions {
            spec: args.spec.clone(),
            checkpoint: args.checkpoint.clone(),
            expert: args.expert,
            record: args.record.clone(),
            reference: args.reference.clone(),
            episodes: args.episodes,
            episodes_per_instance: args.episodes_per_instance,
            first_instance: args.first_instance,
            split: args.split.map(Into::into),
            situation: args.situation,
            max_steps: args.max_steps,
            seed: args.seed,
            out: args.out.clone(),
            gifs: args.gifs,
            overwrite: args.overwrite,
            allow_spec_change: args.allow_spec_change,
            workers: args.workers,
        },
    )?;
    if let Some(min) = args.min_success {
        let failing = below(&report, min);
        if !failing.is_empty() {
            anyhow::bail!(
                "success below --min-success {:.0} %: {}",
                100.0 * min,
                failing.join("; ")
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::parse_rate;

    #[test]
    fn rates_are_fractions_or_percentages() {
        assert_eq!(parse_rate("0.9"), Ok(0.9));
        assert_eq!(parse_rate("90%"), Ok(0.9));
        assert_eq!(parse_rate(" 100 % "), Ok(1.0));
        assert!(parse_rate("90").unwrap_err().contains("outside 0–1"));
        assert!(parse_rate("ninety").unwrap_err().contains("not a rate"));
    }
}
