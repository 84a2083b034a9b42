//! A third-party trainable policy for SKIL: k-nearest-neighbour behaviour cloning on the
//! robot state. It is what a policy author writes to have `skil train`, `eval`, `bench` and
//! `run` work for their policy, using the public pipeline API only:
//!
//! - a [`Policy`] ([`KnnPolicy`]) and its factory, registered in the plugin [`Registry`] under
//!   [`PLUGIN_NAME`]; the pipeline gives the factory the checkpoint in its context and `spec_hash`;
//! - a [`TrainablePolicy`] ([`KnnTrainable`]) registered in the [`TrainableRegistry`]: it reads
//!   trajectories only ([`DatasetNeeds::TRAJECTORIES`], so no backbone, reference or
//!   descriptors are needed), fits its model from `[policy.params] k` and `[policy.train]
//!   validation_fraction`, writes `knn.json`, and checks a checkpoint against the spec;
//! - [`register`], which does both; `src/main.rs` is then a whole `skil` binary with the
//!   policy: `skil_cli::main_with(knn_policy::register)`.
//!
//! The model: each training frame t stores the normalised robot state s_t and the chunk of the
//! next T_a actions a_t … a_{t+T_a−1} (the last action repeated past the episode's end). A
//! prediction averages the chunks of the k stored states nearest to the current state
//! (Euclidean distance after per-dimension standardisation). The validation loss is the mean
//! squared error of those predictions on the held-out episodes.

#![warn(missing_docs)]

mod checkpoint;
mod model;

use std::path::Path;

use anyhow::{Context, bail};
use skil_core::plugin::{
    ParamDoc, ParamReader, PluginError, PluginResult, Policy, PolicyInfo, Registry, kind,
};
use skil_core::spec::TaskSpec;
use skil_core::types::{ActionChunk, ObsWindow};
use skil_pipeline::trainable::CheckpointFit;
use skil_pipeline::{
    DatasetNeeds, InferenceVariant, PolicyTrainer, TrainProgress, TrainRun, TrainSummary,
    TrainablePolicy, TrainableRegistry, TrainerSetup, TrainingData,
};

pub use checkpoint::KnnCheckpoint;
pub use model::KnnModel;

/// The plugin name (`[policy] plugin = "knn"`).
pub const PLUGIN_NAME: &str = "knn";

/// The checkpoint file in the training output folder (the best and the last are one file: a
/// fit has no intermediate states).
pub const CHECKPOINT: &str = "knn.json";

/// Neighbours averaged when `[policy.params] k` is not given.
pub const DEFAULT_K: usize = 5;

/// Registers the `knn` policy factory in `registry` and its trainer in `trainables`.
pub fn register(registry: &Registry, trainables: &mut TrainableRegistry) -> anyhow::Result<()> {
    register_policy(registry)?;
    trainables.register(KnnTrainable)
}

/// Registers the `knn` policy factory: parameters `checkpoint` (required), `spec_hash` (the
/// checkpoint must record it when given) and `k` (read at training only).
pub fn register_policy(registry: &Registry) -> PluginResult<()> {
    let docs = vec![
        ParamDoc::new(
            "checkpoint",
            "path",
            "(required)",
            "fitted model (knn.json)",
        ),
        ParamDoc::new(
            "spec_hash",
            "string",
            "(none)",
            "the checkpoint must record this task-spec hash",
        ),
        ParamDoc::new(
            "k",
            "integer ≥ 1",
            "5",
            "neighbours averaged (fixed at training)",
        ),
    ];
    registry.register::<kind::PolicyKind>(
        PLUGIN_NAME,
        "k-nearest-neighbour behaviour cloning on the robot state (example third-party policy)",
        docs,
        |ctx| {
            let mut p = ParamReader::new(ctx, "policy.params");
            let named = p.str_opt("checkpoint")?.map(Path::new);
            // A checkpoint the caller gives (`skil eval --checkpoint`) wins over the params'.
            let path = ctx
                .checkpoint()
                .or(named)
                .ok_or_else(|| p.invalid("checkpoint", "required: path of a fitted knn.json"))?;
            let spec_hash = p.str_opt("spec_hash")?;
            let _ = p.value("k");
            p.finish()?;
            let fail = |e: anyhow::Error| PluginError::failed(PLUGIN_NAME, format!("{e:#}"));
            let ckpt = KnnCheckpoint::read(path).map_err(fail)?;
            if let Some(h) = spec_hash
                && ckpt.spec_hash.as_deref() != Some(h)
            {
                return Err(fail(anyhow::anyhow!(
                    "{} records spec hash {:?}, expected {h}",
                    path.display(),
                    ckpt.spec_hash
                )));
            }
            Ok(Box::new(KnnPolicy::new(ckpt)) as Box<dyn Policy>)
        },
    )
}

