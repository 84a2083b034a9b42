//! The image Diffusion Policy network: per image ResNet (GroupNorm) → spatial softmax (or a
//! global average) → linear projection; the T_o image features and robot states concatenated
//! into the global condition of the same 1D U-Net head as SKIL's.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor, TensorData};
use skil_nn::{ConditionalUnet1D, DdimSampler, DdpmSchedule, ResNetEncoder, SpatialSoftmax};

use crate::{DpError, DpPolicyConfig};

/// The network, as module paths in checkpoints: `encoder.*`, `pool.*`, `project.*`, `unet.*`.
#[derive(Module, Debug)]
pub struct DpModel {
    /// The image backbone.
    pub encoder: ResNetEncoder,
    /// Spatial softmax (absent: global average pooling).
    pub pool: Option<SpatialSoftmax>,
    /// Pooled map → per-image feature.
    pub project: Linear,
    /// The diffusion head.
    pub unet: ConditionalUnet1D,
    /// T_o.
    pub obs_horizon: usize,
    /// S.
    pub state_dim: usize,
    /// Crop side the encoder is fed.
    pub crop_size: usize,
}

struct Materialize;

impl ModuleVisitor for Materialize {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let _ = param.val();
    }
}

/// Parameter ids 1, 2, … in visiting order, so a saved optimiser state applies to another
/// instance of the network (burn keys optimiser state by parameter id).
struct SequentialIds {
    next: u64,
}

impl ModuleMapper for SequentialIds {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (_, value, mapper) = param.consume();
        self.next += 1;
        Param::from_mapped_value(ParamId::from(self.next), value, mapper)
    }
}

/// A training or inference batch on the device.
pub struct DpBatch {
    /// Cropped images `[B·T_o, 3, c, c]` in [0, 1], frame-major within a sample.
    pub images: Tensor<4>,
    /// Normalised states `[B, T_o, S]`.
    pub states: Tensor<3>,
}

impl DpModel {
    /// A network with burn's default initialisation drawn from `seed` (under
    /// [`skil_nn::init_lock`]), every parameter materialised and numbered in visiting order.
    pub fn init(config: &DpPolicyConfig, device: &Device, seed: u64) -> Result<Self, DpError> {
        config.validate()?;
        let model = {
            let _guard = skil_nn::init_lock();
            device.seed(seed);
            let pool = config.pool_config().map(|c| c.init(device)).transpose()?;
            let model = Self {
                encoder: config.encoder_config().init(device)?,
                pool,
                project: LinearConfig::new(config.pooled_dim(), config.feature_dim).init(device),
                unet: config.unet_config().init(device)?,
                obs_horizon: config.obs_horizon,
                state_dim: config.state_dim,
                crop_size: config.crop_size,
            };
            model.visit(&mut Materialize);
            model
        };
        Ok(model.with_sequential_ids())
    }

    /// The same network with parameter ids 1, 2, … in visiting order.
    pub fn with_sequential_ids(self) -> Self {
        self.map(&mut SequentialIds { next: 0 })
    }

    /// Per-image features `[B·T_o, feature_dim]` of images `[B·T_o, 3, c, c]`.
    pub fn image_features(&self, images: Tensor<4>) -> Result<Tensor<2>, DpError> {
        let maps = self.encoder.forward(images)?;
        let pooled = match &self.pool {
            Some(pool) => pool.forward(maps)?,
            None => {
                let [b, c, h, w] = maps.dims();
                maps.reshape([b, c, h * w]).mean_dim(2).reshape([b, c])
            }
        };
        Ok(self.project.forward(pooled))
    }

