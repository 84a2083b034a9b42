//! Inference: the baselines as a `skil_core::plugin::Policy`, and the `dp` (images) and `dp3`
//! (point clouds) plugin factories.

use std::path::Path;

use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skil_core::plugin::{
    ParamDoc, ParamReader, PluginError, PluginResult, Policy, PolicyInfo, Registry, kind,
};
use skil_core::types::{ActionChunk, ObsWindow};
use skil_nn::DdimSampler;

use crate::checkpoint::DpCheckpoint;
use crate::data::gaussian;
use crate::image::resize;
use crate::model::{DpBatch, ObsTensor};
use crate::points::frame_points;
use crate::{DpError, DpModel, DpNormalizer, DpPolicyConfig, Observation, PARAM_KEYS};

/// The image policy's plugin name.
pub const PLUGIN_NAME: &str = "dp";
/// The point-cloud policy's plugin name.
pub const DP3_PLUGIN_NAME: &str = "dp3";

/// The plugin name of a policy observing `observation`.
pub fn plugin_name(observation: Observation) -> &'static str {
    match observation {
        Observation::Image => PLUGIN_NAME,
        Observation::PointCloud => DP3_PLUGIN_NAME,
    }
}

/// The trained policy: EMA weights of a checkpoint on the CPU backend.
///
/// [`act`](Policy::act) reads the window's T_o camera frames — images resized and
/// centre-cropped, or point clouds cropped and sampled, as in training — and states, runs DDIM from noise drawn from a generator seeded with `seed` (at
/// construction and at every [`reset`](Policy::reset)), maps the chunk back to the action space
/// and returns its slice `[T_o−1 : T_o−1+T_a]`, as Diffusion Policy executes it.
pub struct DpPolicy {
    model: DpModel,
    config: DpPolicyConfig,
    normalizer: DpNormalizer,
    sampler: DdimSampler,
    device: Device,
    rng: ChaCha8Rng,
}

