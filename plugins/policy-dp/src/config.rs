//! The policy's configuration: dimensions, horizons, image sizes, encoder and U-Net widths and
//! diffusion settings, with Diffusion Policy's sizes (`paper`) and a CPU-sized preset.

use burn::config::Config;
use serde::{Deserialize, Serialize};
use skil_nn::{
    ConditionalUnet1DConfig, DdpmScheduleConfig, PointEncoderConfig, PredictionType,
    ResNetEncoderConfig, SpatialSoftmaxConfig,
};
use toml::Table;

use crate::DpError;

/// Configuration fields a checkpoint may differ in from the spec it is evaluated with (set over
/// the checkpoint's by `[policy.params]` at evaluation).
pub const EVAL_OVERRIDES: [&str; 2] = ["inference_steps", "seed"];

/// What the policy observes of each frame besides the robot state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Observation {
    /// The camera's RGB image (Diffusion Policy, plugin `dp`).
    Image,
    /// A point cloud from the depth image (3D Diffusion Policy, plugin `dp3`).
    PointCloud,
}

/// Everything that fixes the network and its sampling (saved in every checkpoint).
///
/// Images (`observation = image`): each frame's RGB image is resized (squashed) to
/// `image_size²`, then cropped to `crop_size²` — at a random place per image while training
/// (Diffusion Policy's random-crop augmentation), at the centre at inference — and scaled to
/// [0, 1].
///
/// Point clouds (`observation = point_cloud`): each frame's depth pixels are lifted into the
/// robot base frame with the camera model, cropped to the box `point_crop_min`–`point_crop_max`
/// and reduced to `points` points by farthest-point sampling (DP3; x, y, z without colour).
#[derive(Config, Debug, PartialEq)]
pub struct DpPolicyConfig {
    /// Images or point clouds.
    #[config(default = "Observation::Image")]
    pub observation: Observation,
    /// Robot state dimension S.
    pub state_dim: usize,
    /// Action dimension A.
    pub action_dim: usize,
    /// Observation horizon T_o.
    #[config(default = 2)]
    pub obs_horizon: usize,
    /// Prediction horizon T_p (a multiple of 2^(U-Net levels − 1)).
    #[config(default = 16)]
    pub prediction_horizon: usize,
    /// Action horizon T_a (T_o − 1 + T_a ≤ T_p).
    #[config(default = 8)]
    pub action_horizon: usize,
    /// Side the camera image is resized to.
    #[config(default = 84)]
    pub image_size: usize,
    /// Side of the crop the encoder sees (≤ `image_size`).
    #[config(default = 76)]
    pub crop_size: usize,
    /// ResNet stage widths (ResNet-18: 64, 128, 256, 512).
    #[config(default = "vec![64, 128, 256, 512]")]
    pub widths: Vec<usize>,
    /// Spatial-softmax keypoints K of the pooling; 0 pools by a global average instead.
    #[config(default = 32)]
    pub spatial_keypoints: usize,
    /// Width of the per-image feature after the pooling's linear projection.
    #[config(default = 64)]
    pub feature_dim: usize,
    /// U-Net channels per level.
    #[config(default = "vec![256, 512, 1024]")]
    pub down_dims: Vec<usize>,
    /// U-Net kernel size.
    #[config(default = 5)]
    pub kernel_size: usize,
    /// U-Net GroupNorm groups.
    #[config(default = 8)]
    pub n_groups: usize,
    /// Width of the diffusion-step embedding.
    #[config(default = 256)]
    pub diffusion_step_embed_dim: usize,
    /// Points per cloud after farthest-point sampling (DP3: 512 on MetaWorld, 1024 on DexArt).
    #[config(default = 512)]
    pub points: usize,
    /// Widths of the point encoder's per-point MLP (DP3: 64, 128, 256).
    #[config(default = "vec![64, 128, 256]")]
    pub point_widths: Vec<usize>,
    /// Lower corner of the point cloud's crop box, base frame, metres.
    #[config(default = "[-10.0, -10.0, -10.0]")]
    pub point_crop_min: [f64; 3],
    /// Upper corner of the crop box.
    #[config(default = "[10.0, 10.0, 10.0]")]
    pub point_crop_max: [f64; 3],
    /// DDPM training steps.
    #[config(default = 100)]
    pub train_timesteps: usize,
    /// DDIM steps at inference.
    #[config(default = 10)]
    pub inference_steps: usize,
    /// Seed of the sampling noise at inference.
    #[config(default = 0)]
    pub seed: u64,
}

