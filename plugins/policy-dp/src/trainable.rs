//! The baselines as trainable policies of the pipeline: their configuration from the spec's
//! `[policy]` section, training on the dataset's camera images (`dp`) or the point clouds of
//! its depth images (`dp3`), checkpoint checks against a spec, and the policy `skil bench`
//! times alone.

use std::path::Path;

use anyhow::Context;
use skil_core::plugin::Registry;
use skil_core::spec::{PolicySection, TaskSpec};
use skil_core::types::RgbImage;
use skil_policy_skil::TrainSettings;
use skil_trainable::{
    CheckpointFit, DatasetNeeds, InferenceVariant, PolicyTrainer, TrainRun, TrainSummary,
    TrainablePolicy, TrainableRegistry, TrainerSetup, TrainingData, dimension_params, spec_robot,
};

use crate::points::frame_points;
use crate::train::{
    BEST_CHECKPOINT, DpEpisode, DpTrainOptions, LAST_CHECKPOINT, LOSS_CURVE, train,
};
use crate::{DpCheckpoint, DpPolicy, DpPolicyConfig, EVAL_OVERRIDES, Observation, plugin_name};
use skil_policy_skil::METRICS;

/// The configuration `[policy]` describes for a policy observing `observation` on a robot of
/// state S and action A: the preset (default `cpu`), the horizons, for point clouds the crop
/// box from `[safety] workspace`, then `[policy.params]`.
pub fn spec_config(
    spec: &TaskSpec,
    policy: &PolicySection,
    observation: Observation,
    state_dim: usize,
    action_dim: usize,
) -> anyhow::Result<DpPolicyConfig> {
    let preset = policy.preset.as_deref().unwrap_or("cpu");
    let mut config = DpPolicyConfig::preset(preset, observation, state_dim, action_dim)?
        .with_horizons(
            policy.obs_horizon,
            policy.prediction_horizon,
            policy.action_horizon,
        );
    // Only a point-cloud policy crops; an image policy keeps the (unused) defaults, so its
    // checkpoints do not depend on the workspace box.
    if observation == Observation::PointCloud
        && let Some(w) = spec.safety.as_ref().and_then(|s| s.workspace.as_ref())
    {
        config.point_crop_min = w.min;
        config.point_crop_max = w.max;
    }
    let config = config.apply_params(&policy.params, "policy.params")?;
    config.validate()?;
    Ok(config)
}

/// A baseline for the pipeline: `dp` reads camera images, `dp3` point clouds, both read the
/// trajectories; they write `best.safetensors`, `last.safetensors` and `loss.png`.
#[derive(Debug, Clone, Copy)]
pub struct DpTrainable {
    /// What the policy observes.
    pub observation: Observation,
}

/// Adds Diffusion Policy with images (`dp`) and 3D Diffusion Policy (`dp3`) to the trainable
/// policies.
pub fn register_trainable(trainables: &mut TrainableRegistry) -> anyhow::Result<()> {
    trainables.register(DpTrainable {
        observation: Observation::Image,
    })?;
    trainables.register(DpTrainable {
        observation: Observation::PointCloud,
    })
}

impl TrainablePolicy for DpTrainable {
    fn plugin(&self) -> &str {
        plugin_name(self.observation)
    }

