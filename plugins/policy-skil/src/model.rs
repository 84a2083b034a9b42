//! The SKIL network: per-frame keypoint encoder → fusion MLP over the observation window and the
//! robot state → global condition of Diffusion Policy's 1D U-Net over the prediction horizon.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Bool, Device, Tensor, TensorData};
use skil_nn::{ConditionalUnet1D, DdimSampler, DdpmSchedule, DropoutStream, KeypointEncoder, mish};

use crate::{PolicyError, SkilPolicyConfig};

/// The SKIL policy network (paper, "Policy Module"), as module paths in checkpoints:
/// `encoder.*`, `fusion_1.*`, `fusion_2.*`, `unet.*`.
///
/// For an observation window of T_o frames: each frame's N descriptor tokens go through the
/// [`KeypointEncoder`] (mean of the kept output tokens, W_t ∈ R^d); the T_o embeddings and the
/// T_o robot states are concatenated, `[W_1 … W_To, S_1 … S_To]`, and fused by
/// `Linear → Mish → Linear` into the global condition U; the [`ConditionalUnet1D`] denoises an
/// action sequence of T_p steps conditioned on U and the diffusion step, predicting the clean
/// sample.
#[derive(Module, Debug)]
pub struct SkilModel {
    /// The keypoint transformer encoder.
    pub encoder: KeypointEncoder,
    /// Fusion MLP, first layer: T_o·(d + S) → hidden.
    pub fusion_1: Linear,
    /// Fusion MLP, second layer: hidden → cond_dim.
    pub fusion_2: Linear,
    /// The diffusion head.
    pub unet: ConditionalUnet1D,
    /// T_o.
    pub obs_horizon: usize,
    /// S.
    pub state_dim: usize,
}

impl SkilModel {
    /// A network with burn's default initialisation drawn from `seed` (reproducible), with
    /// every parameter materialised and numbered in visiting order.
    pub fn init(
        config: &SkilPolicyConfig,
        device: &Device,
        seed: u64,
    ) -> Result<Self, PolicyError> {
        config.validate()?;
        let fusion_in = config.obs_horizon * (config.d_model + config.state_dim);
        let model = {
            // burn's initialisers draw from its process-wide generator (see `skil_nn::init_lock`).
            // Dropout does not: its masks come from the trainer's `DropoutStream`.
            let _guard = skil_nn::init_lock();
            device.seed(seed);
            let model = Self {
                encoder: config.encoder_config().init(device)?,
                fusion_1: LinearConfig::new(fusion_in, config.fusion_hidden).init(device),
                fusion_2: LinearConfig::new(config.fusion_hidden, config.cond_dim).init(device),
                unet: config.unet_config().init(device)?,
                obs_horizon: config.obs_horizon,
                state_dim: config.state_dim,
            };
            skil_nn::params::materialize(&model);
            model
        };
        Ok(model.with_sequential_ids())
    }

    /// The same network with parameter ids 1, 2, … in visiting order.
    pub fn with_sequential_ids(self) -> Self {
        skil_nn::params::with_sequential_ids(self)
    }

    /// The global condition `[B, cond_dim]` of descriptors `[B, T_o, N, N+3]` and states
    /// `[B, T_o, S]`; `keep` `[B·T_o, N]` marks the kept tokens of each frame (all when `None`).
    /// The encoder's dropout (while training) takes its masks from `dropout`; `None` (inference,
    /// validation) means no dropout.
    pub fn condition(
        &self,
        descriptors: Tensor<4>,
        state: Tensor<3>,
        keep: Option<Tensor<2, Bool>>,
        dropout: Option<&mut DropoutStream>,
    ) -> Result<Tensor<2>, PolicyError> {
        let [b, to, n, w] = descriptors.dims();
        let (t_o, s, d_in) = (self.obs_horizon, self.state_dim, self.encoder.d_input());
        if to != t_o || w != d_in || n + 3 != w || b == 0 {
            return Err(PolicyError::shape(
                "descriptors",
                format!("[B ≥ 1, {t_o}, {}, {d_in}]", d_in.saturating_sub(3)),
                format!("{:?}", descriptors.dims()),
            ));
        }
        if state.dims() != [b, t_o, s] {
            return Err(PolicyError::shape(
                "robot state",
                format!("[{b}, {t_o}, {s}]"),
                format!("{:?}", state.dims()),
            ));
        }
        let frames = descriptors.reshape([b * t_o, n, w]);
        let emb = match keep {
            Some(k) => self.encoder.forward_masked(frames, k, dropout)?,
            None => self.encoder.forward(frames, dropout)?,
        };
        let d = self.encoder.d_model();
        let x = Tensor::cat(
            vec![emb.reshape([b, t_o * d]), state.reshape([b, t_o * s])],
            1,
        );
        Ok(self.fusion_2.forward(mish(self.fusion_1.forward(x))))
    }

