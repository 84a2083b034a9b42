//! Collect: a task's scripted expert in the simulator, its demonstrations written as a dataset
//! folder (successful episodes only unless `keep_failures`).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use skil_core::plugin::Split;
use skil_core::spec::TaskSpec;
use skil_sim::{CollectOptions as SimCollectOptions, Embodiment, SimRun, collect as sim_collect};

use crate::Pipeline;
use crate::report::{ProgressEvent, Stage, StageReport};
use crate::spec::load_spec;

/// What to collect (`skil collect`).
#[derive(Debug, Clone, PartialEq)]
pub struct CollectOptions {
    /// Task spec (TOML) with an `[[expert.phase]]` program.
    pub spec: PathBuf,
    /// Successful episodes to write (≥ 1).
    pub episodes: usize,
    /// Object instances: the task's training or unseen test instances.
    pub split: Split,
    /// The paper's situation: 0 none, 1 distractors, 2 colours, 3 both.
    pub situation: u8,
    /// Seed of the first episode (episode k tries seeds from `seed + k` on).
    pub seed: u64,
    /// Output folder.
    pub out: PathBuf,
    /// Keep failed expert episodes too (marked `success: false` in meta.json).
    pub keep_failures: bool,
    /// Replace the dataset in a non-empty folder.
    pub overwrite: bool,
    /// Add the episodes after those of the dataset in `out` (same task, spec, robot, camera).
    pub append: bool,
    /// Who performs the expert program: the spec's robot, or a human hand whose episodes are
    /// videos without state or actions (SKIL-H's human demonstrations).
    pub embodiment: Embodiment,
}

impl CollectOptions {
    /// 10 training-split episodes of `spec` from seed 0, situation 0, into `out`.
    pub fn new(spec: impl Into<PathBuf>, out: impl Into<PathBuf>) -> Self {
        Self {
            spec: spec.into(),
            episodes: 10,
            split: Split::Train,
            situation: 0,
            seed: 0,
            out: out.into(),
            keep_failures: false,
            overwrite: false,
            append: false,
            embodiment: Embodiment::Robot,
        }
    }

    /// The same performed by `embodiment`.
    pub fn embodiment(mut self, embodiment: Embodiment) -> Self {
        self.embodiment = embodiment;
        self
    }

    /// The same with `episodes` episodes.
    pub fn episodes(mut self, episodes: usize) -> Self {
        self.episodes = episodes;
        self
    }

    /// The same, replacing a dataset in the output folder.
    pub fn overwrite(mut self, overwrite: bool) -> Self {
        self.overwrite = overwrite;
        self
    }
}

/// What [`collect()`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectReport {
    /// The task's name.
    pub task: String,
    /// The dataset folder.
    pub out: PathBuf,
    /// Episodes written.
    pub written: usize,
    /// Expert episodes tried.
    pub attempts: usize,
    /// Of them, successful.
    pub successes: usize,
    /// Frames written.
    pub frames: usize,
    /// Bytes of the episode files.
    pub bytes: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// The failed attempts: seed and reason.
    pub failures: Vec<(u64, String)>,
}

/// Runs the expert and writes the dataset.
pub fn collect(pipeline: &Pipeline, args: &CollectOptions) -> anyhow::Result<CollectReport> {
    let registry = pipeline.registry();
    let spec: TaskSpec = load_spec(pipeline, &args.spec)?;
    if crate::remote::is_remote(&spec) {
        if args.embodiment != Embodiment::Robot || args.append {
            anyhow::bail!(
                "{}: a remote environment is performed by its own robot into a new dataset; \
                 the human embodiment and --append are simulator-only",
                args.spec.display()
            );
        }
        return crate::remote::collect(pipeline, &spec, args);
    }
    let mut task = SimRun::for_embodiment(&spec, registry, args.embodiment)
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("building the simulator of {}", args.spec.display()))?;
    if !task.has_expert() {
        anyhow::bail!(
            "{}: the spec has no [[expert.phase]] program to collect demonstrations with",
            args.spec.display()
        );
    }
    pipeline.attach_observers(task.runtime_mut())?;
    let options = SimCollectOptions {
        episodes: args.episodes,
        split: args.split,
        situation: args.situation,
        seed: args.seed,
        keep_failures: args.keep_failures,
        overwrite: args.overwrite,
        append: args.append,
        max_attempts: 0,
    };
    let reporter = pipeline.reporter();
    let t0 = Instant::now();
    let summary = sim_collect(
        &spec,
        &mut task,
        &args.out,
        &options,
        |written, attempts, _| {
            reporter.progress(&ProgressEvent {
                stage: Stage::Collect,
                done: written as u64,
                total: args.episodes as u64,
                message: &format!("({attempts} tried)"),
            });
        },
    );
    reporter.progress_done(Stage::Collect);
    let summary = summary.with_context(|| format!("collecting into {}", args.out.display()))?;
    let report = CollectReport {
        task: spec.task.name.clone(),
        out: args.out.clone(),
        written: summary.written,
        attempts: summary.attempts,
        successes: summary.successes,
        frames: summary.frames,
        bytes: summary.bytes,
        seconds: t0.elapsed().as_secs_f64(),
        failures: summary.failures,
    };
    reporter.stage_done(StageReport::Collect(&report));
    Ok(report)
}

/// Whether the dataset in `dir` was collected with a spec of dataset hash `hash`
/// ([`skil_dataset::dataset_hash`]) and holds at least `episodes` episodes (so `skil run` and
/// `skil sweep` need not collect it again).
pub fn dataset_is_current(dir: &std::path::Path, hash: &str, episodes: usize) -> bool {
    skil_dataset::Dataset::open(dir)
        .is_ok_and(|d| d.meta().spec_hash == hash && d.len() >= episodes)
}
