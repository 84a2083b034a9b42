//! The baselines' network: an observation encoder — per image ResNet (GroupNorm) → spatial
//! softmax (or a global average) → linear projection (Diffusion Policy), or per point cloud
//! DP3's point MLP → max → projection (3D Diffusion Policy) — whose T_o features and robot
//! states are concatenated into the global condition of the same 1D U-Net head as SKIL's.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor, TensorData};
use skil_nn::{
    ConditionalUnet1D, DdimSampler, DdpmSchedule, PointEncoder, ResNetEncoder, SpatialSoftmax,
};

use crate::{DpError, DpPolicyConfig, Observation};

/// Diffusion Policy's image encoder: `encoder.*`, `pool.*`, `project.*` in checkpoints.
#[derive(Module, Debug)]
pub struct ImageEncoder {
    /// The image backbone.
    pub encoder: ResNetEncoder,
    /// Spatial softmax (absent: global average pooling).
    pub pool: Option<SpatialSoftmax>,
    /// Pooled map → per-image feature.
    pub project: Linear,
    /// Crop side the encoder is fed.
    pub crop_size: usize,
}

/// The observation encoder of either baseline.
// One per network, never in a collection, and burn's `Module` is not implemented for `Box`:
// the size difference of the variants costs nothing here.
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum ObsEncoder {
    /// Images `[B·T_o, 3, c, c]`.
    Image(ImageEncoder),
    /// Point clouds `[B·T_o, K, 3]`.
    Points(PointEncoder),
}

/// The network, as module paths in checkpoints: `obs.*` (the observation encoder), `unet.*`.
#[derive(Module, Debug)]
pub struct DpModel {
    /// The observation encoder.
    pub obs: ObsEncoder,
    /// The diffusion head.
    pub unet: ConditionalUnet1D,
    /// T_o.
    pub obs_horizon: usize,
    /// S.
    pub state_dim: usize,
}

/// What a batch observes besides the state, frame-major within a sample.
pub enum ObsTensor {
    /// Cropped images `[B·T_o, 3, c, c]` in [0, 1].
    Images(Tensor<4>),
    /// Normalised point clouds `[B·T_o, K, 3]`.
    Points(Tensor<3>),
}

impl ObsTensor {
    fn frames(&self) -> usize {
        match self {
            Self::Images(t) => t.dims()[0],
            Self::Points(t) => t.dims()[0],
        }
    }
}

/// A training or inference batch on the device.
pub struct DpBatch {
    /// Images or point clouds.
    pub obs: ObsTensor,
    /// Normalised states `[B, T_o, S]`.
    pub states: Tensor<3>,
}

impl DpBatch {
    /// Samples `rows` of the batch (`T_o` observation frames each; a view: slicing the leading
    /// dimension copies nothing).
    pub fn part(&self, rows: std::ops::Range<usize>) -> DpBatch {
        let t_o = self.states.dims()[1];
        let (start, len) = (rows.start * t_o, rows.len() * t_o);
        DpBatch {
            obs: match &self.obs {
                ObsTensor::Images(t) => ObsTensor::Images(t.clone().narrow(0, start, len)),
                ObsTensor::Points(t) => ObsTensor::Points(t.clone().narrow(0, start, len)),
            },
            states: self.states.clone().narrow(0, rows.start, rows.len()),
        }
    }
}