    /// The network's prediction of the clean action sequence from `noisy` `[B, T_p, A]` at
    /// diffusion steps `timesteps` `[B]` under condition `cond` `[B, cond_dim]`.
    pub fn denoise(
        &self,
        noisy: Tensor<3>,
        timesteps: Tensor<1>,
        cond: Tensor<2>,
    ) -> Result<Tensor<3>, PolicyError> {
        Ok(self.unet.forward(noisy, timesteps, Some(cond))?)
    }

    /// The sample-prediction loss of a batch: `MSE(a, D(o, √ᾱ_k a + √(1−ᾱ_k) ε, k))` with the
    /// given noise ε `[B, T_p, A]` and steps k (one per sample), dropout masks from `dropout` as
    /// in [`condition`](Self::condition). Returns a one-element tensor.
    #[allow(clippy::too_many_arguments)]
    pub fn loss(
        &self,
        schedule: &DdpmSchedule,
        descriptors: Tensor<4>,
        state: Tensor<3>,
        keep: Option<Tensor<2, Bool>>,
        actions: Tensor<3>,
        noise: Tensor<3>,
        timesteps: &[usize],
        dropout: Option<&mut DropoutStream>,
    ) -> Result<Tensor<1>, PolicyError> {
        let cond = self.condition(descriptors, state, keep, dropout)?;
        let device = actions.device();
        let noisy = schedule.add_noise(actions.clone(), noise.clone(), timesteps)?;
        let steps: Vec<f32> = timesteps.iter().map(|t| *t as f32).collect();
        let steps = Tensor::<1>::from_data(TensorData::new(steps, [timesteps.len()]), &device);
        let pred = self.denoise(noisy, steps, cond)?;
        let target = schedule.target(actions, noise);
        Ok((pred - target).square().mean())
    }

    /// DDIM sampling from `noise` `[B, T_p, A]` (x_T) under condition `cond` `[B, cond_dim]`
    /// (computed once and reused at every step) → normalised actions `[B, T_p, A]`.
    pub fn sample(
        &self,
        sampler: &DdimSampler,
        cond: Tensor<2>,
        noise: Tensor<3>,
    ) -> Result<Tensor<3>, PolicyError> {
        Ok(sampler.sample(noise, |x, t| self.unet.forward(x, t, Some(cond.clone())))?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skil_nn::params::export_params;

    #[test]
    fn seeded_init_is_reproducible_and_shapes_check() {
        let cfg = SkilPolicyConfig::cpu(5, 3, 2)
            .with_d_model(16)
            .with_n_heads(2)
            .with_d_ff(16)
            .with_fusion_hidden(16)
            .with_cond_dim(8)
            .with_down_dims(vec![8, 16])
            .with_diffusion_step_embed_dim(8);
        let device = Device::flex();
        let a = SkilModel::init(&cfg, &device, 3).expect("init");
        let b = SkilModel::init(&cfg, &device, 3).expect("init");
        let c = SkilModel::init(&cfg, &device, 4).expect("init");
        let (pa, pb, pc) = (
            export_params(&a).expect("a"),
            export_params(&b).expect("b"),
            export_params(&c).expect("c"),
        );
        assert_eq!(pa, pb);
        assert_ne!(pa, pc);
        assert!(pa.contains_key("unet.final_conv.weight"));
        assert!(pa.contains_key("fusion_1.weight"));
        let desc = Tensor::<4>::zeros([3, 2, 5, 8], &device);
        let state = Tensor::<3>::zeros([3, 2, 3], &device);
        let cond = a.condition(desc, state.clone(), None, None).expect("cond");
        assert_eq!(cond.dims(), [3, 8]);
        let bad = Tensor::<4>::zeros([3, 2, 5, 7], &device);
        let err = a.condition(bad, state, None, None).expect_err("width");
        assert!(err.to_string().contains("[B ≥ 1, 2, 5, 8]"), "{err}");
    }
}
