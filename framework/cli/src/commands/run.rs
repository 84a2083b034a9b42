//! `skil run SPEC`: the main job — collect → reference → describe → train → eval — with each
//! stage skipped when its output exists and is current (same spec hash, same backbone), ending
//! with the report's path and a one-screen summary.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use skil_core::dataset::{Dataset, spec_hash};
use skil_core::plugin::Registry;
use skil_core::spec::TaskSpec;

use super::reference::{extractor, load_reference, load_spec, run_dir};

/// Arguments of `skil run`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML) with `[expert]`, `[features]`, `[keypoints]` and `[policy]`.
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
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
}

/// A count of at least 1 (0 demonstrations, steps or episodes is a usage error).
fn positive() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(1..)
}

/// One command line of a stage, parsed like the user's own.
#[derive(Parser, Debug)]
#[command(no_binary_name = true)]
struct Stage<A: clap::Args> {
    #[command(flatten)]
    args: A,
}

fn parse<A: clap::Args>(words: &[String]) -> anyhow::Result<A> {
    Ok(Stage::<A>::try_parse_from(words)
        .with_context(|| format!("internal stage arguments {words:?}"))?
        .args)
}

fn path(p: &Path) -> String {
    p.display().to_string()
}

/// Fetches the DINOv2 weights `[features]` names into the cache when they are a fetchable
/// cache name the cache lacks: `skil run` is the first command a new user types. Paths and
/// other backbones are left to the plugin, which names what is missing.
fn ensure_backbone_weights(spec: &TaskSpec) -> anyhow::Result<()> {
    use skil_backbone_dinov2::{ExtractorOptions, PLUGIN, WeightsRef, weights};
    let Some(features) = spec.features.as_ref().filter(|f| f.plugin == PLUGIN) else {
        return Ok(());
    };
    let options = ExtractorOptions::from_params(&features.params)?;
    if let WeightsRef::Cached(name) = &options.weights
        && weights::source(name).is_some()
        && !options.weights.path(&options.home).exists()
    {
        println!(
            "fetching the backbone weights `{name}` into {} (once)",
            options.home.display()
        );
        weights::fetch(name, &options.home)?;
    }
    Ok(())
}

/// Runs the main job.
pub fn run(args: &Args, registry: &Registry) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let spec = load_spec(&args.spec, registry)?;
    ensure_backbone_weights(&spec)?;
    let hash = spec_hash(&spec)?;
    let out = args.out.clone().unwrap_or_else(|| run_dir(&spec));
    let data = out.join("data");
    let demos = args
        .demos
        .or_else(|| {
            spec.policy
                .as_ref()
                .and_then(|p| p.train.as_ref())
                .map(|t| t.demos)
        })
        .unwrap_or(10);
    let spec_s = path(&args.spec);
    let mut log = Vec::new();

    // 1. Demonstrations.
    let current = Dataset::open(&data)
        .map(|d| d.meta().spec_hash == hash && d.len() >= demos)
        .unwrap_or(false);
    if current {
        log.push(format!("collect    skipped: {} is current", data.display()));
    } else {
        let a = parse::<super::collect::Args>(&[
            spec_s.clone(),
            "--episodes".into(),
            demos.to_string(),
            "--out".into(),
            path(&data),
            "--overwrite".into(),
        ])?;
        super::collect::run(&a, registry)?;
        log.push(format!(
            "collect    {demos} demonstrations into {}",
            data.display()
        ));
    }

    // 2. The reference, from the dataset's first frame (as the task's [keypoints.reference]).
    let reference = data.join("reference.safetensors");
    let ref_current = {
        let features = extractor(&spec, registry)?;
        reference.exists() && load_reference(&reference, features.as_ref()).is_ok()
    };
    if ref_current && current {
        log.push(format!(
            "reference  skipped: {} is current",
            reference.display()
        ));
    } else {
        let a =
            // A reference that is there but stale (other weights, other spec) is replaced.
            parse::<super::reference::Args>(&[
                spec_s.clone(),
                "--dataset".into(),
                path(&data),
                "--overwrite".into(),
            ])?;
        super::reference::run(&a, registry)?;
        log.push(format!("reference  {}", reference.display()));
    }

    // 3 + 4. Descriptors (cached beside the dataset) and training.
    let policy_dir = data.join("policy");
    let best = policy_dir.join(skil_policy_skil::BEST_CHECKPOINT);
    let trained = skil_policy_skil::Checkpoint::read(&best)
        .map(|c| c.expect_spec_hash(&hash).is_ok())
        .unwrap_or(false);
    if trained && ref_current && current && args.max_steps.is_none() {
        log.push(format!("train      skipped: {} is current", best.display()));
    } else {
        let mut words = vec![
            spec_s.clone(),
            "--dataset".into(),
            path(&data),
            "--out".into(),
            path(&policy_dir),
        ];
        if let Some(n) = args.max_steps {
            words.extend(["--max-steps".into(), n.to_string()]);
        }
        // Continue an interrupted training of the current dataset; anything else in the
        // folder was trained on other data or another spec and is replaced.
        if policy_dir.join(skil_policy_skil::LAST_CHECKPOINT).exists() && ref_current && current {
            words.push("--resume".into());
        } else {
            words.push("--overwrite".into());
        }
        super::train::run(&parse::<super::train::Args>(&words)?, registry)?;
        log.push(format!("train      {}", best.display()));
    }

    // 5. Evaluation on the unseen test instances.
    let eval_dir = out.join("eval");
    let mut words = vec![
        spec_s,
        "--checkpoint".into(),
        path(&best),
        "--reference".into(),
        path(&reference),
        "--episodes".into(),
        args.eval_episodes.to_string(),
        "--split".into(),
        "test".into(),
        "--out".into(),
        path(&eval_dir),
        // The evaluation always reruns: its report is rewritten.
        "--overwrite".into(),
    ];
    if let Some(n) = args.eval_max_steps {
        words.extend(["--max-steps".into(), n.to_string()]);
    }
    super::eval::run(&parse::<super::eval::Args>(&words)?, registry)?;
    log.push(format!(
        "eval       {}",
        eval_dir.join("report.md").display()
    ));

    println!(
        "\n== skil run {} ({:.0} s)",
        spec.task.name,
        t0.elapsed().as_secs_f64()
    );
    for l in log {
        println!("  {l}");
    }
    println!("report: {}", eval_dir.join("report.md").display());
    Ok(ExitCode::SUCCESS)
}