impl DpModel {
    /// A network with burn's default initialisation drawn from `seed` (under
    /// [`skil_nn::init_lock`]), every parameter materialised and numbered in visiting order.
    pub fn init(config: &DpPolicyConfig, device: &Device, seed: u64) -> Result<Self, DpError> {
        config.validate()?;
        let model = {
            let _guard = skil_nn::init_lock();
            device.seed(seed);
            let obs = match config.observation {
                Observation::Image => ObsEncoder::Image(ImageEncoder {
                    encoder: config.encoder_config().init(device)?,
                    pool: config.pool_config().map(|c| c.init(device)).transpose()?,
                    project: LinearConfig::new(config.pooled_dim(), config.feature_dim)
                        .init(device),
                    crop_size: config.crop_size,
                }),
                Observation::PointCloud => {
                    ObsEncoder::Points(config.point_encoder_config().init(device)?)
                }
            };
            let model = Self {
                obs,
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

    /// Per-frame features `[B·T_o, feature_dim]`.
    pub fn features(&self, obs: ObsTensor) -> Result<Tensor<2>, DpError> {
        match (&self.obs, obs) {
            (ObsEncoder::Image(e), ObsTensor::Images(images)) => {
                let c = e.crop_size;
                let [n, ch, h, w] = images.dims();
                if (ch, h, w) != (3, c, c) {
                    return Err(DpError::shape(
                        "images",
                        format!("[{n}, 3, {c}, {c}]"),
                        format!("{:?}", images.dims()),
                    ));
                }
                let maps = e.encoder.forward(images)?;
                let pooled = match &e.pool {
                    Some(pool) => pool.forward(maps)?,
                    None => {
                        let [b, c, h, w] = maps.dims();
                        maps.reshape([b, c, h * w]).mean_dim(2).reshape([b, c])
                    }
                };
                Ok(e.project.forward(pooled))
            }
            (ObsEncoder::Points(e), ObsTensor::Points(points)) => Ok(e.forward(points)?),
            (ObsEncoder::Image(_), ObsTensor::Points(_)) => Err(DpError::shape(
                "observation",
                "images (an image policy)",
                "point clouds",
            )),
            (ObsEncoder::Points(_), ObsTensor::Images(_)) => Err(DpError::shape(
                "observation",
                "point clouds (a point-cloud policy)",
                "images",
            )),
        }
    }

    /// The global condition `[B, T_o · (F + S)]`: each sample's T_o features, then its T_o
    /// states (Diffusion Policy's `obs_features.reshape(B, -1)` with the state among the
    /// observations).
    pub fn condition(&self, batch: DpBatch) -> Result<Tensor<2>, DpError> {
        let [b, t_o, s] = batch.states.dims();
        if t_o != self.obs_horizon || s != self.state_dim || b == 0 {
            return Err(DpError::shape(
                "robot state",
                format!("[B ≥ 1, {}, {}]", self.obs_horizon, self.state_dim),
                format!("{:?}", batch.states.dims()),
            ));
        }
        if batch.obs.frames() != b * t_o {
            return Err(DpError::shape(
                "observation frames",
                b * t_o,
                batch.obs.frames(),
            ));
        }
        let features = self.features(batch.obs)?;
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
        assert!(
            pa.keys().any(|k| k.ends_with("pool.conv.weight")),
            "{:?}",
            pa.keys()
        );
        assert!(pa.contains_key("unet.final_conv.weight"));
        let batch = DpBatch {
            obs: ObsTensor::Images(Tensor::<4>::zeros([6, 3, 16, 16], &device)),
            states: Tensor::<3>::zeros([3, 2, 3], &device),
        };
        let cond = a.condition(batch).expect("cond");
        assert_eq!(cond.dims(), [3, cfg.cond_dim()]);
        let bad = DpBatch {
            obs: ObsTensor::Images(Tensor::<4>::zeros([6, 3, 20, 20], &device)),
            states: Tensor::<3>::zeros([3, 2, 3], &device),
        };
        let err = a.condition(bad).expect_err("uncropped");
        assert!(err.to_string().contains("[6, 3, 16, 16]"), "{err}");
        let avg = DpModel::init(&cfg.clone().with_spatial_keypoints(0), &device, 3).expect("avg");
        assert!(matches!(&avg.obs, ObsEncoder::Image(e) if e.pool.is_none()));
        let batch = DpBatch {
            obs: ObsTensor::Images(Tensor::<4>::ones([2, 3, 16, 16], &device)),
            states: Tensor::<3>::zeros([1, 2, 3], &device),
        };
        assert_eq!(
            avg.condition(batch).expect("cond").dims(),
            [1, cfg.cond_dim()]
        );
        let points_cfg = cfg
            .clone()
            .with_observation(Observation::PointCloud)
            .with_point_widths(vec![8, 16]);
        let dp3 = DpModel::init(&points_cfg, &device, 3).expect("dp3");
        let batch = DpBatch {
            obs: ObsTensor::Points(Tensor::<3>::ones([4, 10, 3], &device)),
            states: Tensor::<3>::zeros([2, 2, 3], &device),
        };
        assert_eq!(
            dp3.condition(batch).expect("cond").dims(),
            [2, points_cfg.cond_dim()]
        );
        let wrong = DpBatch {
            obs: ObsTensor::Images(Tensor::<4>::ones([4, 3, 16, 16], &device)),
            states: Tensor::<3>::zeros([2, 2, 3], &device),
        };
        let err = dp3
            .condition(wrong)
            .expect_err("images for a point-cloud policy");
        assert!(err.to_string().contains("point clouds"), "{err}");
    }
}