impl std::fmt::Debug for DpPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DpPolicy")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl DpPolicy {
    /// The policy of a checkpoint, on the CPU.
    pub fn from_checkpoint(ckpt: &DpCheckpoint) -> Result<Self, DpError> {
        Self::from_checkpoint_on(ckpt, Device::flex())
    }

    /// The policy of a checkpoint, its network on `device`.
    pub fn from_checkpoint_on(ckpt: &DpCheckpoint, device: Device) -> Result<Self, DpError> {
        let config = ckpt.meta.config.clone();
        let sampler = config
            .schedule_config()
            .init()?
            .ddim(config.inference_steps)?;
        Ok(Self {
            model: ckpt.ema_model(&device)?,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            normalizer: ckpt.meta.normalizer.clone(),
            config,
            sampler,
            device,
        })
    }

    /// The same policy with `steps` DDIM steps.
    pub fn with_inference_steps(mut self, steps: usize) -> Result<Self, DpError> {
        let config = self.config.clone().with_inference_steps(steps);
        config.validate()?;
        self.sampler = config.schedule_config().init()?.ddim(steps)?;
        self.config = config;
        Ok(self)
    }

    /// The same policy drawing its noise from `seed`.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.config.seed = seed;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self
    }

    fn predict(&mut self, obs: &ObsWindow) -> Result<Vec<f32>, DpError> {
        let c = &self.config;
        let frames: Vec<_> = obs.frames().collect();
        if frames.len() != c.obs_horizon {
            return Err(DpError::shape(
                "observation window",
                format!("{} frames", c.obs_horizon),
                frames.len(),
            ));
        }
        let (t_o, s, crop) = (c.obs_horizon, c.state_dim, c.crop_size);
        let mut values = Vec::new();
        let mut states = Vec::with_capacity(t_o * s);
        for (k, frame) in frames.iter().enumerate() {
            let camera = frame.camera.as_ref().ok_or_else(|| {
                DpError::shape(
                    format!("observation frame {k}"),
                    "a camera frame (this policy reads images or depth; hosts pass them in ObsFrame::camera)",
                    "none",
                )
            })?;
            match c.observation {
                Observation::Image => {
                    let resized = resize(&camera.rgb, c.image_size)?;
                    let (top, left) = resized.centre(crop);
                    resized.crop_into(crop, top, left, &mut values)?;
                }
                Observation::PointCloud => {
                    let mut points =
                        frame_points(camera, c.points, c.point_crop_min, c.point_crop_max)?;
                    if let Some(n) = &self.normalizer.points {
                        n.normalize_in_place(&mut points)?;
                    }
                    values.extend(points);
                }
            }
            if frame.robot_state.len() != s {
                return Err(DpError::shape(
                    format!("robot state of frame {k}"),
                    s,
                    frame.robot_state.len(),
                ));
            }
            states.extend(self.normalizer.state.normalize(&frame.robot_state)?);
        }
        let obs = match c.observation {
            Observation::Image => ObsTensor::Images(Tensor::<4>::from_data(
                TensorData::new(values, [t_o, 3, crop, crop]),
                &self.device,
            )),
            Observation::PointCloud => ObsTensor::Points(Tensor::<3>::from_data(
                TensorData::new(values, [t_o, c.points, 3]),
                &self.device,
            )),
        };
        let batch = DpBatch {
            obs,
            states: Tensor::<3>::from_data(TensorData::new(states, [1, t_o, s]), &self.device),
        };
        let cond = self.model.condition(batch)?;
        let (t_p, a) = (c.prediction_horizon, c.action_dim);
        let noise: Vec<f32> = (0..t_p * a).map(|_| gaussian(&mut self.rng)).collect();
        let noise = Tensor::<3>::from_data(TensorData::new(noise, [1, t_p, a]), &self.device);
        let sample = self.model.sample(&self.sampler, cond, noise)?;
        let mut values = sample
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| DpError::shape("sampled actions", "f32 values", format!("{e:?}")))?;
        // Back to the action space, then into the range the demonstrations covered: a constant
        // dimension (a gripper that never moved) maps [−1, 1] to [min − 1, min + 1].
        self.normalizer.action.unnormalize_in_place(&mut values)?;
        self.normalizer.action.clamp_to_limits(&mut values)?;
        let mut actions = values;
        let first = (t_o - 1) * a;
        actions.drain(..first);
        actions.truncate(c.action_horizon * a);
        Ok(actions)
    }
}

impl Policy for DpPolicy {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: self.config.obs_horizon,
            action_horizon: self.config.action_horizon,
            action_dim: self.config.action_dim,
        }
    }

    fn reset(&mut self) {
        self.rng = ChaCha8Rng::seed_from_u64(self.config.seed);
    }

    fn act(&mut self, obs: &ObsWindow) -> PluginResult<ActionChunk> {
        let name = plugin_name(self.config.observation);
        let actions = self
            .predict(obs)
            .map_err(|e| PluginError::failed(name, e))?;
        ActionChunk::from_raw(self.config.action_dim, actions)
            .map_err(|e| PluginError::failed(name, e))
    }
}

/// Adds the `dp` (images) and `dp3` (point clouds) policy plugins to `registry`.
pub fn register(registry: &Registry) -> PluginResult<()> {
    register_one(registry, Observation::Image)?;
    register_one(registry, Observation::PointCloud)
}