impl DpPolicyConfig {
    /// Diffusion Policy's image configuration (robomimic-style encoder: 84² images cropped to
    /// 76², ResNet-18 widths with GroupNorm, 32-keypoint spatial softmax projected to 64, U-Net
    /// 256/512/1024 with a 256-wide step embedding).
    pub fn paper(state_dim: usize, action_dim: usize) -> Self {
        Self::new(state_dim, action_dim)
    }

    /// The CPU-sized preset: 64² images cropped to 56², ResNet widths 16/32/64/128 (a quarter);
    /// 256 points and point widths 32/64/128 (an eighth of DP3's per-frame work: the per-point
    /// MLP over 512 points at batch 64 took ~1.5 s a step on 2 cores); U-Net 64/128 with a
    /// 64-wide step embedding. The pooling and feature width are the paper's.
    pub fn cpu(state_dim: usize, action_dim: usize) -> Self {
        Self::new(state_dim, action_dim)
            .with_image_size(64)
            .with_crop_size(56)
            .with_widths(vec![16, 32, 64, 128])
            .with_points(256)
            .with_point_widths(vec![32, 64, 128])
            .with_down_dims(vec![64, 128])
            .with_diffusion_step_embed_dim(64)
    }

    /// A preset by name (`cpu` or `paper`) for `observation`. `paper` is DP3's point-cloud
    /// configuration (512 points, widths 64/128/256) with the 256/512/1024 U-Net.
    pub fn preset(
        name: &str,
        observation: Observation,
        state_dim: usize,
        action_dim: usize,
    ) -> Result<Self, DpError> {
        let with = |c: Self| c.with_observation(observation);
        match name {
            "cpu" => Ok(with(Self::cpu(state_dim, action_dim))),
            "paper" => Ok(with(Self::paper(state_dim, action_dim))),
            other => Err(DpError::config(
                "policy.preset",
                format!("unknown preset `{other}` (known: cpu, paper)"),
            )),
        }
    }

    /// Sets the three horizons.
    pub fn with_horizons(self, obs: usize, prediction: usize, action: usize) -> Self {
        self.with_obs_horizon(obs)
            .with_prediction_horizon(prediction)
            .with_action_horizon(action)
    }

    /// Applies the keys of a spec's `[policy.params]` table that set the network or sampling
    /// (see [`PARAM_KEYS`]); other keys are left to the plugin factory. `prefix` names the
    /// table in errors.
    pub fn apply_params(mut self, params: &Table, prefix: &str) -> Result<Self, DpError> {
        let key = |k: &str| format!("{prefix}.{k}");
        let int = |k: &str| -> Result<Option<usize>, DpError> {
            match params.get(k) {
                None => Ok(None),
                Some(toml::Value::Integer(i)) if *i >= 0 => Ok(Some(*i as usize)),
                Some(v) => Err(DpError::config(
                    key(k),
                    format!("expected an integer ≥ 0, got {v}"),
                )),
            }
        };
        let list = |k: &str| -> Result<Option<Vec<usize>>, DpError> {
            let Some(v) = params.get(k) else {
                return Ok(None);
            };
            let bad = || {
                DpError::config(
                    key(k),
                    format!("expected an array of integers ≥ 1, got {v}"),
                )
            };
            v.as_array()
                .ok_or_else(bad)?
                .iter()
                .map(|x| match x.as_integer() {
                    Some(i) if i > 0 => Ok(i as usize),
                    _ => Err(bad()),
                })
                .collect::<Result<Vec<_>, _>>()
                .map(Some)
        };
        macro_rules! set_int {
            ($($name:ident),*) => {$(
                if let Some(v) = int(stringify!($name))? { self.$name = v; }
            )*};
        }
        set_int!(
            points,
            image_size,
            crop_size,
            spatial_keypoints,
            feature_dim,
            kernel_size,
            n_groups,
            diffusion_step_embed_dim,
            train_timesteps,
            inference_steps
        );
        if let Some(v) = int("seed")? {
            self.seed = v as u64;
        }
        if let Some(v) = list("widths")? {
            self.widths = v;
        }
        if let Some(v) = list("down_dims")? {
            self.down_dims = v;
        }
        if let Some(v) = list("point_widths")? {
            self.point_widths = v;
        }
        let corner = |k: &str| -> Result<Option<[f64; 3]>, DpError> {
            let Some(v) = params.get(k) else {
                return Ok(None);
            };
            let bad = || DpError::config(key(k), format!("expected [x, y, z] in metres, got {v}"));
            let values: Vec<f64> = v
                .as_array()
                .ok_or_else(bad)?
                .iter()
                .map(|x| {
                    x.as_float()
                        .or_else(|| x.as_integer().map(|i| i as f64))
                        .ok_or_else(bad)
                })
                .collect::<Result<_, _>>()?;
            <[f64; 3]>::try_from(values).map(Some).map_err(|_| bad())
        };
        if let Some(v) = corner("point_crop_min")? {
            self.point_crop_min = v;
        }
        if let Some(v) = corner("point_crop_max")? {
            self.point_crop_max = v;
        }
        Ok(self)
    }

