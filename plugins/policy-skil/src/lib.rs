//! The SKIL policy (Semantic Keypoint Imitation Learning, "Policy Module") in burn 0.22:
//! per-frame keypoint transformer encoder → fusion MLP with the robot state → FiLM condition of
//! Diffusion Policy's 1D U-Net, sample prediction, DDPM training and DDIM sampling with the
//! 20-sample token-dropout ensemble and its element-wise median.
//!
//! - [`SkilPolicyConfig`]: sizes and horizons, with the `paper` and `cpu` presets.
//! - [`SkilModel`]: the network.
//! - [`train()`]: training with validation, EMA, atomic checkpoints and exact resume;
//!   [`TrainEpisode`] is the input (descriptors `[T, N, N+3]`, states `[T, S]`, actions `[T, A]`
//!   per episode; [`TrainEpisode::from_cache`] adapts the descriptor cache).
//! - [`Checkpoint`]: the checkpoint file (safetensors + JSON metadata).
//! - [`SkilPolicy`]: inference as a `skil_core::plugin::Policy`; [`register`] adds it to a
//!   plugin registry as `skil`.
//! - [`SkilTrainable`]: SKIL as a `skil_trainable::TrainablePolicy` (`skil train`, `eval`,
//!   `bench`, `run`); [`register_trainable`] adds it to the pipeline's trainable policies.

#![warn(missing_docs)]

mod checkpoint;
mod config;
mod data;
mod error;
mod frame;
mod metrics;
mod model;
mod plot;
mod policy;
mod train;
mod train_state;
mod trainable;

pub use checkpoint::{CHECKPOINT_FORMAT, CHECKPOINT_VERSION, Checkpoint, CheckpointMeta};
pub use config::{DIMENSIONS, EVAL_OVERRIDES, SkilPolicyConfig};
pub use data::{PolicyNormalizer, TrainEpisode, gaussian, keep_masks};
pub use error::PolicyError;
pub use metrics::{METRICS, MetricsLog, read_metrics};
pub use model::SkilModel;
pub use plot::{render_loss_curve, write_loss_curve};
pub use policy::{
    PLUGIN_NAME, SkilPolicy, WIDTH_KEYS, median_over_samples, observation_arrays, register,
};
pub use train::{
    BEST_CHECKPOINT, LAST_CHECKPOINT, LOSS_CURVE, Progress, TrainOptions, TrainReport,
    first_difference, mix, split, train,
};
pub use train_state::{LossRecord, TrainSettings, TrainState};
pub use trainable::{SkilTrainable, register_trainable, spec_config};