/// The fitted policy: the chunk of the nearest stored states to the latest robot state.
#[derive(Debug, Clone)]
pub struct KnnPolicy {
    checkpoint: KnnCheckpoint,
}

impl KnnPolicy {
    /// The policy of a checkpoint.
    pub fn new(checkpoint: KnnCheckpoint) -> Self {
        Self { checkpoint }
    }
}

impl Policy for KnnPolicy {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: self.checkpoint.obs_horizon,
            action_horizon: self.checkpoint.model.action_horizon,
            action_dim: self.checkpoint.model.action_dim,
        }
    }

    fn reset(&mut self) {}

    fn act(&mut self, obs: &ObsWindow) -> PluginResult<ActionChunk> {
        let latest = obs
            .latest()
            .ok_or_else(|| PluginError::failed(PLUGIN_NAME, "no observation yet"))?;
        let chunk = self
            .checkpoint
            .model
            .predict(&latest.robot_state)
            .map_err(|e| PluginError::failed(PLUGIN_NAME, e))?;
        ActionChunk::from_raw(self.checkpoint.model.action_dim, chunk)
            .map_err(|e| PluginError::failed(PLUGIN_NAME, e))
    }
}

/// The `knn` policy for the pipeline (see the crate's doc).
#[derive(Debug, Clone, Copy, Default)]
pub struct KnnTrainable;

impl TrainablePolicy for KnnTrainable {
    fn plugin(&self) -> &str {
        PLUGIN_NAME
    }

    fn needs(&self) -> DatasetNeeds {
        DatasetNeeds::TRAJECTORIES
    }

    fn best_checkpoint(&self) -> &str {
        CHECKPOINT
    }

    fn last_checkpoint(&self) -> &str {
        CHECKPOINT
    }

    fn output_files(&self) -> Vec<String> {
        vec![CHECKPOINT.to_string()]
    }

    fn trainer(&self, setup: &TrainerSetup<'_>) -> anyhow::Result<Box<dyn PolicyTrainer>> {
        let mut p = ParamReader::new(&setup.policy.params, "policy.params");
        let k = p.usize("k", DEFAULT_K)?;
        p.finish()?;
        if k == 0 {
            bail!(
                "{}: [policy.params] k = 0: at least one neighbour is needed",
                setup.spec.path().display()
            );
        }
        Ok(Box::new(KnnTrainer {
            k,
            obs_horizon: setup.policy.obs_horizon,
            action_horizon: setup.policy.action_horizon,
            state_dim: setup.state_dim,
            action_dim: setup.action_dim,
            validation_fraction: setup
                .policy
                .train
                .as_ref()
                .map_or(0.0, |t| t.validation_fraction),
        }))
    }

    fn check_checkpoint(
        &self,
        spec: &TaskSpec,
        registry: &Registry,
        checkpoint: &Path,
    ) -> anyhow::Result<CheckpointFit> {
        let ckpt = KnnCheckpoint::read(checkpoint)?;
        let policy = spec
            .policy
            .as_ref()
            .context("the spec has no [policy] section")?;
        let robot_name = spec.plugin_name(&spec.robot.plugin);
        let robot = registry
            .create::<kind::RobotKind>(&robot_name, &spec.robot.params)
            .map_err(|e| spec.error_at("robot.plugin", e.to_string()))?
            .info();
        for (what, ours, theirs) in [
            (
                format!("the robot state dimension ([robot] plugin `{robot_name}`)"),
                robot.state_dim,
                ckpt.model.state_dim,
            ),
            (
                format!("the robot action dimension ([robot] plugin `{robot_name}`)"),
                robot.action_dim,
                ckpt.model.action_dim,
            ),
            (
                "[policy] action_horizon".to_string(),
                policy.action_horizon,
                ckpt.model.action_horizon,
            ),
            (
                "[policy] obs_horizon".to_string(),
                policy.obs_horizon,
                ckpt.obs_horizon,
            ),
        ] {
            if ours != theirs {
                bail!(
                    "checkpoint {}: {what} is {theirs} in the checkpoint but {ours} in {}",
                    checkpoint.display(),
                    spec.path().display()
                );
            }
        }
        Ok(CheckpointFit {
            factory_params: toml::Table::new(),
            spec_hash: ckpt.spec_hash,
        })
    }

