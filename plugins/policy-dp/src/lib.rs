//! The SKIL paper's two diffusion baselines in burn 0.22, sharing one network skeleton,
//! trainer and checkpoint format:
//!
//! - **`dp`**, Diffusion Policy with image observations (Chi et al. 2023): per camera image a
//!   ResNet-18 layout with GroupNorm trained from scratch, robomimic's spatial-softmax pooling
//!   and a linear projection, random-crop augmentation;
//! - **`dp3`**, 3D Diffusion Policy (Ze et al. 2024): per frame a point cloud lifted from the
//!   depth image, cropped to the workspace and reduced by farthest-point sampling, encoded by
//!   DP3's point MLP with LayerNorm and max pooling.
//!
//! Both put the T_o observation features and robot states into the global condition of the
//! same 1D U-Net head, horizons and DDIM sampling as SKIL's, and train by DDPM with AdamW, a
//! cosine schedule and EMA.
//!
//! - [`DpPolicyConfig`]: sizes and horizons, with the `paper` and `cpu` presets.
//! - [`DpModel`]: the network (blocks in `skil-nn`: [`skil_nn::ResNetEncoder`],
//!   [`skil_nn::SpatialSoftmax`], [`skil_nn::ConditionalUnet1D`]).
//! - [`train()`]: training with validation, EMA, checkpoints and resume, by SKIL's rules.
//! - [`DpPolicy`]: inference as a `skil_core::plugin::Policy`; [`register`] adds it as `dp`.
//! - [`DpTrainable`]: the policy for `skil train`, `eval`, `bench`; [`register_trainable`].
//!
//! The policies read the camera frame of every frame of their observation window
//! (`ObsFrame::camera`), which the runtime passes; hosts that give no camera frames (the C ABI,
//! the gRPC `PolicyService`) cannot run them yet.

#![warn(missing_docs)]

mod checkpoint;
mod config;
mod data;
mod error;
mod image;
mod model;
mod points;
mod policy;
mod train;
mod trainable;

pub use checkpoint::{
    CHECKPOINT_FORMAT, CHECKPOINT_VERSION, DpCheckpoint, DpCheckpointMeta, DpNormalizer,
};
pub use config::{DpPolicyConfig, EVAL_OVERRIDES, Observation, PARAM_KEYS};
pub use data::FrameObs;
pub use error::DpError;
pub use image::{ResizedImage, resize};
pub use model::{DpBatch, DpModel, ImageEncoder, ObsEncoder, ObsTensor};
pub use points::{cropped_points, farthest_point_sampling, frame_points};
pub use policy::{DP3_PLUGIN_NAME, DpPolicy, PLUGIN_NAME, plugin_name, register};
pub use train::{
    BEST_CHECKPOINT, DpEpisode, DpTrainOptions, DpTrainReport, LAST_CHECKPOINT, LOSS_CURVE, train,
};
pub use trainable::{DpTrainable, register_trainable, spec_config};