    /// Checks the configuration; the error names the field.
    pub fn validate(&self) -> Result<(), DpError> {
        let fail = |field: &str, message: String| Err(DpError::config(field, message));
        if self.state_dim == 0 || self.action_dim == 0 {
            return fail(
                "state_dim / action_dim",
                format!("must be ≥ 1, got {} / {}", self.state_dim, self.action_dim),
            );
        }
        if self.obs_horizon == 0 || self.action_horizon == 0 {
            return fail("obs_horizon / action_horizon", "must be ≥ 1".into());
        }
        if self.obs_horizon - 1 + self.action_horizon > self.prediction_horizon {
            return fail(
                "action_horizon",
                format!(
                    "T_o − 1 + T_a = {} exceeds prediction_horizon {}",
                    self.obs_horizon - 1 + self.action_horizon,
                    self.prediction_horizon
                ),
            );
        }
        let levels = self.down_dims.len().max(1);
        let multiple = 1 << (levels - 1);
        if !self.prediction_horizon.is_multiple_of(multiple) {
            return fail(
                "prediction_horizon",
                format!(
                    "{} must be a multiple of {multiple} (2^(U-Net levels − 1))",
                    self.prediction_horizon
                ),
            );
        }
        if self.crop_size == 0 || self.crop_size > self.image_size {
            return fail(
                "crop_size",
                format!(
                    "{} must be in 1..={} (image_size)",
                    self.crop_size, self.image_size
                ),
            );
        }
        if self.feature_dim == 0 {
            return fail("feature_dim", "must be ≥ 1".into());
        }
        if self.points == 0 {
            return fail("points", "must be ≥ 1".into());
        }
        if (0..3).any(|i| {
            self.point_crop_min[i].partial_cmp(&self.point_crop_max[i])
                != Some(std::cmp::Ordering::Less)
        }) {
            return fail(
                "point_crop_min / point_crop_max",
                format!(
                    "{:?} must lie below {:?} on every axis",
                    self.point_crop_min, self.point_crop_max
                ),
            );
        }
        if self.inference_steps == 0 || self.inference_steps > self.train_timesteps {
            return fail(
                "inference_steps",
                format!(
                    "{} must be in 1..={} (train_timesteps)",
                    self.inference_steps, self.train_timesteps
                ),
            );
        }
        match self.observation {
            Observation::Image => self.encoder_config().validate()?,
            Observation::PointCloud
                if self.point_widths.is_empty() || self.point_widths.contains(&0) =>
            {
                return fail(
                    "point_widths",
                    format!("{:?} must be non-empty and positive", self.point_widths),
                );
            }
            Observation::PointCloud => {}
        }
        self.unet_config().validate()?;
        Ok(())
    }

    /// The image backbone's configuration.
    pub fn encoder_config(&self) -> ResNetEncoderConfig {
        ResNetEncoderConfig::new().with_widths(self.widths.clone())
    }

    /// The point encoder's configuration (its output is the feature width).
    pub fn point_encoder_config(&self) -> PointEncoderConfig {
        PointEncoderConfig::new()
            .with_widths(self.point_widths.clone())
            .with_out_channels(self.feature_dim)
    }