    fn needs(&self) -> DatasetNeeds {
        match self.observation {
            Observation::Image => DatasetNeeds::IMAGES | DatasetNeeds::TRAJECTORIES,
            Observation::PointCloud => DatasetNeeds::POINT_CLOUDS | DatasetNeeds::TRAJECTORIES,
        }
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
        let config = spec_config(
            setup.spec,
            setup.policy,
            self.observation,
            setup.state_dim,
            setup.action_dim,
        )?;
        let train_spec = setup
            .policy
            .train
            .clone()
            .context("the spec has no [policy.train] section")?;
        let mut settings = TrainSettings::from_spec(&train_spec, setup.spec.task.seed);
        settings.max_steps = setup.max_steps;
        let device = skil_nn::device_param(&setup.policy.params, "policy.params")
            .map_err(anyhow::Error::msg)?;
        Ok(Box::new(DpTrainer {
            config,
            settings,
            dt: 1.0 / setup.spec.task.control_hz,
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
        let ckpt = DpCheckpoint::read(path)?;
        let (robot_name, robot) = spec_robot(spec, registry)?;
        let expected = spec_config(
            spec,
            policy,
            self.observation,
            robot.state_dim,
            robot.action_dim,
        )
        .with_context(|| format!("the policy configuration of {}", spec.path().display()))?;
        if let Some((field, ours, theirs)) =
            expected.first_difference_except(&ckpt.meta.config, &EVAL_OVERRIDES)
        {
            anyhow::bail!(
                "checkpoint {}: `{field}` is {theirs} in the checkpoint but {ours} in {} ([policy] / \
                 [policy.params], robot `{robot_name}`): it was trained for another task or policy configuration",
                path.display(),
                spec.path().display(),
            );
        }
        let factory_params = dimension_params(&[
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
        Ok(DpCheckpoint::read(checkpoint)?.meta.spec_hash)
    }

    fn inference_variants(&self, checkpoint: &Path) -> anyhow::Result<Vec<InferenceVariant>> {
        let ckpt = DpCheckpoint::read(checkpoint)?;
        Ok(vec![InferenceVariant {
            samples: 1,
            ddim_steps: ckpt.meta.config.inference_steps,
            policy: Box::new(DpPolicy::from_checkpoint(&ckpt)?),
        }])
    }
}

/// The trainer of one spec and dataset.
struct DpTrainer {
    config: DpPolicyConfig,
    settings: TrainSettings,
    /// Seconds per frame (the frames' time stamps).
    dt: f64,
    /// Where the network trains.
    device: burn::tensor::Device,
}

impl PolicyTrainer for DpTrainer {
    fn train(&mut self, data: TrainingData<'_>, run: TrainRun<'_>) -> anyhow::Result<TrainSummary> {
        let mut episodes = Vec::with_capacity(data.episodes.len());
        for e in data.episodes {
            let i = e.index;
            let raw = data.dataset.load_episode(i)?;
            let episode = match self.config.observation {
                Observation::Image => {
                    let (w, h) = (raw.width(), raw.height());
                    let size = w as usize * h as usize * 3;
                    let frames = raw
                        .rgb()
                        .chunks_exact(size)
                        .map(|px| RgbImage::from_raw(w, h, px.to_vec()))
                        .collect::<Result<Vec<_>, _>>()
                        .with_context(|| format!("{}: camera images", e.label))?;
                    DpEpisode::new(e.label, &frames, e.states, e.actions, &self.config)?
                }
                Observation::PointCloud => {
                    let c = &self.config;
                    let clouds = (0..raw.frames())
                        .map(|t| -> anyhow::Result<Vec<f32>> {
                            let frame = data.dataset.camera_frame(i, &raw, t, self.dt)?;
                            frame_points(&frame, c.points, c.point_crop_min, c.point_crop_max)
                                .with_context(|| format!("{} frame {t}", e.label))
                        })
                        .collect::<anyhow::Result<Vec<_>>>()?;
                    DpEpisode::from_point_clouds(e.label, clouds, e.states, e.actions, c)?
                }
            };
            episodes.push(episode);
        }
        let report = train(
            &self.config,
            &self.settings,
            episodes,
            DpTrainOptions {
                out_dir: run.out.to_path_buf(),
                resume: run.resume,
                spec_hash: Some(run.spec_hash),
                progress: Some(run.progress),
                stop_after: None,
                device: self.device.clone(),
                parts: None,
            },
        )?;
        Ok(TrainSummary {
            steps: report.steps,
            total_steps: report.total_steps,
            last_loss: f64::from(report.last_loss),
            best_val: report.best_val.map(|(l, s)| (f64::from(l), s)),
            train_episodes: report.train_episodes,
            val_episodes: report.val_episodes,
            best_checkpoint: report
                .best_checkpoint
                .exists()
                .then_some(report.best_checkpoint),
            last_checkpoint: report.last_checkpoint,
        })
    }
}
