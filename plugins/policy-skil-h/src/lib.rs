//! SKIL-H (paper, "Cross-embodiment Learning"): SKIL that also learns from videos of another
//! embodiment — human demonstrations without robot state or actions — in burn 0.22.
//!
//! Two modules, trained in this order:
//!
//! 1. [`TrajectoryPredictor`], the trajectory prediction module: from SKIL's fused keypoint
//!    embedding of T_o frames, a diffusion U-Net predicts the N matched keypoints' 3-D
//!    positions over the next H_p frames. It trains on robot and human episodes alike, its
//!    labels the keypoints tracked through each video (`skil track`) and lifted with depth.
//! 2. [`TrajectoryActionModel`], the trajectory-to-action module: a transformer encoder over
//!    the predicted trajectories (one token per keypoint) and the robot state conditions
//!    SKIL's action head. It trains on the robot demonstrations only.
//!
//! - [`SkilHConfig`]: SKIL's configuration plus H_p.
//! - [`SkilHEpisode`]: a demonstration or a video with its descriptors and trajectory labels.
//! - [`train()`]: both modules with SKIL's training rules, checkpoints and exact resume.
//! - [`SkilHCheckpoint`]: the policy file; [`SkilHPolicy`]: inference as a
//!   `skil_core::plugin::Policy`, [`register`] adds it as `skil-h`.
//! - [`SkilHTrainable`]: the policy for `skil train`, `eval`, `bench`; [`register_trainable`].

#![warn(missing_docs)]

mod checkpoint;
mod config;
mod data;
mod model;
mod policy;
mod train;
mod trainable;

pub use checkpoint::{
    CHECKPOINT_FORMAT, CHECKPOINT_VERSION, STAGE_FORMAT, SkilHCheckpoint, SkilHCheckpointMeta,
    StageMeta,
};
pub use config::{DEFAULT_TRAJECTORY_HORIZON, SkilHConfig};
pub use data::{Demonstration, SkilHEpisode, SkilHNormalizer};
pub use model::{TrajectoryActionModel, TrajectoryPredictor, trajectory_tokens};
pub use policy::{PLUGIN_NAME, Prediction, SkilHPolicy, StageTimes, register};
pub use train::{
    ACTION_LAST, BEST_CHECKPOINT, OUTPUT_FILES, TRAJECTORY_BEST, TRAJECTORY_LAST, TrainOptions,
    TrainReport, train,
};
pub use trainable::{SkilHTrainable, register_trainable};
