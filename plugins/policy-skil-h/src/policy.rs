//! Inference: SKIL-H as a `skil_core::plugin::Policy` (the `skil-h` plugin).

use std::path::Path;
use std::time::{Duration, Instant};

use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skil_core::plugin::{
    ParamDoc, ParamReader, PluginError, PluginResult, Policy, PolicyInfo, Registry, kind,
};
use skil_core::types::{ActionChunk, ObsFrame, ObsWindow};
use skil_nn::DdimSampler;
use skil_policy_skil::{
    PolicyError, WIDTH_KEYS, gaussian, keep_masks, median_over_samples, observation_arrays,
};

use crate::data::token_positions;
use crate::{
    SkilHCheckpoint, SkilHConfig, SkilHNormalizer, TrajectoryActionModel, TrajectoryPredictor,
    trajectory_tokens,
};

/// The plugin name.
pub const PLUGIN_NAME: &str = "skil-h";

/// How long the last prediction spent in each stage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// Descriptor encoding and DDIM of the trajectory prediction module.
    pub trajectory: Duration,
    /// Trajectory encoding and DDIM of the trajectory-to-action module.
    pub action: Duration,
}

/// What the last prediction produced besides the actions.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// The predicted chunk `[T_p, A]` in the robot's action space.
    pub actions: Vec<f32>,
    /// The predicted keypoint positions `[H_p, N, 3]` in metres (base frame; the median over
    /// the ensemble).
    pub trajectory: Vec<f32>,
    /// Time per stage.
    pub times: StageTimes,
}

/// The trained SKIL-H policy: both modules' EMA weights.
///
/// [`act`](Policy::act) keeps the last T_o observations as SKIL does, predicts `ensemble`
/// trajectory samples (each with its own noise and, when `ensemble > 1`, SKIL's random
/// keypoint-token dropout), turns each into an action chunk with the second module, takes the
/// element-wise median and returns its slice `[T_o−1 : T_o−1+T_a]`. Draws come from a generator
/// seeded with `seed` at construction and at every [`reset`](Policy::reset).
pub struct SkilHPolicy {
    predictor: TrajectoryPredictor,
    actor: TrajectoryActionModel,
    config: SkilHConfig,
    normalizer: SkilHNormalizer,
    sampler: DdimSampler,
    device: Device,
    ensemble: usize,
    seed: u64,
    rng: ChaCha8Rng,
    history: ObsWindow,
    last_stamp: Option<f64>,
    execute_steps: usize,
    last: Option<Prediction>,
}

impl std::fmt::Debug for SkilHPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SkilHPolicy")
            .field("config", &self.config)
            .field("ensemble", &self.ensemble)
            .finish_non_exhaustive()
    }
}

impl SkilHPolicy {
    /// The policy of a checkpoint, its networks on `device`.
    pub fn from_checkpoint_on(ckpt: &SkilHCheckpoint, device: Device) -> Result<Self, PolicyError> {
        let (predictor, actor) = ckpt.models(&device)?;
        let config = ckpt.meta.config.clone();
        let c = &config.skil;
        let sampler = c.schedule_config().init()?.ddim(c.inference_steps)?;
        Ok(Self {
            predictor,
            actor,
            normalizer: ckpt.meta.normalizer.clone(),
            sampler,
            device,
            ensemble: c.ensemble,
            seed: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
            history: ObsWindow::new(c.obs_horizon),
            last_stamp: None,
            execute_steps: c.action_horizon,
            last: None,
            config,
        })
    }

