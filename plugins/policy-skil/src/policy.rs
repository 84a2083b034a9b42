//! Inference: the SKIL policy as a `skil_core::plugin::Policy`, and the `skil` plugin factory.

use std::path::Path;

use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skil_core::plugin::{
    ParamDoc, ParamReader, PluginError, PluginResult, Policy, PolicyInfo, Registry, kind,
};
use skil_core::types::{ActionChunk, ObsFrame, ObsWindow};
use skil_nn::DdimSampler;

use crate::checkpoint::Checkpoint;
use crate::data::{gaussian, keep_masks};
use crate::{PolicyError, PolicyNormalizer, SkilModel, SkilPolicyConfig, frame};

/// The plugin name.
pub const PLUGIN_NAME: &str = "skil";

/// The trained SKIL policy: EMA weights of a checkpoint on the CPU backend.
///
/// [`act`](Policy::act) keeps the last T_o observations (the window's frames, padded with the
/// oldest as Diffusion Policy does), normalises them, runs DDIM on a batch of `ensemble`
/// samples, each with its own initial noise and — when `ensemble > 1` — its own random
/// keypoint-token dropout, takes the element-wise median, maps it back to the action space and
/// returns the slice `[T_o−1 : T_o−1+T_a]` of the predicted chunk. Draws come from a generator
/// seeded with `seed` at construction and at every [`reset`](Policy::reset), so an episode's
/// actions depend only on its observations and the seed.
pub struct SkilPolicy {
    model: SkilModel,
    config: SkilPolicyConfig,
    normalizer: PolicyNormalizer,
    sampler: DdimSampler,
    device: Device,
    ensemble: usize,
    seed: u64,
    rng: ChaCha8Rng,
    history: ObsWindow,
    last_stamp: Option<f64>,
    threads: usize,
    /// Actions of each predicted chunk executed before the next prediction.
    execute_steps: usize,
}

/// Fewest ensemble samples a sampling thread takes: below it, a thread's start and the U-Net's
/// per-operation overhead outweigh the split.
const MIN_SAMPLES_PER_THREAD: usize = 4;

impl std::fmt::Debug for SkilPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SkilPolicy")
            .field("config", &self.config)
            .field("ensemble", &self.ensemble)
            .field("seed", &self.seed)
            .finish_non_exhaustive()
    }
}

impl SkilPolicy {
    /// The policy of a checkpoint read with [`Checkpoint::read`], on the CPU.
    pub fn from_checkpoint(ckpt: &Checkpoint) -> Result<Self, PolicyError> {
        Self::from_checkpoint_on(ckpt, Device::flex())
    }

    /// The policy of a checkpoint, its network on `device`.
    pub fn from_checkpoint_on(ckpt: &Checkpoint, device: Device) -> Result<Self, PolicyError> {
        let model = ckpt.ema_model(&device)?;
        let mut policy = Self::new(
            model,
            ckpt.meta.config.clone(),
            ckpt.meta.normalizer.clone(),
        )?;
        policy.device = device;
        Ok(policy)
    }

    /// The policy of an in-memory network on the CPU backend (`model.valid()` of a trained
    /// one); fails when the network, configuration and normaliser disagree.
    pub fn new(
        model: SkilModel,
        config: SkilPolicyConfig,
        normalizer: PolicyNormalizer,
    ) -> Result<Self, PolicyError> {
        config.validate()?;
        normalizer
            .check(&config)
            .map_err(|message| PolicyError::Config {
                field: "normalizer".into(),
                message,
            })?;
        if model.encoder.d_input() != config.token_dim()
            || model.unet.input_dim() != config.action_dim
            || model.obs_horizon != config.obs_horizon
            || model.state_dim != config.state_dim
        {
            return Err(PolicyError::Config {
                field: "model".into(),
                message: format!(
                    "network (token {}, A {}, T_o {}, S {}) does not match the configuration (token {}, A {}, T_o {}, S {})",
                    model.encoder.d_input(),
                    model.unet.input_dim(),
                    model.obs_horizon,
                    model.state_dim,
                    config.token_dim(),
                    config.action_dim,
                    config.obs_horizon,
                    config.state_dim
                ),
            });
        }
        let device = Device::flex();
        let sampler = config
            .schedule_config()
            .init()?
            .ddim(config.inference_steps)?;
        Ok(Self {
            model,
            normalizer,
            sampler,
            device,
            ensemble: config.ensemble,
            execute_steps: config.action_horizon,
            seed: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
            history: ObsWindow::new(config.obs_horizon),
            last_stamp: None,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            config,
        })
    }