    fn recorded_spec_hash(&self, checkpoint: &Path) -> anyhow::Result<Option<String>> {
        Ok(KnnCheckpoint::read(checkpoint)?.spec_hash)
    }

    fn inference_variants(&self, checkpoint: &Path) -> anyhow::Result<Vec<InferenceVariant>> {
        Ok(vec![InferenceVariant {
            samples: 1,
            ddim_steps: 0,
            policy: Box::new(KnnPolicy::new(KnnCheckpoint::read(checkpoint)?)),
        }])
    }
}

/// Fits a [`KnnModel`] to a dataset.
struct KnnTrainer {
    k: usize,
    obs_horizon: usize,
    action_horizon: usize,
    state_dim: usize,
    action_dim: usize,
    validation_fraction: f64,
}

impl PolicyTrainer for KnnTrainer {
    fn train(&mut self, data: TrainingData<'_>, run: TrainRun<'_>) -> anyhow::Result<TrainSummary> {
        let file = run.out.join(CHECKPOINT);
        let episodes = data.episodes;
        // The last round(fraction · E) episodes validate (at least one when there are two or
        // more and the fraction is positive; never all of them).
        let count = episodes.len();
        let n_val = if count < 2 || self.validation_fraction <= 0.0 {
            0
        } else {
            ((count as f64 * self.validation_fraction).round() as usize).clamp(1, count - 1)
        };
        let (train, val) = episodes.split_at(count - n_val);
        let labels = |e: &[skil_pipeline::TrainableEpisode]| -> Vec<String> {
            e.iter().map(|e| e.label.clone()).collect()
        };
        let checkpoint = if run.resume {
            // A fit is one step: resuming finds it done, if it was made with these settings.
            let ckpt = KnnCheckpoint::read(&file)
                .with_context(|| format!("cannot resume from {}", file.display()))?;
            if ckpt.model.k != self.k || ckpt.model.action_horizon != self.action_horizon {
                bail!(
                    "cannot resume from {}: fitted with k = {}, action_horizon = {}; the spec \
                     says k = {}, action_horizon = {}",
                    file.display(),
                    ckpt.model.k,
                    ckpt.model.action_horizon,
                    self.k,
                    self.action_horizon
                );
            }
            ckpt
        } else {
            let model = KnnModel::fit(
                train,
                self.k,
                self.action_horizon,
                self.state_dim,
                self.action_dim,
            )?;
            let train_mse = model.mse(train)?;
            let val_mse = if val.is_empty() {
                None
            } else {
                Some(model.mse(val)?)
            };
            let ckpt = KnnCheckpoint {
                format: checkpoint::FORMAT.to_string(),
                obs_horizon: self.obs_horizon,
                spec_hash: Some(run.spec_hash.clone()),
                train_mse,
                val_mse,
                model,
            };
            std::fs::create_dir_all(run.out)
                .with_context(|| format!("creating {}", run.out.display()))?;
            ckpt.write(&file)?;
            ckpt
        };
        (run.progress)(&TrainProgress {
            step: 1,
            total_steps: 1,
            loss: checkpoint.train_mse,
            lr: None,
            samples_per_sec: None,
            val_loss: checkpoint.val_mse,
        });
        Ok(TrainSummary {
            steps: 1,
            total_steps: 1,
            last_loss: checkpoint.train_mse,
            best_val: checkpoint.val_mse.map(|v| (v, 1)),
            train_episodes: labels(train),
            val_episodes: labels(val),
            best_checkpoint: Some(file.clone()),
            last_checkpoint: file,
        })
    }
}
