//! The main job: collect → reference → describe → train → eval, with each stage skipped when
//! its output exists and is current: the dataset records the spec's dataset hash, the
//! checkpoint its spec hash (`skil_dataset::{dataset_hash, spec_hash}`, over the parsed content
//! of the spec and its `--set` overrides, so a comment changes neither and a `[policy.eval]`
//! edit re-runs only the evaluation), and the reference its backbone. The reference and the
//! descriptors are built only for a policy that reads keypoint descriptors.

use std::path::PathBuf;
use std::time::Instant;

use skil_core::plugin::Split;
use skil_core::spec::TaskSpec;
use skil_dataset::{dataset_hash, spec_hash};

use crate::Pipeline;
use crate::collect::{CollectOptions, collect, dataset_is_current};
use crate::eval::{EvalOptions, EvalReport, REPORT_MD, eval};
use crate::reference::{ReferenceOptions, reference};
use crate::spec::{extractor, load_reference, load_spec, run_dir};
use crate::train::{TrainOptions, train};
use crate::trainable::DatasetNeeds;

/// What the main job runs (`skil run`).
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Task spec (TOML) with `[expert]` and `[policy]` (and `[features]`, `[keypoints]` for a
    /// policy that reads descriptors).
    pub spec: PathBuf,
    /// Output folder (default: `runs/<task name>`).
    pub out: Option<PathBuf>,
    /// Demonstrations to collect (default: `[policy.train] demos`, else 10).
    pub demos: Option<usize>,
    /// Train this many steps at most (a quick run; the schedule is fitted to it).
    pub max_steps: Option<usize>,
    /// Evaluation episodes on the unseen test instances.
    pub eval_episodes: usize,
    /// Cap evaluation episodes at this many ticks (default: `[task] max_steps`).
    pub eval_max_steps: Option<u32>,
}

impl RunOptions {
    /// The whole job of `spec` as the spec says, 10 evaluation episodes, into `runs/<task>`.
    pub fn new(spec: impl Into<PathBuf>) -> Self {
        Self {
            spec: spec.into(),
            out: None,
            demos: None,
            max_steps: None,
            eval_episodes: 10,
            eval_max_steps: None,
        }
    }
}

/// What the main job did.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// The task's name.
    pub task: String,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// One line per stage: what it did or why it was skipped.
    pub log: Vec<String>,
    /// The evaluation's Markdown report.
    pub report: PathBuf,
    /// The evaluation.
    pub eval: EvalReport,
}

/// Fetches the DINOv2 weights `[features]` names into the cache when they are a fetchable
/// cache name the cache lacks: the main job is the first command a new user types. Paths and
/// other backbones are left to the plugin, which names what is missing.
fn ensure_backbone_weights(pipeline: &Pipeline, spec: &TaskSpec) -> anyhow::Result<()> {
    use skil_backbone_dinov2::{ExtractorOptions, PLUGIN, WeightsRef, weights};
    let Some(features) = spec.features.as_ref().filter(|f| f.plugin == PLUGIN) else {
        return Ok(());
    };
    let options = ExtractorOptions::from_params(&features.params)?;
    if let WeightsRef::Cached(name) = &options.weights
        && weights::source(name).is_some()
        && !options.weights.path(&options.home).exists()
    {
        pipeline.reporter().note(&format!(
            "fetching the backbone weights `{name}` into {} (once)",
            options.home.display()
        ));
        weights::fetch(name, &options.home)?;
    }
    Ok(())
}

/// Runs the main job.
pub fn run(pipeline: &Pipeline, args: &RunOptions) -> anyhow::Result<RunReport> {
    let t0 = Instant::now();
    let registry = pipeline.registry();
    let spec = load_spec(pipeline, &args.spec)?;
    let trainable = pipeline.trainables().for_spec(&spec)?;
    let keypoints = trainable.needs().contains(DatasetNeeds::DESCRIPTORS);
    if keypoints {
        ensure_backbone_weights(pipeline, &spec)?;
    }
    // Each stage is current when what it depends on is: the dataset on the spec without
    // [features], [keypoints] and [policy], the checkpoint on the spec without [policy.eval].
    let (data_hash, hash) = (dataset_hash(&spec)?, spec_hash(&spec)?);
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
    let mut log = Vec::new();

    // 1. Demonstrations.
    let current = dataset_is_current(&data, &data_hash, demos);
    if current {
        log.push(format!("collect    skipped: {} is current", data.display()));
    } else {
        collect(
            pipeline,
            &CollectOptions::new(&args.spec, &data)
                .episodes(demos)
                .overwrite(true),
        )?;
        log.push(format!(
            "collect    {demos} demonstrations into {}",
            data.display()
        ));
    }

    // 2. The reference, from the dataset's first frame (as the task's [keypoints.reference]).
    let reference_file = data.join("reference.safetensors");
    let ref_current = if keypoints {
        let features = extractor(&spec, registry)?;
        reference_file.exists() && load_reference(&spec, &reference_file, features.as_ref()).is_ok()
    } else {
        true
    };
    if !keypoints {
        // The policy reads no keypoints: there is no reference to build.
    } else if ref_current && current {
        log.push(format!(
            "reference  skipped: {} is current",
            reference_file.display()
        ));
    } else {
        // A reference that is there but stale (other weights, other spec) is replaced.
        reference(
            pipeline,
            &ReferenceOptions::new(&args.spec)
                .from_dataset(&data)
                .overwrite(true),
        )?;
        log.push(format!("reference  {}", reference_file.display()));
    }

    // 3 + 4. Descriptors (cached beside the dataset) and training.
    let policy_dir = data.join("policy");
    let best = policy_dir.join(trainable.best_checkpoint());
    let trained = trainable
        .recorded_spec_hash(&best)
        .map(|h| h.as_deref() == Some(hash.as_str()))
        .unwrap_or(false);
    if trained && ref_current && current && args.max_steps.is_none() {
        log.push(format!("train      skipped: {} is current", best.display()));
    } else {
        // Continue an interrupted training of this spec on the current dataset; anything else
        // in the folder was trained on other data or with other settings and is replaced.
        let last = policy_dir.join(trainable.last_checkpoint());
        let same_spec = trainable
            .recorded_spec_hash(&last)
            .is_ok_and(|h| h.as_deref() == Some(hash.as_str()));
        let resume = last.exists() && same_spec && ref_current && current;
        let mut options = TrainOptions::new(&args.spec, &data)
            .out(&policy_dir)
            .resume(resume)
            .overwrite(!resume);
        options.max_steps = args.max_steps;
        train(pipeline, &options)?;
        log.push(format!("train      {}", best.display()));
    }

    // 5. Evaluation on the unseen test instances; it always reruns: its report is rewritten.
    let eval_dir = out.join("eval");
    let mut options = EvalOptions::new(&args.spec, &best)
        .episodes(args.eval_episodes)
        .split(Split::Test)
        .out(&eval_dir)
        .overwrite(true);
    if keypoints {
        options.reference = Some(reference_file);
    }
    options.max_steps = args.eval_max_steps;
    let report = eval(pipeline, &options)?;
    let md = eval_dir.join(REPORT_MD);
    log.push(format!("eval       {}", md.display()));
    Ok(RunReport {
        task: spec.task.name.clone(),
        seconds: t0.elapsed().as_secs_f64(),
        log,
        report: md,
        eval: report,
    })
}
