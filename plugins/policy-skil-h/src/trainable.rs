//! SKIL-H as a trainable policy of the pipeline: configuration from `[policy]`, training on
//! descriptors and trajectory labels of robot demonstrations and human videos, checkpoint
//! checks against a spec, and the policies `skil bench` times.

use std::path::Path;

use anyhow::Context;
use skil_core::plugin::Registry;
use skil_core::spec::TaskSpec;
use skil_policy_skil::TrainSettings;
use skil_trainable::{
    CheckpointFit, DatasetNeeds, InferenceVariant, PolicyTrainer, TrainRun, TrainSummary,
    TrainableEpisode, TrainablePolicy, TrainableRegistry, TrainerSetup, TrainingData,
    dimension_params, spec_robot,
};

use crate::{
    ACTION_LAST, BEST_CHECKPOINT, Demonstration, OUTPUT_FILES, PLUGIN_NAME, SkilHCheckpoint,
    SkilHConfig, SkilHEpisode, SkilHPolicy, TrainOptions, train,
};

/// SKIL-H for the pipeline (plugin `skil-h`): reads descriptors, states and actions, and the
/// trajectory labels of `skil track` for the demonstrations and the human videos
/// (`[policy.train] robot_demos`, `human_demos`); writes `best.safetensors` and the stage
/// files. Its checkpoint must have the configuration training builds from the spec.
#[derive(Debug, Clone, Copy, Default)]
pub struct SkilHTrainable;

/// Adds SKIL-H (plugin `skil-h`) to the trainable policies.
pub fn register_trainable(trainables: &mut TrainableRegistry) -> anyhow::Result<()> {
    trainables.register(SkilHTrainable)
}

impl TrainablePolicy for SkilHTrainable {
    fn plugin(&self) -> &str {
        PLUGIN_NAME
    }

    fn needs(&self) -> DatasetNeeds {
        DatasetNeeds::DESCRIPTORS | DatasetNeeds::TRAJECTORIES | DatasetNeeds::TRACKS
    }

    fn best_checkpoint(&self) -> &str {
        BEST_CHECKPOINT
    }

    fn last_checkpoint(&self) -> &str {
        ACTION_LAST
    }

    fn output_files(&self) -> Vec<String> {
        OUTPUT_FILES.map(String::from).to_vec()
    }

    fn trainer(&self, setup: &TrainerSetup<'_>) -> anyhow::Result<Box<dyn PolicyTrainer>> {
        let n = setup
            .keypoints
            .context("SKIL-H reads keypoint descriptors, but no reference was given")?;
        let config = SkilHConfig::from_spec(setup.policy, n, setup.state_dim, setup.action_dim)?;
        let train_spec = setup
            .policy
            .train
            .clone()
            .context("the spec has no [policy.train] section")?;
        let mut settings = TrainSettings::from_spec(&train_spec, setup.spec.task.seed);
        settings.max_steps = setup.max_steps;
        let device = skil_nn::device_param(&setup.policy.params, "policy.params")
            .map_err(anyhow::Error::msg)?;
        Ok(Box::new(SkilHTrainer {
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
        let ckpt = SkilHCheckpoint::read(path)?;
        let keypoints = spec
            .keypoints
            .as_ref()
            .context("the spec has no [keypoints] section (its count fixes the policy's input)")?;
        let (_, robot) = spec_robot(spec, registry)?;
        let expected =
            SkilHConfig::from_spec(policy, keypoints.count, robot.state_dim, robot.action_dim)
                .with_context(|| {
                    format!("the policy configuration of {}", spec.path().display())
                })?;
        if let Some((field, ours, theirs)) = expected.first_incompatibility(&ckpt.meta.config) {
            anyhow::bail!(
                "checkpoint {}: `{field}` is {theirs} in the checkpoint but {ours} in {}: it was \
                 trained for another task or policy configuration",
                path.display(),
                spec.path().display(),
            );
        }
        let c = &expected.skil;
        Ok(CheckpointFit {
            factory_params: dimension_params(&[
                ("num_keypoints", c.num_keypoints),
                ("state_dim", c.state_dim),
                ("action_dim", c.action_dim),
            ]),
            spec_hash: ckpt.meta.spec_hash.clone(),
        })
    }

    fn recorded_spec_hash(&self, checkpoint: &Path) -> anyhow::Result<Option<String>> {
        Ok(SkilHCheckpoint::read(checkpoint)?.meta.spec_hash)
    }

    fn inference_variants(&self, checkpoint: &Path) -> anyhow::Result<Vec<InferenceVariant>> {
        let ckpt = SkilHCheckpoint::read(checkpoint)?;
        let c = &ckpt.meta.config.skil;
        let mut variants = Vec::new();
        for samples in [1, c.ensemble] {
            let policy = SkilHPolicy::from_checkpoint_on(&ckpt, burn::tensor::Device::flex())?
                .with_ensemble(samples)?;
            variants.push(InferenceVariant {
                samples,
                // Per module: both denoise with these steps.
                ddim_steps: c.inference_steps,
                policy: Box::new(policy),
            });
            if c.ensemble == 1 {
                break;
            }
        }
        Ok(variants)
    }
}

struct SkilHTrainer {
    config: SkilHConfig,
    settings: TrainSettings,
    device: burn::tensor::Device,
}

impl SkilHTrainer {
    fn episode(&self, e: TrainableEpisode) -> anyhow::Result<SkilHEpisode> {
        let descriptors = e
            .descriptors
            .with_context(|| format!("{}: no descriptors to train SKIL-H on", e.label))?;
        let tracks = e.tracks.with_context(|| {
            format!(
                "{}: no trajectory labels to train SKIL-H on (run `skil track`)",
                e.label
            )
        })?;
        let demonstration = (!e.states.is_empty()).then_some(Demonstration {
            states: e.states,
            actions: e.actions,
        });
        Ok(SkilHEpisode::new(
            e.label,
            e.embodiment,
            &self.config,
            descriptors,
            tracks,
            demonstration,
        )?)
    }
}

impl PolicyTrainer for SkilHTrainer {
    fn train(&mut self, data: TrainingData<'_>, run: TrainRun<'_>) -> anyhow::Result<TrainSummary> {
        let demonstrations = data
            .episodes
            .into_iter()
            .map(|e| self.episode(e))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let videos = data
            .videos
            .into_iter()
            .map(|e| self.episode(e))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let mut options = TrainOptions::new(run.out);
        options.resume = run.resume;
        options.spec_hash = Some(run.spec_hash);
        options.progress = Some(run.progress);
        options.device = self.device.clone();
        let report = train(
            &self.config,
            &self.settings,
            &demonstrations,
            &videos,
            options,
        )?;
        Ok(TrainSummary {
            steps: report.steps,
            total_steps: report.total_steps,
            last_loss: f64::from(report.last_loss),
            best_val: report
                .best_action_val
                .map(|(l, step)| (f64::from(l), report.trajectory_steps.1 + step)),
            train_episodes: report.train_episodes,
            val_episodes: report.val_episodes,
            best_checkpoint: report.best_checkpoint,
            last_checkpoint: report.last_checkpoint,
        })
    }
}
