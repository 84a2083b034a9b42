//! Train: the policy of `[policy] plugin` (any [`TrainablePolicy`]) on a dataset, with the
//! descriptors it reads computed and cached first, progress, periodic checkpoints and resume
//! as the policy implements them.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use skil_core::spec::TaskSpec;
use skil_dataset::{Dataset, spec_hash};

use crate::Pipeline;
use crate::describe::descriptors;
use crate::report::{ProgressEvent, Stage, StageReport};
use crate::spec::{extractor, load_reference, load_spec, reference_path};
use crate::track_file::read_tracks;
use crate::trainable::{
    DatasetNeeds, TrainProgress, TrainRun, TrainSummary, TrainableEpisode, TrainablePolicy,
    TrainerSetup, TrainingData,
};

/// What to train on and where to write it (`skil train`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOptions {
    /// Task spec (TOML) with `[policy]` (and `[features]`, `[keypoints]` for a policy that
    /// reads descriptors).
    pub spec: PathBuf,
    /// The dataset (from collect).
    pub dataset: PathBuf,
    /// The reference (default: `DIR/reference.safetensors`).
    pub reference: Option<PathBuf>,
    /// Output folder for checkpoints (default: `DIR/policy`).
    pub out: Option<PathBuf>,
    /// Continue from the last checkpoint in the output folder.
    pub resume: bool,
    /// Replace the checkpoints of an earlier run in the output folder (they are removed before
    /// training starts).
    pub overwrite: bool,
    /// Train this many optimiser steps at most (a quick run; resuming needs the same value).
    pub max_steps: Option<usize>,
    /// Train on the first this many episodes of the dataset only (default: all of them), so
    /// runs with 10, 20 and 30 demonstrations can share one dataset of 30.
    pub demos: Option<usize>,
    /// The tracker whose trajectory labels a policy that reads them trains on (default: the
    /// spec's `[tracker] plugin`).
    pub tracker: Option<String>,
}

impl TrainOptions {
    /// Train on `dataset` of `spec` into `DIR/policy`, refusing to replace an earlier run.
    pub fn new(spec: impl Into<PathBuf>, dataset: impl Into<PathBuf>) -> Self {
        Self {
            spec: spec.into(),
            dataset: dataset.into(),
            reference: None,
            out: None,
            resume: false,
            overwrite: false,
            max_steps: None,
            demos: None,
            tracker: None,
        }
    }

    /// The same into `out`.
    pub fn out(mut self, out: impl Into<PathBuf>) -> Self {
        self.out = Some(out.into());
        self
    }

    /// The same, at most `steps` optimiser steps.
    pub fn max_steps(mut self, steps: usize) -> Self {
        self.max_steps = Some(steps);
        self
    }

    /// The same, on the first `n` episodes of the dataset only.
    pub fn demos(mut self, n: usize) -> Self {
        self.demos = Some(n);
        self
    }

    /// The same, replacing an earlier run.
    pub fn overwrite(mut self, overwrite: bool) -> Self {
        self.overwrite = overwrite;
        self
    }

    /// The same, continuing an earlier run.
    pub fn resume(mut self, resume: bool) -> Self {
        self.resume = resume;
        self
    }
}

/// What [`train()`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainReport {
    /// The policy plugin trained.
    pub plugin: String,
    /// The output folder.
    pub out: PathBuf,
    /// What the trainer reported.
    pub summary: TrainSummary,
    /// Wall-clock seconds of the training itself (descriptors excluded).
    pub seconds: f64,
}

/// The files a training run of `trainable` writes into `out`.
fn outputs(trainable: &dyn TrainablePolicy, out: &Path) -> Vec<PathBuf> {
    trainable
        .output_files()
        .iter()
        .map(|f| out.join(f))
        .collect()
}