    /// The spatial softmax's configuration (`None`: global average pooling).
    pub fn pool_config(&self) -> Option<SpatialSoftmaxConfig> {
        let channels = self.widths.last().copied().unwrap_or(0);
        (self.spatial_keypoints > 0)
            .then(|| SpatialSoftmaxConfig::new(channels).with_keypoints(self.spatial_keypoints))
    }

    /// Width of the pooled map before the projection: 2K or the last stage's width.
    pub fn pooled_dim(&self) -> usize {
        if self.spatial_keypoints > 0 {
            2 * self.spatial_keypoints
        } else {
            self.widths.last().copied().unwrap_or(0)
        }
    }

    /// Width of the U-Net's global condition: the T_o image features and states, as Diffusion
    /// Policy concatenates them.
    pub fn cond_dim(&self) -> usize {
        self.obs_horizon * (self.feature_dim + self.state_dim)
    }

    /// The U-Net's configuration.
    pub fn unet_config(&self) -> ConditionalUnet1DConfig {
        ConditionalUnet1DConfig::new(self.action_dim)
            .with_global_cond_dim(self.cond_dim())
            .with_diffusion_step_embed_dim(self.diffusion_step_embed_dim)
            .with_down_dims(self.down_dims.clone())
            .with_kernel_size(self.kernel_size)
            .with_n_groups(self.n_groups)
    }

    /// The DDPM schedule (sample prediction, as SKIL).
    pub fn schedule_config(&self) -> DdpmScheduleConfig {
        DdpmScheduleConfig::new()
            .with_num_train_timesteps(self.train_timesteps)
            .with_prediction_type(PredictionType::Sample)
    }

    /// The first field in which `other` differs from `self`, leaving out `skip`, as
    /// `(name, ours, theirs)`; the dimensions and horizons first.
    pub fn first_difference_except(
        &self,
        other: &Self,
        skip: &[&str],
    ) -> Option<(String, String, String)> {
        let a = serde_json::to_value(self).ok()?;
        let b = serde_json::to_value(other).ok()?;
        let (a, b) = (a.as_object()?, b.as_object()?);
        let first = [
            "state_dim",
            "action_dim",
            "obs_horizon",
            "prediction_horizon",
            "action_horizon",
        ];
        let keys = first
            .iter()
            .map(|k| k.to_string())
            .chain(a.keys().filter(|k| !first.contains(&k.as_str())).cloned());
        for k in keys {
            if skip.contains(&k.as_str()) {
                continue;
            }
            let (x, y) = (a.get(&k), b.get(&k));
            if x != y {
                let show =
                    |v: Option<&serde_json::Value>| v.map_or("missing".into(), |v| v.to_string());
                return Some((k, show(x), show(y)));
            }
        }
        None
    }
}

/// The `[policy.params]` keys [`DpPolicyConfig::apply_params`] reads.
pub const PARAM_KEYS: [&str; 16] = [
    "points",
    "point_widths",
    "point_crop_min",
    "point_crop_max",
    "image_size",
    "crop_size",
    "widths",
    "spatial_keypoints",
    "feature_dim",
    "down_dims",
    "kernel_size",
    "n_groups",
    "diffusion_step_embed_dim",
    "train_timesteps",
    "inference_steps",
    "seed",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_params_name_their_key() {
        DpPolicyConfig::cpu(8, 4).validate().expect("cpu");
        DpPolicyConfig::paper(8, 4).validate().expect("paper");
        let params: Table = toml::from_str("crop_size = 90").expect("toml");
        let err = DpPolicyConfig::cpu(8, 4)
            .apply_params(&params, "policy.params")
            .expect("apply")
            .validate()
            .expect_err("crop larger than image");
        assert!(err.to_string().contains("crop_size"), "{err}");
        let params: Table = toml::from_str("widths = [16, -1]").expect("toml");
        let err = DpPolicyConfig::cpu(8, 4)
            .apply_params(&params, "policy.params")
            .expect_err("negative width");
        assert!(err.to_string().contains("policy.params.widths"), "{err}");
        let a = DpPolicyConfig::cpu(8, 4);
        let mut b = a.clone().with_crop_size(40);
        b.action_dim = 5;
        assert_eq!(
            a.first_difference_except(&b, &[]).map(|d| d.0),
            Some("action_dim".into())
        );
    }
}
