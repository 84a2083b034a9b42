//! The interface a policy plugin implements so that the pipeline can train, check, evaluate and
//! benchmark it, and the registry of such plugins.
//!
//! A trainable policy is two things under one name: the policy factory in the plugin
//! [`Registry`] (kind `policy`), which the runtime calls with the spec's `[policy.params]` plus
//! `checkpoint = "PATH"` (and `spec_hash`, plus what [`TrainablePolicy::check_checkpoint`]
//! returns), and a [`TrainablePolicy`] in the [`TrainableRegistry`], which:
//!
//! 1. declares what it reads from a dataset ([`DatasetNeeds`]): the pipeline computes and
//!    caches keypoint descriptors only for a policy that reads them, and builds keypoint
//!    perception at evaluation only for such a policy;
//! 2. builds its trainer ([`PolicyTrainer`]) from the spec's `[policy]` section and the
//!    dataset's dimensions ([`TrainerSetup`]);
//! 3. trains on the dataset's episodes ([`TrainingData`]) into an output folder, reporting
//!    progress and resuming from its last checkpoint when asked ([`TrainRun`]);
//! 4. checks that a checkpoint fits the spec it is run with ([`CheckpointFit`]), and reads the
//!    spec hash a checkpoint records;
//! 5. gives the policies `skil bench` times alone ([`InferenceVariant`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::bail;
use skil_core::plugin::{Policy, Registry, RobotInfo, kind};
use skil_core::spec::{PolicySection, TaskSpec};
use skil_dataset::Dataset;

/// Which parts of a dataset a policy reads, as a set (`DESCRIPTORS | TRAJECTORIES`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct DatasetNeeds(u8);

impl DatasetNeeds {
    /// Nothing.
    pub const NONE: Self = Self(0);
    /// Robot states and actions per frame ([`TrainableEpisode::states`] / `actions`).
    pub const TRAJECTORIES: Self = Self(1);
    /// Keypoint descriptors per frame ([`TrainableEpisode::descriptors`]): the pipeline needs
    /// `[features]`, `[keypoints]` and the reference, computes the descriptors once and caches
    /// them beside the dataset; at evaluation the runtime runs keypoint perception.
    pub const DESCRIPTORS: Self = Self(1 << 1);
    /// Camera images (RGB): the trainer reads them from [`TrainingData::dataset`].
    pub const IMAGES: Self = Self(1 << 2);
    /// Point clouds (depth with the camera model): the trainer reads them from
    /// [`TrainingData::dataset`].
    pub const POINT_CLOUDS: Self = Self(1 << 3);
    /// 3-D keypoint trajectories per frame ([`TrainableEpisode::tracks`], made by `skil track`
    /// with the spec's `[tracker]` or `skil train --tracker`), for the demonstrations and for
    /// the action-free videos of another embodiment, which such a policy also receives
    /// ([`TrainingData::videos`]).
    pub const TRACKS: Self = Self(1 << 4);

    /// Whether every part of `other` is in `self`.
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }

    /// The parts of both.
    pub const fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }
}

impl std::ops::BitOr for DatasetNeeds {
    type Output = Self;

    fn bitor(self, other: Self) -> Self {
        self.union(other)
    }
}

/// What a trainer is built from.
#[derive(Debug, Clone, Copy)]
pub struct TrainerSetup<'a> {
    /// The whole spec (e.g. `[task] seed`, its path for messages).
    pub spec: &'a TaskSpec,
    /// Its `[policy]` section: horizons, preset, `params`, `[policy.train]`.
    pub policy: &'a PolicySection,
    /// Keypoints N of the reference, when the policy reads descriptors.
    pub keypoints: Option<usize>,
    /// The robot state dimension of the dataset.
    pub state_dim: usize,
    /// The action dimension of the dataset.
    pub action_dim: usize,
    /// Train this many optimiser steps at most (a quick run); `None`: as the spec says.
    pub max_steps: Option<usize>,
}