    /// The policy of a checkpoint file on the CPU.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, PolicyError> {
        Self::from_checkpoint_on(&SkilHCheckpoint::read(path)?, Device::flex())
    }

    /// The same with `ensemble` samples.
    pub fn with_ensemble(mut self, ensemble: usize) -> Result<Self, PolicyError> {
        if ensemble == 0 {
            return Err(PolicyError::Config {
                field: "ensemble".into(),
                message: "must be ≥ 1".into(),
            });
        }
        self.ensemble = ensemble;
        Ok(self)
    }

    /// The same with `steps` DDIM steps in both modules.
    pub fn with_inference_steps(mut self, steps: usize) -> Result<Self, PolicyError> {
        let c = &self.config.skil;
        if steps == 0 || steps > c.train_timesteps {
            return Err(PolicyError::Config {
                field: "inference_steps".into(),
                message: format!("{steps} must be in 1..={}", c.train_timesteps),
            });
        }
        self.sampler = c.schedule_config().init()?.ddim(steps)?;
        Ok(self)
    }

    /// The same executing `steps` actions of each chunk.
    pub fn with_execute_steps(mut self, steps: usize) -> Result<Self, PolicyError> {
        let c = &self.config.skil;
        let max = c.prediction_horizon + 1 - c.obs_horizon;
        if steps == 0 || steps > max {
            return Err(PolicyError::Config {
                field: "execute_steps".into(),
                message: format!("{steps} must be in 1..={max} (T_p − T_o + 1)"),
            });
        }
        self.execute_steps = steps;
        Ok(self)
    }

    /// The same with its draws seeded by `seed`.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self
    }

    /// The configuration.
    pub fn config(&self) -> &SkilHConfig {
        &self.config
    }

    /// The last prediction (actions, trajectory, stage times), if any.
    pub fn last_prediction(&self) -> Option<&Prediction> {
        self.last.as_ref()
    }

    /// Predicts from exactly T_o frames, oldest first; fails naming the frame and field on
    /// wrong dimensions or missing descriptors (SKIL's [`observation_arrays`]).
    pub fn predict(&mut self, frames: &[&ObsFrame]) -> Result<Prediction, PolicyError> {
        let c = &self.config.skil;
        let (t_o, t_p) = (c.obs_horizon, c.prediction_horizon);
        let (n, w, s, a) = (c.num_keypoints, c.token_dim(), c.state_dim, c.action_dim);
        let h = self.config.trajectory_horizon;
        let (mut desc, mut state) = observation_arrays(frames, c)?;
        // The newest frame's keypoint positions, where the trajectories start: in metres (for
        // the predicted paths) and normalised (for the action module's tokens).
        let newest = (t_o - 1) * n * w;
        let origin = token_positions(&desc[newest..], w);
        self.normalizer.policy.normalize_descriptors(w, &mut desc);
        let newest = token_positions(&desc[newest..], w);
        self.normalizer.policy.normalize_states(&mut state)?;
        let e = self.ensemble;
        let dev = &self.device;
        let started = Instant::now();
        let drop = if e > 1 { c.dropped_tokens() } else { 0 };
        let keep = (drop > 0).then(|| keep_masks(&mut self.rng, e * t_o, n, drop));
        let noise: Vec<f32> = (0..e * h * 3 * n)
            .map(|_| gaussian(&mut self.rng))
            .collect();
        let desc =
            Tensor::<4>::from_data(TensorData::new(desc, [1, t_o, n, w]), dev).repeat_dim(0, e);
        let keep = keep.map(|k| Tensor::from_data(TensorData::new(k, [e * t_o, n]), dev));
        let cond = self.predictor.condition(desc, keep, None)?;
        let noise = Tensor::<3>::from_data(TensorData::new(noise, [e, h, 3 * n]), dev);
        let trajectories = self.predictor.sample(&self.sampler, cond, noise)?;
        let trajectory_values = to_vec(trajectories.clone())?;
        let mid = Instant::now();
        let state =
            Tensor::<3>::from_data(TensorData::new(state, [1, t_o, s]), dev).repeat_dim(0, e);
        let positions =
            Tensor::<3>::from_data(TensorData::new(newest, [1, n, 3]), dev).repeat_dim(0, e);
        let cond = self
            .actor
            .condition(trajectory_tokens(positions, trajectories), state, None)?;
        let noise: Vec<f32> = (0..e * t_p * a).map(|_| gaussian(&mut self.rng)).collect();
        let noise = Tensor::<3>::from_data(TensorData::new(noise, [e, t_p, a]), dev);
        let values = to_vec(self.actor.sample(&self.sampler, cond, noise)?)?;
        let mut actions = median_over_samples(&values, e, t_p * a);
        self.normalizer.policy.unnormalize_actions(&mut actions)?;
        let mut trajectory = median_over_samples(&trajectory_values, e, h * 3 * n);
        self.normalizer
            .displacement
            .unnormalize_in_place(&mut trajectory)?;
        // Displacements from the newest frame's keypoints → positions.
        for (v, o) in trajectory.iter_mut().zip(origin.iter().cycle()) {
            *v += o;
        }
        let prediction = Prediction {
            actions,
            trajectory,
            times: StageTimes {
                trajectory: mid - started,
                action: mid.elapsed(),
            },
        };
        self.last = Some(prediction.clone());
        Ok(prediction)
    }

    fn update_history(&mut self, obs: &ObsWindow) {
        for f in obs.frames() {
            if self.last_stamp.is_none_or(|t| f.stamp > t) {
                self.history.push(f.clone());
                self.last_stamp = Some(f.stamp);
            }
        }
    }
}