    /// The global condition `[B, T_o · (F + S)]`: each sample's T_o features, then its T_o
    /// states (Diffusion Policy's `obs_features.reshape(B, -1)` with the state among the
    /// observations).
    pub fn condition(&self, batch: DpBatch) -> Result<Tensor<2>, DpError> {
        let [b, t_o, s] = batch.states.dims();
        let c = self.crop_size;
        if t_o != self.obs_horizon || s != self.state_dim || b == 0 {
            return Err(DpError::shape(
                "robot state",
                format!("[B ≥ 1, {}, {}]", self.obs_horizon, self.state_dim),
                format!("{:?}", batch.states.dims()),
            ));
        }
        if batch.images.dims() != [b * t_o, 3, c, c] {
            return Err(DpError::shape(
                "images",
                format!("[{}, 3, {c}, {c}]", b * t_o),
                format!("{:?}", batch.images.dims()),
            ));
        }
        let features = self.image_features(batch.images)?;
        let f = features.dims()[1];
        Ok(Tensor::cat(
            vec![
                features.reshape([b, t_o * f]),
                batch.states.reshape([b, t_o * s]),
            ],
            1,
        ))
    }

    /// The sample-prediction loss `MSE(a, D(o, √ᾱ_k a + √(1−ᾱ_k) ε, k))` of a batch with noise
    /// ε `[B, T_p, A]` and steps k; a one-element tensor.
    pub fn loss(
        &self,
        schedule: &DdpmSchedule,
        batch: DpBatch,
        actions: Tensor<3>,
        noise: Tensor<3>,
        timesteps: &[usize],
    ) -> Result<Tensor<1>, DpError> {
        let cond = self.condition(batch)?;
        let device = actions.device();
        let noisy = schedule.add_noise(actions.clone(), noise.clone(), timesteps)?;
        let steps: Vec<f32> = timesteps.iter().map(|t| *t as f32).collect();
        let steps = Tensor::<1>::from_data(TensorData::new(steps, [timesteps.len()]), &device);
        let pred = self.unet.forward(noisy, steps, Some(cond))?;
        Ok((pred - schedule.target(actions, noise)).square().mean())
    }

    /// DDIM sampling from `noise` `[B, T_p, A]` under `cond` → normalised actions.
    pub fn sample(
        &self,
        sampler: &DdimSampler,
        cond: Tensor<2>,
        noise: Tensor<3>,
    ) -> Result<Tensor<3>, DpError> {
        Ok(sampler.sample(noise, |x, t| self.unet.forward(x, t, Some(cond.clone())))?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skil_nn::params::export_params;

    fn tiny() -> DpPolicyConfig {
        DpPolicyConfig::cpu(3, 2)
            .with_image_size(20)
            .with_crop_size(16)
            .with_widths(vec![8, 16])
            .with_spatial_keypoints(4)
            .with_feature_dim(8)
            .with_down_dims(vec![16, 32])
            .with_diffusion_step_embed_dim(8)
            .with_horizons(2, 4, 2)
    }

    #[test]
    fn seeded_init_is_reproducible_and_the_condition_has_its_width() {
        let device = Device::flex();
        let cfg = tiny();
        let a = DpModel::init(&cfg, &device, 3).expect("init");
        let b = DpModel::init(&cfg, &device, 3).expect("init");
        let (pa, pb) = (export_params(&a).expect("a"), export_params(&b).expect("b"));
        assert_eq!(pa, pb);
        assert!(pa.contains_key("pool.conv.weight") && pa.contains_key("unet.final_conv.weight"));
        let batch = DpBatch {
            images: Tensor::<4>::zeros([6, 3, 16, 16], &device),
            states: Tensor::<3>::zeros([3, 2, 3], &device),
        };
        let cond = a.condition(batch).expect("cond");
        assert_eq!(cond.dims(), [3, cfg.cond_dim()]);
        let bad = DpBatch {
            images: Tensor::<4>::zeros([6, 3, 20, 20], &device),
            states: Tensor::<3>::zeros([3, 2, 3], &device),
        };
        let err = a.condition(bad).expect_err("uncropped");
        assert!(err.to_string().contains("[6, 3, 16, 16]"), "{err}");
        let avg = DpModel::init(&cfg.clone().with_spatial_keypoints(0), &device, 3).expect("avg");
        assert!(avg.pool.is_none());
        let batch = DpBatch {
            images: Tensor::<4>::ones([2, 3, 16, 16], &device),
            states: Tensor::<3>::zeros([1, 2, 3], &device),
        };
        assert_eq!(
            avg.condition(batch).expect("cond").dims(),
            [1, cfg.cond_dim()]
        );
    }
}