fn register_one(registry: &Registry, observation: Observation) -> PluginResult<()> {
    let name = plugin_name(observation);
    let mut docs = vec![
        ParamDoc::new(
            "checkpoint",
            "path",
            "(required unless the caller gives one)",
            "trained policy (.safetensors)",
        ),
        ParamDoc::new("seed", "integer ≥ 0", "0", "seed of the sampling noise"),
        ParamDoc::new(
            "spec_hash",
            "string",
            "(none)",
            "the checkpoint must record this task-spec hash",
        ),
        ParamDoc::new(
            "inference_steps",
            "integer ≥ 1",
            "checkpoint's",
            "DDIM steps",
        ),
    ];
    let (description, own) = match observation {
        Observation::Image => (
            "Diffusion Policy with images: ResNet-18 (GroupNorm) + spatial softmax + 1D U-Net diffusion head (burn, CPU)",
            vec![
                ParamDoc::new(
                    "image_size / crop_size",
                    "integer",
                    "preset's (cpu: 64 / 56, paper: 84 / 76)",
                    "training: the side images are resized to, and the crop the encoder sees",
                ),
                ParamDoc::new(
                    "widths",
                    "array of integers",
                    "preset's (cpu: [16, 32, 64, 128], paper: [64, 128, 256, 512])",
                    "training: ResNet stage widths (GroupNorm of 16 channels per group)",
                ),
                ParamDoc::new(
                    "spatial_keypoints / feature_dim",
                    "integer",
                    "32 / 64",
                    "training: spatial-softmax keypoints (0: global average pooling) and the image feature width",
                ),
            ],
        ),
        Observation::PointCloud => (
            "3D Diffusion Policy: point cloud from depth, farthest-point sampling, DP3's point MLP + 1D U-Net diffusion head (burn, CPU)",
            vec![
                ParamDoc::new(
                    "points",
                    "integer ≥ 1",
                    "512",
                    "training: points per cloud after farthest-point sampling",
                ),
                ParamDoc::new(
                    "point_crop_min / point_crop_max",
                    "[x, y, z] metres",
                    "[safety] workspace",
                    "training: the base-frame box the cloud is cropped to",
                ),
                ParamDoc::new(
                    "point_widths / feature_dim",
                    "array / integer",
                    "[64, 128, 256] / 64",
                    "training: the point MLP's widths and the feature width",
                ),
            ],
        ),
    };
    docs.extend(own);
    docs.push(ParamDoc::new(
        "device",
        "string",
        "\"cpu\"",
        "where the network trains and runs: cpu, cuda[:N] or wgpu[:N] (with the `cuda` / `wgpu` feature)",
    ));
    docs.push(ParamDoc::new(
        "down_dims / kernel_size / n_groups / diffusion_step_embed_dim / train_timesteps",
        "as SKIL's",
        "preset's",
        "training: the U-Net head and DDPM steps, as in the `skil` policy",
    ));
    registry.register::<kind::PolicyKind>(name, description, docs, move |ctx| {
        let mut p = ParamReader::new(ctx, "policy.params");
        let named = p.str_opt("checkpoint")?.map(Path::new);
        let path = ctx
            .checkpoint()
            .or(named)
            .ok_or_else(|| p.invalid("checkpoint", "required: path of a trained checkpoint"))?;
        let seed = p.usize("seed", 0)? as u64;
        let spec_hash = p.str_opt("spec_hash")?;
        let steps = p.usize_opt("inference_steps")?;
        let device = p.str_opt("device")?;
        let device = skil_nn::open_device(device).map_err(|m| p.invalid("device", m))?;
        for key in PARAM_KEYS.iter().chain(&[
            "state_dim",
            "action_dim",
            "obs_horizon",
            "prediction_horizon",
            "action_horizon",
        ]) {
            let _ = p.value(key);
        }
        p.finish()?;
        let fail = |e: DpError| PluginError::failed(name, e);
        let ckpt = DpCheckpoint::read(path).map_err(fail)?;
        if ckpt.meta.config.observation != observation {
            return Err(fail(DpError::checkpoint(
                &ckpt.path,
                format!(
                    "it is a `{}` checkpoint, not a `{name}` one",
                    plugin_name(ckpt.meta.config.observation)
                ),
            )));
        }
        if let Some(h) = spec_hash
            && ckpt.meta.spec_hash.as_deref() != Some(h)
        {
            return Err(fail(DpError::checkpoint(
                &ckpt.path,
                format!(
                    "it records spec hash {:?}, the spec's is {h}",
                    ckpt.meta.spec_hash
                ),
            )));
        }
        let mut policy = DpPolicy::from_checkpoint_on(&ckpt, device)
            .map_err(fail)?
            .with_seed(seed);
        if let Some(k) = steps {
            policy = policy.with_inference_steps(k).map_err(fail)?;
        }
        Ok(Box::new(policy))
    })
}
