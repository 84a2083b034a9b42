//! SKIL-H's two networks (paper, "Cross-embodiment Learning"): the trajectory prediction module
//! and the trajectory-to-action module. Both are SKIL's blocks — keypoint transformer encoder,
//! fusion MLP, FiLM-conditioned 1D U-Net trained by sample prediction — with other inputs.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Bool, Device, Tensor, TensorData};
use skil_nn::{ConditionalUnet1D, DdimSampler, DdpmSchedule, DropoutStream, KeypointEncoder, mish};
use skil_policy_skil::PolicyError;

use crate::SkilHConfig;

/// The trajectory prediction module, as module paths in checkpoints: `encoder.*`,
/// `fusion_1.*`, `fusion_2.*`, `unet.*`.
///
/// Each of the T_o frames' N descriptor tokens goes through SKIL's [`KeypointEncoder`] (W_t,
/// the mean of the kept output tokens); `[W_1 … W_To]` is fused by `Linear → Mish → Linear`
/// into the condition of a U-Net that denoises the keypoints' positions over the next H_p
/// frames as displacements from their positions at the newest frame, `[H_p, 3N]` (frame-major,
/// then keypoint, then x y z): a motion, the same wherever the object stands. No robot state
/// enters: the module learns from robot and human videos alike.
#[derive(Module, Debug)]
pub struct TrajectoryPredictor {
    /// The keypoint transformer encoder over descriptor tokens.
    pub encoder: KeypointEncoder,
    /// Fusion MLP, first layer: T_o·d → hidden.
    pub fusion_1: Linear,
    /// Fusion MLP, second layer: hidden → cond_dim.
    pub fusion_2: Linear,
    /// The diffusion head over `[H_p, 3N]`.
    pub unet: ConditionalUnet1D,
    /// T_o.
    pub obs_horizon: usize,
}

/// The trajectory-to-action module, as module paths in checkpoints: `encoder.*`,
/// `fusion_1.*`, `fusion_2.*`, `unet.*`.
///
/// Its N tokens are the keypoints' trajectories, keypoint i's token its position at the newest
/// frame and its H_p predicted displacements (3 + 3·H_p values); the encoder's pooled output and
/// the T_o robot states are fused into the condition of SKIL's action head over `[T_p, A]`.
#[derive(Module, Debug)]
pub struct TrajectoryActionModel {
    /// The transformer encoder over trajectory tokens.
    pub encoder: KeypointEncoder,
    /// Fusion MLP, first layer: d + T_o·S → hidden.
    pub fusion_1: Linear,
    /// Fusion MLP, second layer: hidden → cond_dim.
    pub fusion_2: Linear,
    /// The action head over `[T_p, A]`.
    pub unet: ConditionalUnet1D,
    /// T_o.
    pub obs_horizon: usize,
    /// S.
    pub state_dim: usize,
}

/// Runs `build` with burn's generator seeded by `seed` (see `skil_nn::init_lock`), then
/// materialises and renumbers the parameters, so that a seed gives one network.
fn seeded<M: Module>(
    device: &Device,
    seed: u64,
    build: impl FnOnce() -> Result<M, PolicyError>,
) -> Result<M, PolicyError> {
    let model = {
        let _guard = skil_nn::init_lock();
        device.seed(seed);
        let model = build()?;
        skil_nn::params::materialize(&model);
        model
    };
    Ok(skil_nn::params::with_sequential_ids(model))
}

/// `MSE(x₀, D(√ᾱ_k x₀ + √(1−ᾱ_k) ε, k))` of a U-Net under condition `cond`.
fn sample_loss(
    unet: &ConditionalUnet1D,
    schedule: &DdpmSchedule,
    cond: Tensor<2>,
    clean: Tensor<3>,
    noise: Tensor<3>,
    timesteps: &[usize],
) -> Result<Tensor<1>, PolicyError> {
    let device = clean.device();
    let noisy = schedule.add_noise(clean.clone(), noise.clone(), timesteps)?;
    let steps: Vec<f32> = timesteps.iter().map(|t| *t as f32).collect();
    let steps = Tensor::<1>::from_data(TensorData::new(steps, [timesteps.len()]), &device);
    let pred = unet.forward(noisy, steps, Some(cond))?;
    let target = schedule.target(clean, noise);
    Ok((pred - target).square().mean())
}

impl TrajectoryPredictor {
    /// A network with burn's default initialisation drawn from `seed` (reproducible).
    pub fn init(config: &SkilHConfig, device: &Device, seed: u64) -> Result<Self, PolicyError> {
        config.validate()?;
        let c = &config.skil;
        seeded(device, seed, || {
            Ok(Self {
                encoder: c.encoder_config().init(device)?,
                fusion_1: LinearConfig::new(c.obs_horizon * c.d_model, c.fusion_hidden)
                    .init(device),
                fusion_2: LinearConfig::new(c.fusion_hidden, c.cond_dim).init(device),
                unet: config.trajectory_unet_config().init(device)?,
                obs_horizon: c.obs_horizon,
            })
        })
    }