fn to_vec(t: Tensor<3>) -> Result<Vec<f32>, PolicyError> {
    t.try_into_vec_as::<f32>()
        .map_err(|e| PolicyError::Nn(skil_nn::NnError::Data(format!("{e:?}"))))
}

impl Policy for SkilHPolicy {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: self.config.skil.obs_horizon,
            action_horizon: self.execute_steps,
            action_dim: self.config.skil.action_dim,
        }
    }

    fn reset(&mut self) {
        self.history.clear();
        self.last_stamp = None;
        self.last = None;
        self.rng = ChaCha8Rng::seed_from_u64(self.seed);
    }

    fn act(&mut self, obs: &ObsWindow) -> PluginResult<ActionChunk> {
        self.update_history(obs);
        if self.history.is_empty() {
            return Err(PluginError::failed(PLUGIN_NAME, "empty observation window"));
        }
        let frames: Vec<ObsFrame> = self.history.frames().cloned().collect();
        let refs: Vec<&ObsFrame> = frames.iter().collect();
        let chunk = self
            .predict(&refs)
            .map_err(|e| PluginError::failed(PLUGIN_NAME, e))?
            .actions;
        let a = self.config.skil.action_dim;
        let from = (self.config.skil.obs_horizon - 1) * a;
        let to = from + self.execute_steps * a;
        ActionChunk::from_raw(a, chunk[from..to].to_vec()).map_err(PluginError::from)
    }

    fn predicted_paths(&self) -> Vec<Vec<[f64; 3]>> {
        let Some(p) = &self.last else {
            return Vec::new();
        };
        let n = self.config.skil.num_keypoints;
        (0..n)
            .map(|k| {
                p.trajectory
                    .chunks_exact(n * 3)
                    .map(|frame| {
                        let q = &frame[k * 3..k * 3 + 3];
                        [f64::from(q[0]), f64::from(q[1]), f64::from(q[2])]
                    })
                    .collect()
            })
            .collect()
    }

    fn stage_seconds(&self) -> Vec<(&'static str, f64)> {
        self.last.as_ref().map_or_else(Vec::new, |p| {
            vec![
                ("trajectory module", p.times.trajectory.as_secs_f64()),
                ("action module", p.times.action.as_secs_f64()),
            ]
        })
    }
}