    /// Reads a checkpoint file and builds its policy.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, PolicyError> {
        Self::from_checkpoint(&Checkpoint::read(path)?)
    }

    /// Uses `ensemble` samples (1: a single sample without token dropout).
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

    /// Executes `steps` actions of each chunk before predicting the next (default: the trained
    /// `action_horizon`). The network predicts the same T_p steps whatever this is, so it may
    /// range over 1..=T_p − T_o + 1, the actions from the current step on; fewer steps replan
    /// more often at the price of more inference.
    pub fn with_execute_steps(mut self, steps: usize) -> Result<Self, PolicyError> {
        let most = self.config.prediction_horizon + 1 - self.config.obs_horizon;
        if !(1..=most).contains(&steps) {
            return Err(PolicyError::Config {
                field: "execute_steps".into(),
                message: format!(
                    "{steps} is outside 1..={most} (prediction horizon {} from observation step {})",
                    self.config.prediction_horizon, self.config.obs_horizon
                ),
            });
        }
        self.execute_steps = steps;
        Ok(self)
    }

    /// Uses `steps` DDIM steps.
    pub fn with_inference_steps(mut self, steps: usize) -> Result<Self, PolicyError> {
        self.sampler = self.config.schedule_config().init()?.ddim(steps)?;
        Ok(self)
    }

    /// Seeds the sampling and dropout draws (and restarts them).
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self
    }

    /// The network configuration.
    pub fn config(&self) -> &SkilPolicyConfig {
        &self.config
    }

    /// The normalisers.
    pub fn normalizer(&self) -> &PolicyNormalizer {
        &self.normalizer
    }

    /// Samples of the ensemble.
    pub fn ensemble(&self) -> usize {
        self.ensemble
    }

    /// The whole predicted chunk `[T_p, A]` (row-major, in the robot's action space) for
    /// exactly T_o frames, oldest first. Fails naming the frame and field on wrong dimensions
    /// or missing descriptors.
    pub fn predict(&mut self, frames: &[&ObsFrame]) -> Result<Vec<f32>, PolicyError> {
        let c = &self.config;
        let (t_o, t_p) = (c.obs_horizon, c.prediction_horizon);
        let (n, w, s, a) = (c.num_keypoints, c.token_dim(), c.state_dim, c.action_dim);
        let (mut desc, mut state) = observation_arrays(frames, c)?;
        let origin = frame::window_origin(c, &state);
        frame::to_relative(c, origin, &mut desc, &mut state, None);
        self.normalizer.normalize_descriptors(w, &mut desc);
        self.normalizer.normalize_states(&mut state)?;
        let e = self.ensemble;
        let drop = if e > 1 { c.dropped_tokens() } else { 0 };
        let keep = (drop > 0).then(|| keep_masks(&mut self.rng, e * t_o, n, drop));
        let noise: Vec<f32> = (0..e * t_p * a).map(|_| gaussian(&mut self.rng)).collect();
        let dev = &self.device;
        let desc =
            Tensor::<4>::from_data(TensorData::new(desc, [1, t_o, n, w]), dev).repeat_dim(0, e);
        let state =
            Tensor::<3>::from_data(TensorData::new(state, [1, t_o, s]), dev).repeat_dim(0, e);
        let keep = keep.map(|k| Tensor::from_data(TensorData::new(k, [e * t_o, n]), dev));
        let cond = self.model.condition(desc, state, keep, None)?;
        let noise = Tensor::<3>::from_data(TensorData::new(noise, [e, t_p, a]), dev);
        let out = self.sample_split(cond, noise)?;
        let values = out
            .try_into_vec_as::<f32>()
            .map_err(|e| PolicyError::Nn(skil_nn::NnError::Data(format!("{e:?}"))))?;
        let mut chunk = median_over_samples(&values, e, t_p * a);
        self.normalizer.unnormalize_actions(&mut chunk)?;
        frame::actions_to_absolute(&self.config, origin, &mut chunk);
        self.normalizer.clamp_absolute_actions(&mut chunk)?;
        Ok(chunk)
    }

    /// DDIM sampling of the ensemble, its samples split over `threads` scoped threads.
    ///
    /// Each sample's denoising is independent of the others, so splitting the batch gives the
    /// same values on several cores. burn's own parallelism hardly helps on products this
    /// small: one criterion run gave 31.2 ms for the 20-sample ensemble on one thread and
    /// 21.0 ms split over 2 cores.
    fn sample_split(&self, cond: Tensor<2>, noise: Tensor<3>) -> Result<Tensor<3>, PolicyError> {
        let [e, _, _] = noise.dims();
        let threads = self.threads.min(e / MIN_SAMPLES_PER_THREAD).max(1);
        if threads == 1 {
            return self.model.sample(&self.sampler, cond, noise);
        }
        let chunk = e.div_ceil(threads);
        let (model, sampler) = (&self.model, &self.sampler);
        let parts: Vec<Result<Tensor<3>, PolicyError>> = std::thread::scope(|scope| {
            let handles: Vec<_> = (0..e)
                .step_by(chunk)
                .map(|start| {
                    let len = chunk.min(e - start);
                    let c = cond.clone().narrow(0, start, len);
                    let n = noise.clone().narrow(0, start, len);
                    scope.spawn(move || model.sample(sampler, c, n))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        Err(PolicyError::Nn(skil_nn::NnError::Data(
                            "an ensemble sampling thread panicked".into(),
                        )))
                    })
                })
                .collect()
        });
        let parts = parts.into_iter().collect::<Result<Vec<_>, _>>()?;
        Ok(Tensor::cat(parts, 0))
    }

    /// Splits the ensemble over at most `threads` threads (default: the available cores; 1
    /// samples the whole batch on the calling thread).
    pub fn with_threads(mut self, threads: usize) -> Self {
        self.threads = threads.max(1);
        self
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

/// The descriptors `[T_o, N, N+3]` and robot states `[T_o, S]` of exactly T_o frames, oldest
/// first, as flat arrays; fails naming the frame and field on a wrong count, a missing
/// descriptor set, wrong dimensions or a non-finite value.
pub fn observation_arrays(
    frames: &[&ObsFrame],
    c: &SkilPolicyConfig,
) -> Result<(Vec<f32>, Vec<f32>), PolicyError> {
    let t_o = c.obs_horizon;
    let (n, w, s) = (c.num_keypoints, c.token_dim(), c.state_dim);
    if frames.len() != t_o {
        return Err(PolicyError::shape(
            "observation window",
            format!("{t_o} frames (T_o)"),
            format!("{} frames", frames.len()),
        ));
    }
    let mut desc = Vec::with_capacity(t_o * n * w);
    let mut state = Vec::with_capacity(t_o * s);
    for (i, f) in frames.iter().enumerate() {
        let d = f.descriptors.as_ref().ok_or_else(|| {
            PolicyError::shape(
                format!("observation frame {i} descriptors"),
                format!("[{n}, {w}]"),
                "none",
            )
        })?;
        if d.count() != n {
            return Err(PolicyError::shape(
                format!("observation frame {i} descriptors"),
                format!("[{n}, {w}]"),
                format!("[{}, {}]", d.count(), d.token_dim()),
            ));
        }
        if f.robot_state.len() != s {
            return Err(PolicyError::shape(
                format!("observation frame {i} robot state"),
                format!("[{s}]"),
                format!("[{}]", f.robot_state.len()),
            ));
        }
        desc.extend_from_slice(d.as_slice());
        state.extend_from_slice(&f.robot_state);
    }
    if let Some(v) = desc.iter().chain(&state).find(|v| !v.is_finite()) {
        return Err(PolicyError::shape(
            "observation window",
            "finite values",
            format!("a value {v}"),
        ));
    }
    Ok((desc, state))
}

/// The element-wise median of `samples` rows of `len` values (the mean of the two middle values
/// for an even count, as NumPy's median).
pub fn median_over_samples(values: &[f32], samples: usize, len: usize) -> Vec<f32> {
    let mut column = Vec::with_capacity(samples);
    (0..len)
        .map(|j| {
            column.clear();
            column.extend((0..samples).map(|i| values[i * len + j]));
            column.sort_by(f32::total_cmp);
            let m = samples / 2;
            if samples % 2 == 1 {
                column[m]
            } else {
                0.5 * (column[m - 1] + column[m])
            }
        })
        .collect()
}

impl Policy for SkilPolicy {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: self.config.obs_horizon,
            action_horizon: self.execute_steps,
            action_dim: self.config.action_dim,
        }
    }

    fn reset(&mut self) {
        self.history.clear();
        self.last_stamp = None;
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
            .map_err(|e| PluginError::failed(PLUGIN_NAME, e))?;
        let a = self.config.action_dim;
        let from = (self.config.obs_horizon - 1) * a;
        let to = from + self.execute_steps * a;
        ActionChunk::from_raw(a, chunk[from..to].to_vec()).map_err(PluginError::from)
    }
}

