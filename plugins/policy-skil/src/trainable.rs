//! SKIL as a trainable policy of the pipeline: its configuration from the spec's `[policy]`
//! section, training on keypoint descriptors with [`train()`](crate::train()), its checkpoint
//! checks against a spec, and the policies `skil bench` times alone.

use std::path::Path;

use anyhow::Context;
use skil_core::plugin::Registry;
use skil_core::spec::{PolicySection, TaskSpec};
use skil_trainable::{
    CheckpointFit, DatasetNeeds, InferenceVariant, PolicyTrainer, TrainProgress, TrainRun,
    TrainSummary, TrainablePolicy, TrainableRegistry, TrainerSetup, TrainingData, dimension_params,
    spec_robot,
};

use crate::{
    BEST_CHECKPOINT, Checkpoint, LAST_CHECKPOINT, LOSS_CURVE, METRICS, PLUGIN_NAME, Progress,
    SkilPolicy, SkilPolicyConfig, TrainEpisode, TrainOptions, TrainSettings, train,
};

/// The policy configuration `[policy]` describes for a dataset of N keypoints, state S and
/// action A: the preset (default `cpu`), the horizons, then `[policy.params]`.
pub fn spec_config(
    policy: &PolicySection,
    num_keypoints: usize,
    state_dim: usize,
    action_dim: usize,
) -> anyhow::Result<SkilPolicyConfig> {
    let config = SkilPolicyConfig::preset(
        policy.preset.as_deref().unwrap_or("cpu"),
        num_keypoints,
        state_dim,
        action_dim,
    )?
    .with_horizons(
        policy.obs_horizon,
        policy.prediction_horizon,
        policy.action_horizon,
    )
    .apply_params(&policy.params, "policy.params")?;
    config.validate()?;
    Ok(config)
}

/// The spec key a configuration field comes from, for error messages.
fn spec_key(field: &str, robot: &str) -> String {
    match field {
        "num_keypoints" => "the keypoint count ([keypoints] count)".into(),
        "state_dim" => format!("the robot state dimension ([robot] plugin `{robot}`)"),
        "action_dim" => format!("the robot action dimension ([robot] plugin `{robot}`)"),
        "obs_horizon" | "prediction_horizon" | "action_horizon" => format!("[policy] {field}"),
        other => format!("the network setting `{other}` ([policy] preset / [policy.params])"),
    }
}

/// SKIL for the pipeline: reads descriptors and trajectories, writes `best.safetensors`,
/// `last.safetensors` and `loss.png`.
///
/// Checkpoint checks: the checkpoint's configuration must be the one training builds from the
/// spec — keypoint count (`[keypoints] count`), the robot's state and action dimensions, the
/// `[policy]` horizons and preset, and the model keys of `[policy.params]`. Compatible by
/// design, so never compared: `[policy.params]` `ensemble`, `inference_steps` (set over the
/// checkpoint's), `execute_steps` and `seed`.
#[derive(Debug, Clone, Copy, Default)]
pub struct SkilTrainable;

/// Adds SKIL (plugin `skil`) to the trainable policies.
pub fn register_trainable(trainables: &mut TrainableRegistry) -> anyhow::Result<()> {
    trainables.register(SkilTrainable)
}

impl TrainablePolicy for SkilTrainable {
    fn plugin(&self) -> &str {
        PLUGIN_NAME
    }

    fn needs(&self) -> DatasetNeeds {
        DatasetNeeds::DESCRIPTORS | DatasetNeeds::TRAJECTORIES
    }

    fn best_checkpoint(&self) -> &str {
        BEST_CHECKPOINT
    }

    fn last_checkpoint(&self) -> &str {
        LAST_CHECKPOINT
    }

    fn output_files(&self) -> Vec<String> {
        [BEST_CHECKPOINT, LAST_CHECKPOINT, LOSS_CURVE, METRICS]
            .map(String::from)
            .to_vec()
    }

    fn trainer(&self, setup: &TrainerSetup<'_>) -> anyhow::Result<Box<dyn PolicyTrainer>> {
        let n = setup
            .keypoints
            .context("the SKIL policy reads keypoint descriptors, but no reference was given")?;
        let config = spec_config(setup.policy, n, setup.state_dim, setup.action_dim)?;
        let train_spec = setup
            .policy
            .train
            .clone()
            .context("the spec has no [policy.train] section")?;
        let mut settings = TrainSettings::from_spec(&train_spec, setup.spec.task.seed);
        settings.max_steps = setup.max_steps;
        let device = skil_nn::device_param(&setup.policy.params, "policy.params")
            .map_err(anyhow::Error::msg)?;
        Ok(Box::new(SkilTrainer {
            config,
            settings,
            device,
        }))
    }