/// Trains the spec's policy on the dataset.
pub fn train(pipeline: &Pipeline, args: &TrainOptions) -> anyhow::Result<TrainReport> {
    let spec = load_spec(pipeline, &args.spec)?;
    let trainable = pipeline.trainables().for_spec(&spec)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.dataset.join("policy"));
    if !args.resume && !args.overwrite {
        crate::outputs::refuse_existing(
            &outputs(trainable, &out),
            &format!(
                "--resume to continue that run from {}, --overwrite to replace it",
                trainable.last_checkpoint()
            ),
        )?;
    }
    let report = train_from_dataset(pipeline, &spec, trainable, args, &out)?;
    pipeline.reporter().stage_done(StageReport::Train(&report));
    Ok(report)
}

/// Descriptors (when the policy reads them; cached beside the dataset), then training into
/// `out`. Without `resume`, the files of an earlier run in `out` are replaced: they are removed
/// once the descriptors are ready, just before training starts, so that a run killed early
/// never leaves them beside its own ([`train()`] refuses them first unless `overwrite`).
fn train_from_dataset(
    pipeline: &Pipeline,
    spec: &TaskSpec,
    trainable: &dyn TrainablePolicy,
    args: &TrainOptions,
    out: &Path,
) -> anyhow::Result<TrainReport> {
    let (dataset, resume) = (args.dataset.as_path(), args.resume);
    let data = Dataset::open(dataset)?;
    let needs = trainable.needs();
    // A policy learns actions from the episodes that have them; videos of another embodiment
    // (human demonstrations, no state or actions) go only to a policy that learns from
    // trajectory labels.
    let reads_videos = needs.contains(DatasetNeeds::TRACKS);
    let (acted, videos): (Vec<usize>, Vec<usize>) =
        (0..data.len()).partition(|&i| data.meta().episodes[i].is_demonstration());
    if !videos.is_empty() && !reads_videos {
        pipeline.reporter().note(&format!(
            "{}: skipping {} of {} episodes that have no robot state or actions (videos \
             of another embodiment: {})",
            dataset.display(),
            videos.len(),
            data.len(),
            embodiments_without_actions(&data)
        ));
    }
    let train_spec = spec.policy.as_ref().and_then(|p| p.train.as_ref());
    let (key, requested) = match (args.demos, train_spec.and_then(|t| t.robot_demos)) {
        (Some(n), _) => ("demos", Some(n)),
        (None, n) => ("policy.train.robot_demos", n),
    };
    let used = first_episodes(&acted, requested, key, "episodes with actions", dataset, 1)?;
    if used.is_empty() {
        anyhow::bail!(
            "the dataset {} has no episodes with robot state and actions to train on",
            dataset.display()
        );
    }
    let used_videos = if reads_videos {
        first_episodes(
            &videos,
            train_spec.and_then(|t| t.human_demos),
            "policy.train.human_demos",
            "videos without actions",
            dataset,
            0,
        )?
    } else {
        &[]
    };
    let mut cache = None;
    let mut keypoints = None;
    let mut fingerprint = None;
    if needs.contains(DatasetNeeds::DESCRIPTORS) || reads_videos {
        let mut features = extractor(spec, pipeline.registry())?;
        let ref_path = reference_path(spec, args.reference.as_deref(), Some(dataset));
        let reference = load_reference(spec, &ref_path, features.as_ref()).with_context(|| {
            format!(
                "no usable reference; build it with `skil reference {} --dataset {}`",
                spec.path().display(),
                dataset.display()
            )
        })?;
        fingerprint = Some(reference.fingerprint());
        keypoints = Some(reference.count());
        if needs.contains(DatasetNeeds::DESCRIPTORS) {
            let (c, _) = descriptors(
                spec,
                &data,
                features.as_mut(),
                &reference,
                pipeline.reporter(),
            )?;
            cache = Some(c);
        }
    }
    let tracks = match fingerprint.filter(|_| reads_videos) {
        None => None,
        Some(fingerprint) => {
            let tracker = args
                .tracker
                .clone()
                .or_else(|| spec.tracker.as_ref().map(|t| t.plugin.clone()))
                .with_context(|| {
                    format!(
                        "the `{}` policy trains on trajectory labels: name their tracker in the \
                         spec's [tracker] plugin or with --tracker, and make them with `skil \
                         track`",
                        trainable.plugin()
                    )
                })?;
            let last = used.iter().chain(used_videos).max().map_or(0, |i| i + 1);
            Some(read_tracks(&data, dataset, &tracker, &fingerprint, last)?)
        }
    };

    let dims = data.meta().dims;
    let policy = spec
        .policy
        .as_ref()
        .context("the spec has no [policy] section")?;
    let mut trainer = trainable.trainer(&TrainerSetup {
        spec,
        policy,
        keypoints,
        state_dim: dims.state,
        action_dim: dims.action,
        max_steps: args.max_steps,
    })?;
    let episode = |i: usize| -> anyhow::Result<TrainableEpisode> {
        let meta = &data.meta().episodes[i];
        let (states, actions) = if meta.is_demonstration() {
            let ep = data.load_episode(i)?;
            (ep.state().to_vec(), ep.action().to_vec())
        } else {
            (Vec::new(), Vec::new())
        };
        Ok(TrainableEpisode {
            label: format!("episode_{i:05}"),
            index: i,
            frames: meta.frames,
            descriptors: cache.as_ref().map(|c| c.episodes()[i].as_slice().to_vec()),
            states,
            actions,
            tracks: tracks.as_ref().map(|t| t.episodes[i].positions.clone()),
            embodiment: meta.embodiment.clone(),
        })
    };
    let episodes = used.iter().map(|&i| episode(i)).collect::<Result<_, _>>()?;
    let videos = used_videos
        .iter()
        .map(|&i| episode(i))
        .collect::<Result<_, _>>()?;

    let reporter = pipeline.reporter();
    let t0 = Instant::now();
    let mut on_step = |p: &TrainProgress| {
        let message = format!(
            "loss {:.4}{}{}{}",
            p.loss,
            p.lr.map(|lr| format!(" lr {lr:.2e}")).unwrap_or_default(),
            p.samples_per_sec
                .map(|s| format!(" {s:.0} samples/s"))
                .unwrap_or_default(),
            p.val_loss
                .map(|v| format!(" val {v:.4}"))
                .unwrap_or_default()
        );
        reporter.progress(&ProgressEvent {
            stage: Stage::Train,
            done: p.step as u64,
            total: p.total_steps as u64,
            message: &message,
        });
        for o in pipeline.observers() {
            o.train_step(p);
        }
    };
    if !resume {
        crate::outputs::remove_existing(&outputs(trainable, out))?;
    }
    let summary = trainer.train(
        TrainingData {
            dataset: &data,
            episodes,
            videos,
        },
        TrainRun {
            out,
            resume,
            spec_hash: spec_hash(spec)?,
            progress: &mut on_step,
        },
    );
    reporter.progress_done(Stage::Train);
    Ok(TrainReport {
        plugin: trainable.plugin().to_string(),
        out: out.to_path_buf(),
        summary: summary?,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The first `requested` of `available` (all of them when `None`), failing at `key` when the
/// dataset has fewer or fewer than `min` are asked for.
fn first_episodes<'a>(
    available: &'a [usize],
    requested: Option<usize>,
    key: &str,
    what: &str,
    dataset: &Path,
    min: usize,
) -> anyhow::Result<&'a [usize]> {
    match requested {
        None => Ok(available),
        Some(n) if n >= min && n <= available.len() => Ok(&available[..n]),
        Some(n) => anyhow::bail!(
            "{key} = {n}: the dataset {} has {len} {what} (use {min} to {len})",
            dataset.display(),
            len = available.len()
        ),
    }
}

/// The embodiments of `data`'s episodes without actions, e.g. `human`.
fn embodiments_without_actions(data: &Dataset) -> String {
    let mut names: Vec<&str> = data
        .meta()
        .episodes
        .iter()
        .filter(|e| !e.is_demonstration())
        .map(|e| e.embodiment.as_str())
        .collect();
    names.sort_unstable();
    names.dedup();
    names.join(", ")
}
