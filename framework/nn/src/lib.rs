//! SKIL's learning blocks as [burn](https://burn.dev) 0.22 modules, backend-generic (the device
//! is chosen at run time; tests and benches use the `flex` CPU backend).
//!
//! - [`KeypointEncoder`]: linear embedding of the keypoint descriptors χ_i ∈ R^{N+3}, sinusoidal
//!   positional encoding over the keypoint index, post-LN transformer encoder layers, mean over
//!   the kept tokens (the SKIL paper, "Policy Module"), with a token keep-mask for the policy's
//!   20 % keypoint-token dropout.
//! - [`ConditionalUnet1D`]: Diffusion Policy's 1D temporal U-Net with FiLM conditioning.
//! - [`DdpmSchedule`] and [`DdimSampler`]: Hugging Face diffusers' `squaredcos_cap_v2` DDPM
//!   schedule and DDIM sampling (η = 0), for `sample` and `epsilon` prediction.
//! - [`Ema`]: Diffusion Policy's EMA of module weights.
//! - [`MinMaxNormalizer`]: Diffusion Policy's "limits" normaliser, serialisable with serde.
//! - [`OptimizerConfig`] and [`CosineWarmup`]: AdamW with a cosine learning-rate schedule with
//!   linear warm-up (diffusers' `get_cosine_schedule_with_warmup`).
//! - [`ResNetEncoder`] and [`SpatialSoftmax`]: Diffusion Policy's image encoder — a ResNet-18
//!   layout with GroupNorm, trained from scratch — and its robomimic pooling;
//!   [`PointEncoder`]: 3D Diffusion Policy's point-cloud encoder.
//! - [`parallel`]: the gradient of a batch computed in parts, one thread and model copy each.
//! - [`params`]: the burn-facing half of SKIL's tensor I/O — exporting and loading a module's
//!   parameters by name in PyTorch layouts, from a name → tensor map or from any source that
//!   maps module paths to a file's names ([`params::load_params_from`]); the files themselves
//!   are read and written by skil-tensor-io.
//!
//! Every block is checked against an independent implementation: NumPy
//! (`scripts/make_fixtures.py`, fixtures under `tests/fixtures/`), or, for the image encoder,
//! direct loops in `tests/observation_encoders.rs`.

#![warn(missing_docs)]

pub mod allocator;
mod conv;
pub mod device;
mod dropout;
mod ema;
mod encoder;
mod error;
mod init_lock;
mod normalizer;
mod optim;
pub mod parallel;
pub mod params;
mod point_encoder;
mod resnet;
mod schedule;
mod spatial_softmax;
mod unet;

pub use conv::conv1d_gemm;
pub use device::{DEVICE_NAMES, DeviceError, DeviceName, device_param, open_device};
pub use dropout::{DropoutStream, dropout};
pub use ema::Ema;
pub use encoder::{
    EncoderLayer, EncoderLayerConfig, KeypointEncoder, KeypointEncoderConfig, SelfAttention,
    keep_mask_from_float, sinusoidal_positions,
};
pub use error::NnError;
pub use init_lock::init_lock;
pub use normalizer::MinMaxNormalizer;
pub use optim::{CosineWarmup, OptimizerConfig};
pub use point_encoder::{PointEncoder, PointEncoderConfig, PointLayer};
pub use resnet::{BasicBlock, CHANNELS_PER_GROUP, ResNetEncoder, ResNetEncoderConfig};
pub use schedule::{BetaSchedule, DdimSampler, DdpmSchedule, DdpmScheduleConfig, PredictionType};
pub use spatial_softmax::{SpatialSoftmax, SpatialSoftmaxConfig};
pub use unet::{
    ConditionalResidualBlock1D, ConditionalUnet1D, ConditionalUnet1DConfig, Conv1dBlock,
    DiffusionStepEncoder, DownLevel, UpLevel, mish, timestep_embedding,
};