/// One dataset episode as a trainer receives it; buffers are row-major over frames.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainableEpisode {
    /// A stable label, `episode_00000`, …
    pub label: String,
    /// Its index in the dataset (for reading its images).
    pub index: usize,
    /// Frames T.
    pub frames: usize,
    /// Descriptors `[T, N, N + 3]`, when the policy reads them.
    pub descriptors: Option<Vec<f32>>,
    /// Robot states `[T, S]` (empty for a video without them).
    pub states: Vec<f32>,
    /// Actions `[T, A]` (empty for a video without them).
    pub actions: Vec<f32>,
    /// Base-frame positions of the reference's N keypoints `[T, N, 3]` in metres, from the
    /// dataset's trajectory labels, when the policy reads them; NaN where a point never had a
    /// depth reading up to that frame.
    pub tracks: Option<Vec<f32>>,
    /// The embodiment that performed it (`robot`, `human`, …).
    pub embodiment: String,
}

/// The dataset a trainer trains on.
pub struct TrainingData<'a> {
    /// The dataset folder (images, depth and camera models are read from here).
    pub dataset: &'a Dataset,
    /// The episodes with states and actions, in dataset order (action-free videos of another
    /// embodiment are left out).
    pub episodes: Vec<TrainableEpisode>,
    /// The action-free videos of another embodiment, in dataset order, for a policy that reads
    /// [`DatasetNeeds::TRACKS`] (empty for every other policy); their `states` and `actions`
    /// are empty.
    pub videos: Vec<TrainableEpisode>,
}

/// Progress after an optimiser step (or a fitting pass).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainProgress {
    /// Steps done.
    pub step: usize,
    /// Steps of the whole run.
    pub total_steps: usize,
    /// Training loss of the step.
    pub loss: f64,
    /// Learning rate of the step, for optimisers that have one.
    pub lr: Option<f64>,
    /// Training samples per second so far.
    pub samples_per_sec: Option<f64>,
    /// Validation loss, when computed after this step.
    pub val_loss: Option<f64>,
}

/// How one training run goes.
pub struct TrainRun<'a> {
    /// Folder of the checkpoints (the trainer creates it).
    pub out: &'a Path,
    /// Continue from the last checkpoint in `out` (an error when it is missing or was made
    /// with other settings); without it, `out` holds no earlier run's files.
    pub resume: bool,
    /// Hash of the task spec: record it in the checkpoints
    /// ([`TrainablePolicy::recorded_spec_hash`] reads it back).
    pub spec_hash: String,
    /// Call after every step.
    pub progress: &'a mut dyn FnMut(&TrainProgress),
}

/// What a training run did.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainSummary {
    /// Steps done (over all runs of a resumed training).
    pub steps: usize,
    /// Steps of the whole run.
    pub total_steps: usize,
    /// Training loss of the last step.
    pub last_loss: f64,
    /// Lowest validation loss and its step.
    pub best_val: Option<(f64, usize)>,
    /// Labels of the training episodes.
    pub train_episodes: Vec<String>,
    /// Labels of the validation episodes.
    pub val_episodes: Vec<String>,
    /// The checkpoint to evaluate (`None` when none was written yet).
    pub best_checkpoint: Option<PathBuf>,
    /// The checkpoint a resumed run continues from.
    pub last_checkpoint: PathBuf,
}

/// A trainer built by [`TrainablePolicy::trainer`].
pub trait PolicyTrainer {
    /// Trains on `data` as `run` says and writes the checkpoints into `run.out`.
    fn train(&mut self, data: TrainingData<'_>, run: TrainRun<'_>) -> anyhow::Result<TrainSummary>;
}

/// How a checkpoint fits the spec it is run with (see [`TrainablePolicy::check_checkpoint`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CheckpointFit {
    /// `[policy.params]` keys the policy factory receives beside `checkpoint` (keys the spec
    /// sets itself win), e.g. the dimensions it re-checks when it loads the file.
    pub factory_params: toml::Table,
    /// The spec hash the checkpoint records.
    pub spec_hash: Option<String>,
}

/// A policy `skil bench` times alone on one observation window.
pub struct InferenceVariant {
    /// Samples drawn per call (1: one sample).
    pub samples: usize,
    /// Denoising steps per call (0 for a policy that does not denoise).
    pub ddim_steps: usize,
    /// The policy, loaded from the checkpoint.
    pub policy: Box<dyn Policy>,
}

