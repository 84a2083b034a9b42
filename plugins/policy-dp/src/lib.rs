//! Diffusion Policy with image observations (Chi et al. 2023), the image baseline of the SKIL
//! paper, in burn 0.22: per camera image a ResNet-18 layout with GroupNorm trained from scratch,
//! robomimic's spatial-softmax pooling and a linear projection; the T_o image features and
//! robot states as the global condition of the same 1D U-Net head, horizons and DDIM sampling
//! as SKIL's; random-crop augmentation; DDPM training with AdamW, cosine schedule and EMA.
//!
//! - [`DpPolicyConfig`]: sizes and horizons, with the `paper` and `cpu` presets.
//! - [`DpModel`]: the network (blocks in `skil-nn`: [`skil_nn::ResNetEncoder`],
//!   [`skil_nn::SpatialSoftmax`], [`skil_nn::ConditionalUnet1D`]).
//! - [`train()`]: training with validation, EMA, checkpoints and resume, by SKIL's rules.
//! - [`DpPolicy`]: inference as a `skil_core::plugin::Policy`; [`register`] adds it as `dp`.
//! - [`DpTrainable`]: the policy for `skil train`, `eval`, `bench`; [`register_trainable`].
//!
//! The policy reads the camera image of every frame of its observation window
//! (`ObsFrame::camera`), which the runtime passes; hosts that give no camera frames (the C ABI)
//! cannot run it.

#![warn(missing_docs)]

mod checkpoint;
mod config;
mod data;
mod error;
mod image;
mod model;
mod policy;
mod train;
mod trainable;

pub use checkpoint::{
    CHECKPOINT_FORMAT, CHECKPOINT_VERSION, DpCheckpoint, DpCheckpointMeta, DpNormalizer,
};
pub use config::{DpPolicyConfig, EVAL_OVERRIDES, PARAM_KEYS};
pub use error::DpError;
pub use image::{ResizedImage, resize};
pub use model::{DpBatch, DpModel};
pub use policy::{DpPolicy, PLUGIN_NAME, register};
pub use train::{
    BEST_CHECKPOINT, DpEpisode, DpTrainOptions, DpTrainReport, LAST_CHECKPOINT, LOSS_CURVE, train,
};
pub use trainable::{DpTrainable, register_trainable, spec_config};