    fn check_checkpoint(
        &self,
        spec: &TaskSpec,
        registry: &Registry,
        path: &Path,
    ) -> anyhow::Result<CheckpointFit> {
        let policy = spec
            .policy
            .as_ref()
            .context("the spec has no [policy] section")?;
        let ckpt = Checkpoint::read(path)?;
        let keypoints = spec
            .keypoints
            .as_ref()
            .context("the spec has no [keypoints] section (its count fixes the policy's input)")?;
        let (robot_name, robot) = spec_robot(spec, registry)?;
        let expected = spec_config(policy, keypoints.count, robot.state_dim, robot.action_dim)
            .with_context(|| format!("the policy configuration of {}", spec.path().display()))?;
        if let Some((field, ours, theirs)) = expected.first_incompatibility(&ckpt.meta.config) {
            let hint = if field == "action_horizon" {
                "; to execute another number of actions per chunk, keep the trained \
                 action_horizon and set [policy.params] execute_steps"
            } else {
                ""
            };
            anyhow::bail!(
                "checkpoint {}: {} is {theirs} in the checkpoint but {ours} in {}: it was trained \
                 for another task or policy configuration{hint}",
                path.display(),
                spec_key(&field, &robot_name),
                spec.path().display(),
            );
        }
        let factory_params = dimension_params(&[
            ("num_keypoints", expected.num_keypoints),
            ("state_dim", expected.state_dim),
            ("action_dim", expected.action_dim),
            ("obs_horizon", expected.obs_horizon),
            ("prediction_horizon", expected.prediction_horizon),
            ("action_horizon", expected.action_horizon),
        ]);
        Ok(CheckpointFit {
            factory_params,
            spec_hash: ckpt.meta.spec_hash.clone(),
        })
    }

    fn recorded_spec_hash(&self, checkpoint: &Path) -> anyhow::Result<Option<String>> {
        Ok(Checkpoint::read(checkpoint)?.meta.spec_hash)
    }

    fn inference_variants(&self, checkpoint: &Path) -> anyhow::Result<Vec<InferenceVariant>> {
        let ckpt = Checkpoint::read(checkpoint)?;
        let ensemble = ckpt.meta.config.ensemble;
        let steps = ckpt.meta.config.inference_steps;
        let mut variants = Vec::new();
        // One sample (no token dropout), then the checkpoint's ensemble when it has one.
        for samples in [1, ensemble] {
            variants.push(InferenceVariant {
                samples,
                ddim_steps: steps,
                policy: Box::new(SkilPolicy::from_checkpoint(&ckpt)?.with_ensemble(samples)?),
            });
            if ensemble == 1 {
                break;
            }
        }
        Ok(variants)
    }
}

/// The SKIL trainer of one spec and dataset.
struct SkilTrainer {
    config: SkilPolicyConfig,
    settings: TrainSettings,
    device: burn::tensor::Device,
}

impl PolicyTrainer for SkilTrainer {
    fn train(&mut self, data: TrainingData<'_>, run: TrainRun<'_>) -> anyhow::Result<TrainSummary> {
        let (n, s, a) = (
            self.config.num_keypoints,
            self.config.state_dim,
            self.config.action_dim,
        );
        let mut episodes = Vec::with_capacity(data.episodes.len());
        for e in data.episodes {
            let descriptors = e
                .descriptors
                .with_context(|| format!("{}: no descriptors to train SKIL on", e.label))?;
            episodes.push(TrainEpisode::new(
                e.label,
                n,
                s,
                a,
                descriptors,
                e.states,
                e.actions,
            )?);
        }
        let progress = run.progress;
        let mut on_step = |p: &Progress| {
            progress(&TrainProgress {
                step: p.step,
                total_steps: p.total_steps,
                loss: f64::from(p.loss),
                lr: Some(p.lr),
                samples_per_sec: Some(p.samples_per_sec),
                val_loss: p.val_loss.map(f64::from),
            })
        };
        let mut options = TrainOptions::new(run.out);
        options.resume = run.resume;
        options.spec_hash = Some(run.spec_hash);
        options.progress = Some(&mut on_step);
        options.device = self.device.clone();
        let report = train(&self.config, &self.settings, &episodes, options)?;
        Ok(TrainSummary {
            steps: report.steps,
            total_steps: report.total_steps,
            last_loss: f64::from(report.last_loss),
            best_val: report.best_val.map(|(l, step)| (f64::from(l), step)),
            train_episodes: report.train_episodes,
            val_episodes: report.val_episodes,
            best_checkpoint: report.best_checkpoint,
            last_checkpoint: report.last_checkpoint,
        })
    }
}
