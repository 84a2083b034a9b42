//! `skil train SPEC --dataset DIR`: the SKIL policy from a dataset's descriptors (computed and
//! cached first when missing), with a progress bar, periodic atomic checkpoints, the
//! best-validation EMA checkpoint, `--resume` after a kill, and a loss-curve PNG.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use skil_core::dataset::{Dataset, spec_hash};
use skil_core::keypoints::{DepthConfig, DescriptorCache};
use skil_core::plugin::Registry;
use skil_core::spec::TaskSpec;
use skil_policy_skil::{
    BEST_CHECKPOINT, LAST_CHECKPOINT, LOSS_CURVE, SkilPolicyConfig, TrainEpisode, TrainOptions,
    TrainReport, TrainSettings, train,
};

use super::keypoints::progress;
use super::reference::{dt, extractor, load_reference, load_spec, reference_path};

/// Arguments of `skil train`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML) with `[features]`, `[keypoints]` and `[policy]`.
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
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
}

/// Runs `skil train`.
pub fn run(args: &Args, registry: &Registry) -> anyhow::Result<ExitCode> {
    let spec = load_spec(&args.spec, registry)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.dataset.join("policy"));
    if !args.resume && !args.overwrite {
        super::outputs::refuse_existing(
            &outputs(&out),
            "--resume to continue that run from last.safetensors, --overwrite to replace it",
        )?;
    }
    let report = train_from_dataset(
        &spec,
        registry,
        &args.dataset,
        args.reference.as_deref(),
        &out,
        args.resume,
        args.max_steps,
    )?;
    println!(
        "trained {} of {} steps: last loss {:.4}{}",
        report.steps,
        report.total_steps,
        report.last_loss,
        report
            .best_val
            .map(|(l, s)| format!(", best validation loss {l:.4} at step {s}"))
            .unwrap_or_default()
    );
    println!(
        "  episodes: {} train, {} validation",
        report.train_episodes.len(),
        report.val_episodes.len()
    );
    if let Some(best) = &report.best_checkpoint {
        println!("wrote {}", best.display());
    }
    println!("wrote {}", report.last_checkpoint.display());
    Ok(ExitCode::SUCCESS)
}

/// The policy config the spec's `[policy]` describes for a dataset of N keypoints, state S and
/// action A.
pub fn policy_config(
    spec: &TaskSpec,
    num_keypoints: usize,
    state_dim: usize,
    action_dim: usize,
) -> anyhow::Result<SkilPolicyConfig> {
    let p = spec
        .policy
        .as_ref()
        .context("the spec has no [policy] section")?;
    let config = SkilPolicyConfig::preset(
        p.preset.as_deref().unwrap_or("cpu"),
        num_keypoints,
        state_dim,
        action_dim,
    )?
    .with_horizons(p.obs_horizon, p.prediction_horizon, p.action_horizon)
    .apply_params(&p.params, "policy.params")?;
    config.validate()?;
    Ok(config)
}

/// The files a training run writes into its output folder.
fn outputs(out: &Path) -> [PathBuf; 3] {
    [BEST_CHECKPOINT, LAST_CHECKPOINT, LOSS_CURVE].map(|f| out.join(f))
}

/// Descriptors (cached beside the dataset), then training into `out`. Without `resume`, the
/// checkpoints and loss curve of an earlier run in `out` are replaced: they are removed once
/// the descriptors are ready, just before training starts, so that a run killed early never
/// leaves them beside its own (`skil train` refuses them first unless `--overwrite`).
pub fn train_from_dataset(
    spec: &TaskSpec,
    registry: &Registry,
    dataset: &Path,
    reference: Option<&Path>,
    out: &Path,
    resume: bool,
    max_steps: Option<usize>,
) -> anyhow::Result<TrainReport> {
    let data = Dataset::open(dataset)?;
    let mut features = extractor(spec, registry)?;
    let ref_path = reference_path(spec, reference, Some(dataset));
    let reference = load_reference(&ref_path, features.as_ref()).with_context(|| {
        format!(
            "no usable reference; build it with `skil reference {} --dataset {}`",
            spec.path().display(),
            dataset.display()
        )
    })?;
    let bar = progress(data.meta().total_frames() as u64, "describing");
    let (cache, _) = DescriptorCache::load_or_compute(
        &data,
        features.as_mut(),
        &reference,
        &DepthConfig::default(),
        dt(spec),
        &mut |done, _| bar.set_position(done as u64),
    )?;
    bar.finish_and_clear();

    let n = reference.count();
    let dims = data.meta().dims;
    let config = policy_config(spec, n, dims.state, dims.action)?;
    let mut episodes = Vec::with_capacity(data.len());
    for (i, d) in cache.episodes().iter().enumerate() {
        let ep = data.load_episode(i)?;
        episodes.push(TrainEpisode::new(
            format!("episode_{i:05}"),
            n,
            dims.state,
            dims.action,
            d.as_slice().to_vec(),
            ep.state().to_vec(),
            ep.action().to_vec(),
        )?);
    }
    let train_spec = spec
        .policy
        .as_ref()
        .and_then(|p| p.train.clone())
        .context("the spec has no [policy.train] section")?;
    let mut settings = TrainSettings::from_spec(&train_spec, spec.task.seed);
    settings.max_steps = max_steps;

    let bar = crate::progress::bar(
        0,
        "train [{bar:30}] {pos}/{len} steps {msg} ({elapsed}, ETA {eta})",
    );
    let t0 = Instant::now();
    let mut on_step = |p: &skil_policy_skil::Progress| {
        bar.set_length(p.total_steps as u64);
        bar.set_position(p.step as u64);
        bar.set_message(format!(
            "loss {:.4} lr {:.2e} {:.0} samples/s{}",
            p.loss,
            p.lr,
            p.samples_per_sec,
            p.val_loss
                .map(|v| format!(" val {v:.4}"))
                .unwrap_or_default()
        ));
    };
    if !resume {
        super::outputs::remove_existing(&outputs(out))?;
    }
    let mut options = TrainOptions::new(out);
    options.resume = resume;
    options.spec_hash = Some(spec_hash(spec)?);
    options.progress = Some(&mut on_step);
    let report = train(&config, &settings, &episodes, options)?;
    bar.finish_and_clear();
    eprintln!("training took {:.1} s", t0.elapsed().as_secs_f64());
    Ok(report)
}