    /// The condition `[B, cond_dim]` of descriptors `[B, T_o, N, N+3]`; `keep` `[B·T_o, N]`
    /// marks the kept tokens (all when `None`), `dropout` gives the encoder's dropout masks
    /// while training.
    pub fn condition(
        &self,
        descriptors: Tensor<4>,
        keep: Option<Tensor<2, Bool>>,
        dropout: Option<&mut DropoutStream>,
    ) -> Result<Tensor<2>, PolicyError> {
        let [b, to, n, w] = descriptors.dims();
        let d_in = self.encoder.d_input();
        if to != self.obs_horizon || w != d_in || n + 3 != w || b == 0 {
            return Err(PolicyError::shape(
                "descriptors",
                format!(
                    "[B ≥ 1, {}, {}, {d_in}]",
                    self.obs_horizon,
                    d_in.saturating_sub(3)
                ),
                format!("{:?}", descriptors.dims()),
            ));
        }
        let frames = descriptors.reshape([b * to, n, w]);
        let emb = match keep {
            Some(k) => self.encoder.forward_masked(frames, k, dropout)?,
            None => self.encoder.forward(frames, dropout)?,
        };
        let x = emb.reshape([b, to * self.encoder.d_model()]);
        Ok(self.fusion_2.forward(mish(self.fusion_1.forward(x))))
    }

    /// The sample-prediction loss of displacements `trajectories` `[B, H_p, 3N]` (normalised)
    /// with noise ε and steps k, as SKIL's.
    #[allow(clippy::too_many_arguments)]
    pub fn loss(
        &self,
        schedule: &DdpmSchedule,
        descriptors: Tensor<4>,
        keep: Option<Tensor<2, Bool>>,
        trajectories: Tensor<3>,
        noise: Tensor<3>,
        timesteps: &[usize],
        dropout: Option<&mut DropoutStream>,
    ) -> Result<Tensor<1>, PolicyError> {
        let cond = self.condition(descriptors, keep, dropout)?;
        sample_loss(&self.unet, schedule, cond, trajectories, noise, timesteps)
    }

    /// DDIM sampling from `noise` `[B, H_p, 3N]` under `cond` → normalised displacements.
    pub fn sample(
        &self,
        sampler: &DdimSampler,
        cond: Tensor<2>,
        noise: Tensor<3>,
    ) -> Result<Tensor<3>, PolicyError> {
        Ok(sampler.sample(noise, |x, t| self.unet.forward(x, t, Some(cond.clone())))?)
    }
}

/// Trajectory tokens `[B, N, 3 + 3·H_p]` (keypoint i's token: its position `[B, N, 3]` at the
/// newest frame, then its H_p displacements) of predicted displacements `[B, H_p, 3N]`.
pub fn trajectory_tokens(positions: Tensor<3>, displacements: Tensor<3>) -> Tensor<3> {
    let [b, h, n3] = displacements.dims();
    let n = n3 / 3;
    let per_keypoint = displacements
        .reshape([b, h, n, 3])
        .swap_dims(1, 2)
        .reshape([b, n, h * 3]);
    Tensor::cat(vec![positions, per_keypoint], 2)
}

impl TrajectoryActionModel {
    /// A network with burn's default initialisation drawn from `seed` (reproducible).
    pub fn init(config: &SkilHConfig, device: &Device, seed: u64) -> Result<Self, PolicyError> {
        config.validate()?;
        let c = &config.skil;
        let fusion_in = c.d_model + c.obs_horizon * c.state_dim;
        seeded(device, seed, || {
            Ok(Self {
                encoder: config.action_encoder_config().init(device)?,
                fusion_1: LinearConfig::new(fusion_in, c.fusion_hidden).init(device),
                fusion_2: LinearConfig::new(c.fusion_hidden, c.cond_dim).init(device),
                unet: c.unet_config().init(device)?,
                obs_horizon: c.obs_horizon,
                state_dim: c.state_dim,
            })
        })
    }

    /// The condition `[B, cond_dim]` of trajectory tokens `[B, N, 3 + 3·H_p]` and robot states
    /// `[B, T_o, S]`.
    pub fn condition(
        &self,
        tokens: Tensor<3>,
        state: Tensor<3>,
        dropout: Option<&mut DropoutStream>,
    ) -> Result<Tensor<2>, PolicyError> {
        let [b, n, w] = tokens.dims();
        let d_in = self.encoder.d_input();
        if w != d_in || b == 0 || n == 0 {
            return Err(PolicyError::shape(
                "trajectory tokens",
                format!("[B ≥ 1, N ≥ 1, {d_in}]"),
                format!("{:?}", tokens.dims()),
            ));
        }
        let (t_o, s) = (self.obs_horizon, self.state_dim);
        if state.dims() != [b, t_o, s] {
            return Err(PolicyError::shape(
                "robot state",
                format!("[{b}, {t_o}, {s}]"),
                format!("{:?}", state.dims()),
            ));
        }
        let emb = self.encoder.forward(tokens, dropout)?;
        let x = Tensor::cat(vec![emb, state.reshape([b, t_o * s])], 1);
        Ok(self.fusion_2.forward(mish(self.fusion_1.forward(x))))
    }

    /// The sample-prediction loss of `actions` `[B, T_p, A]` (normalised), as SKIL's.
    #[allow(clippy::too_many_arguments)]
    pub fn loss(
        &self,
        schedule: &DdpmSchedule,
        tokens: Tensor<3>,
        state: Tensor<3>,
        actions: Tensor<3>,
        noise: Tensor<3>,
        timesteps: &[usize],
        dropout: Option<&mut DropoutStream>,
    ) -> Result<Tensor<1>, PolicyError> {
        let cond = self.condition(tokens, state, dropout)?;
        sample_loss(&self.unet, schedule, cond, actions, noise, timesteps)
    }

    /// DDIM sampling from `noise` `[B, T_p, A]` under `cond` → normalised actions.
    pub fn sample(
        &self,
        sampler: &DdimSampler,
        cond: Tensor<2>,
        noise: Tensor<3>,
    ) -> Result<Tensor<3>, PolicyError> {
        Ok(sampler.sample(noise, |x, t| self.unet.forward(x, t, Some(cond.clone())))?)
    }
}