/// Registers the `skil-h` policy plugin. Parameters: `checkpoint` (path, required unless the
/// caller gives one), `device`, `seed`, `spec_hash`, `ensemble`, `inference_steps`,
/// `execute_steps`; the training keys of `[policy.params]` (SKIL's widths,
/// `trajectory_horizon`, the dimensions) are accepted and checked by `skil eval` against the
/// checkpoint.
pub fn register(registry: &Registry) -> PluginResult<()> {
    let docs = vec![
        ParamDoc::new(
            "checkpoint",
            "path",
            "(required unless the caller gives one)",
            "trained SKIL-H policy (best.safetensors of `skil train`)",
        ),
        ParamDoc::new("device", "string", "\"cpu\"", "where the networks run"),
        ParamDoc::new("seed", "integer ≥ 0", "0", "seed of the sampling draws"),
        ParamDoc::new(
            "spec_hash",
            "string",
            "(none)",
            "the checkpoint must record this task-spec hash",
        ),
        ParamDoc::new(
            "ensemble",
            "integer ≥ 1",
            "checkpoint's",
            "samples of the median ensemble (each through both modules)",
        ),
        ParamDoc::new(
            "inference_steps",
            "integer ≥ 1",
            "checkpoint's",
            "DDIM steps of each module",
        ),
        ParamDoc::new(
            "execute_steps",
            "integer in 1..=T_p − T_o + 1",
            "action_horizon",
            "actions executed per predicted chunk",
        ),
        ParamDoc::new(
            "trajectory_horizon",
            "integer ≥ 1",
            "8",
            "training: H_p, future frames of keypoint positions predicted (must match the checkpoint)",
        ),
    ];
    registry.register::<kind::PolicyKind>(
        PLUGIN_NAME,
        "SKIL-H: keypoint trajectory prediction + trajectory-to-action diffusion (burn, CPU)",
        docs,
        |ctx| {
            let mut p = ParamReader::new(ctx, "policy.params");
            let named = p.str_opt("checkpoint")?.map(Path::new);
            let path = ctx
                .checkpoint()
                .or(named)
                .ok_or_else(|| p.invalid("checkpoint", "required: path of a trained checkpoint"))?;
            let seed = p.usize("seed", 0)? as u64;
            let spec_hash = p.str_opt("spec_hash")?.map(str::to_string);
            let ensemble = p.usize_opt("ensemble")?;
            let inference_steps = p.usize_opt("inference_steps")?;
            let execute_steps = p.usize_opt("execute_steps")?;
            let device = p.str_opt("device")?;
            let device = skil_nn::open_device(device).map_err(|m| p.invalid("device", m))?;
            let training_keys = [
                "trajectory_horizon",
                "num_keypoints",
                "state_dim",
                "action_dim",
                "obs_horizon",
                "prediction_horizon",
                "action_horizon",
            ];
            for key in WIDTH_KEYS.iter().chain(&training_keys) {
                let _ = p.value(key);
            }
            p.finish()?;
            let fail = |e: PolicyError| PluginError::failed(PLUGIN_NAME, e);
            let ckpt = SkilHCheckpoint::read(path).map_err(fail)?;
            if let Some(h) = spec_hash
                && ckpt.meta.spec_hash.as_deref() != Some(h.as_str())
            {
                return Err(fail(PolicyError::Mismatch {
                    path: ckpt.path.clone(),
                    field: "spec_hash".into(),
                    expected: h,
                    found: ckpt.meta.spec_hash.clone().unwrap_or_else(|| "none".into()),
                }));
            }
            let mut policy = SkilHPolicy::from_checkpoint_on(&ckpt, device)
                .map_err(fail)?
                .with_seed(seed);
            if let Some(e) = ensemble {
                policy = policy.with_ensemble(e).map_err(fail)?;
            }
            if let Some(k) = inference_steps {
                policy = policy.with_inference_steps(k).map_err(fail)?;
            }
            if let Some(n) = execute_steps {
                policy = policy.with_execute_steps(n).map_err(fail)?;
            }
            Ok(Box::new(policy))
        },
    )
}