/// Model-size keys of `[policy.params]` that training reads; the plugin checks them against
/// the checkpoint.
pub const WIDTH_KEYS: [&str; 18] = [
    "d_model",
    "n_heads",
    "d_ff",
    "encoder_layers",
    "encoder_dropout",
    "fusion_hidden",
    "cond_dim",
    "down_dims",
    "kernel_size",
    "n_groups",
    "diffusion_step_embed_dim",
    "token_dropout",
    "ensemble",
    "train_timesteps",
    "inference_steps",
    "normalize_positions",
    "tcp_relative_observations",
    "tcp_relative_actions",
];

/// Registers the `skil` policy plugin. Parameters: `checkpoint` (path, required), `seed`,
/// `spec_hash` and the dimensions `num_keypoints`, `state_dim`, `action_dim`, `obs_horizon`,
/// `prediction_horizon`, `action_horizon` (each, when given, must match the checkpoint), and
/// the model-size keys training reads (checked against the checkpoint; `ensemble` and
/// `inference_steps` override it).
pub fn register(registry: &Registry) -> PluginResult<()> {
    let docs = vec![
        ParamDoc::new(
            "checkpoint",
            "path",
            "(required unless the caller gives one)",
            "trained policy (.safetensors); `skil eval --checkpoint` passes its file in the plugin context instead",
        ),
        ParamDoc::new(
            "device",
            "string",
            "\"cpu\"",
            "where the network trains and runs: cpu, cuda[:N] or wgpu[:N] (with the `cuda` / `wgpu` feature)",
        ),
        ParamDoc::new(
            "seed",
            "integer ≥ 0",
            "0",
            "seed of the sampling and dropout draws",
        ),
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
            "samples of the median ensemble",
        ),
        ParamDoc::new(
            "inference_steps",
            "integer ≥ 1",
            "checkpoint's",
            "DDIM steps",
        ),
        ParamDoc::new(
            "execute_steps",
            "integer in 1..=T_p − T_o + 1",
            "action_horizon",
            "actions executed per predicted chunk (evaluation only)",
        ),
        ParamDoc::new(
            "tcp_relative_observations",
            "boolean",
            "false",
            "training: keypoint 3D points and observed TCP positions relative to the newest TCP position (must match the checkpoint)",
        ),
        ParamDoc::new(
            "tcp_relative_actions",
            "boolean",
            "false",
            "training: the actions' first three values (an absolute TCP position) predicted relative to the newest TCP position (must match the checkpoint)",
        ),
        ParamDoc::new(
            "num_keypoints / state_dim / action_dim / *_horizon",
            "integer",
            "(none)",
            "must match the checkpoint when given",
        ),
    ];
    registry.register::<kind::PolicyKind>(
        PLUGIN_NAME,
        "SKIL: keypoint transformer encoder + 1D U-Net diffusion head (burn, CPU)",
        docs,
        |ctx| {
            let prefix = "policy.params";
            let mut p = ParamReader::new(ctx, prefix);
            let named = p.str_opt("checkpoint")?.map(Path::new);
            // A checkpoint the caller gives (`skil eval --checkpoint`) wins over the params'.
            let path = ctx
                .checkpoint()
                .or(named)
                .ok_or_else(|| p.invalid("checkpoint", "required: path of a trained checkpoint"))?;
            let seed = p.usize("seed", 0)? as u64;
            let spec_hash = p.str_opt("spec_hash")?;
            let dims = [
                "num_keypoints",
                "state_dim",
                "action_dim",
                "obs_horizon",
                "prediction_horizon",
                "action_horizon",
            ];
            let mut expected_dims = Vec::new();
            for key in dims {
                if let Some(v) = p.usize_opt(key)? {
                    expected_dims.push((key, v));
                }
            }
            let ensemble = p.usize_opt("ensemble")?;
            let inference_steps = p.usize_opt("inference_steps")?;
            let execute_steps = p.usize_opt("execute_steps")?;
            let device = p.str_opt("device")?;
            let device = skil_nn::open_device(device).map_err(|m| p.invalid("device", m))?;
            for key in WIDTH_KEYS {
                let _ = p.value(key);
            }
            p.finish()?;
            let fail = |e: PolicyError| PluginError::failed(PLUGIN_NAME, e);
            let ckpt = Checkpoint::read(path).map_err(fail)?;
            if let Some(h) = spec_hash {
                ckpt.expect_spec_hash(h).map_err(fail)?;
            }
            let stored = serde_json::to_value(&ckpt.meta.config).unwrap_or_default();
            for (key, v) in expected_dims {
                let found = stored.get(key).and_then(|x| x.as_u64());
                if found != Some(v as u64) {
                    return Err(fail(PolicyError::Mismatch {
                        path: ckpt.path.clone(),
                        field: key.into(),
                        expected: v.to_string(),
                        found: found.map_or("missing".into(), |f| f.to_string()),
                    }));
                }
            }
            // The widths in the spec, if any, must be those of the checkpoint.
            let mut widths = ctx.params().clone();
            widths.retain(|k, _| {
                WIDTH_KEYS.contains(&k) && k != "ensemble" && k != "inference_steps"
            });
            let from_spec = ckpt
                .meta
                .config
                .clone()
                .apply_params(&widths, prefix)
                .map_err(fail)?;
            ckpt.expect_config(&from_spec).map_err(fail)?;
            let mut policy = SkilPolicy::from_checkpoint_on(&ckpt, device)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_matches_numpy() {
        // rows: [1, 5], [3, 2], [2, 9], [10, 4]
        let v = [1.0, 5.0, 3.0, 2.0, 2.0, 9.0, 10.0, 4.0];
        assert_eq!(median_over_samples(&v, 4, 2), vec![2.5, 4.5]);
        assert_eq!(median_over_samples(&v[..6], 3, 2), vec![2.0, 5.0]);
    }
}