/// A policy plugin the pipeline can train (see the module's doc).
pub trait TrainablePolicy: Send + Sync {
    /// The policy plugin's name, as `[policy] plugin` names it.
    fn plugin(&self) -> &str;
    /// What the trainer reads from a dataset.
    fn needs(&self) -> DatasetNeeds;
    /// File name of the checkpoint to evaluate, in the training output folder.
    fn best_checkpoint(&self) -> &str;
    /// File name of the checkpoint a resumed run continues from.
    fn last_checkpoint(&self) -> &str;
    /// Every file a training run writes into its output folder (replaced only when asked).
    fn output_files(&self) -> Vec<String> {
        vec![
            self.best_checkpoint().to_string(),
            self.last_checkpoint().to_string(),
        ]
    }
    /// The trainer of the spec's `[policy]` section for a dataset of these dimensions; fails
    /// naming the spec key that is wrong.
    fn trainer(&self, setup: &TrainerSetup<'_>) -> anyhow::Result<Box<dyn PolicyTrainer>>;
    /// Reads `checkpoint` and checks that it can run with `spec` (dimensions, horizons,
    /// network settings): an error names the spec key and both values. `registry` creates the
    /// spec's robot when its dimensions are needed. The spec hash is compared by the pipeline.
    fn check_checkpoint(
        &self,
        spec: &TaskSpec,
        registry: &Registry,
        checkpoint: &Path,
    ) -> anyhow::Result<CheckpointFit>;
    /// The spec hash `checkpoint` records (`None`: it records none).
    fn recorded_spec_hash(&self, checkpoint: &Path) -> anyhow::Result<Option<String>>;
    /// The policies of `checkpoint` that `skil bench` times alone (e.g. one sample and the
    /// ensemble), in report order.
    fn inference_variants(&self, checkpoint: &Path) -> anyhow::Result<Vec<InferenceVariant>>;
}

/// The spec's robot plugin name and its dimensions (for [`TrainablePolicy::check_checkpoint`]);
/// fails at the spec's `robot.plugin` key when the robot cannot be created.
pub fn spec_robot(spec: &TaskSpec, registry: &Registry) -> anyhow::Result<(String, RobotInfo)> {
    let name = spec.plugin_name(&spec.robot.plugin);
    let robot = registry
        .create::<kind::RobotKind>(&name, &spec.robot.params)
        .map_err(|e| spec.error_at("robot.plugin", e.to_string()))?;
    Ok((name, robot.info()))
}

/// `[policy.params]` entries of integer dimensions, for [`CheckpointFit::factory_params`].
pub fn dimension_params(dims: &[(&str, usize)]) -> toml::Table {
    dims.iter()
        .map(|(k, v)| (k.to_string(), toml::Value::Integer(*v as i64)))
        .collect()
}

/// The trainable policies, by plugin name.
#[derive(Default)]
pub struct TrainableRegistry {
    policies: BTreeMap<String, Box<dyn TrainablePolicy>>,
}

impl std::fmt::Debug for TrainableRegistry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_set().entries(self.policies.keys()).finish()
    }
}

impl TrainableRegistry {
    /// No trainable policy.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `policy` under its plugin name; fails when that name is taken.
    pub fn register(&mut self, policy: impl TrainablePolicy + 'static) -> anyhow::Result<()> {
        let name = policy.plugin().to_string();
        if self.policies.contains_key(&name) {
            bail!("a trainable policy named `{name}` is already registered");
        }
        self.policies.insert(name, Box::new(policy));
        Ok(())
    }

    /// The trainable policy named `plugin`.
    pub fn get(&self, plugin: &str) -> Option<&dyn TrainablePolicy> {
        self.policies.get(plugin).map(Box::as_ref)
    }

    /// The names, sorted.
    pub fn names(&self) -> Vec<&str> {
        self.policies.keys().map(String::as_str).collect()
    }

    /// The trainable policy of the spec's `[policy]`; fails naming the plugin and the
    /// trainable ones when it is none of them.
    pub fn for_spec(&self, spec: &TaskSpec) -> anyhow::Result<&dyn TrainablePolicy> {
        let policy = spec
            .policy
            .as_ref()
            .ok_or_else(|| anyhow::anyhow!("the spec has no [policy] section"))?;
        let name = spec.plugin_name(&policy.plugin);
        self.get(&name).ok_or_else(|| {
            anyhow::anyhow!(
                "{}: [policy] plugin `{name}` is not a trainable policy (trainable: {})",
                spec.path().display(),
                self.names().join(", ")
            )
        })
    }
}
