//! Semantic keypoint matching and descriptors (paper, "Semantic Keypoints Description Module").
//!
//! Per frame, with the patch-grid feature map `F` of the backbone and the N reference features
//! `r_i` of the task's [`Reference`]:
//!
//! 1. `F` is bilinearly upsampled to the image size (`align_corners = false`, the convention of
//!    [`FeatureMap::grid_coords`](skil_core::types::FeatureMap::grid_coords));
//! 2. the cosine-similarity map `M[h, w, i] = cos(F↑[h, w], r_i)` is built;
//! 3. each reference's keypoint is the argmax pixel of its channel, `(h_i, w_i)`;
//! 4. its similarity vector is `s_i = M[h_i, w_i, :]` and its 3D position `p_i` is the depth at
//!    that pixel back-projected and expressed in the robot base frame;
//! 5. the descriptor is `χ_i = [s_i, p_i]` ([`DescriptorFrame`](skil_core::types::DescriptorFrame)).
//!
//! [`Matcher`] computes steps 1–4 without building the upsampled `H × W × D` tensor (which costs
//! more than the backbone itself at 224²): bilinear interpolation is linear, so the dot product of
//! an upsampled feature with `r_i` is the interpolation of the per-cell dot products, and the
//! squared norm of an interpolated feature is a quadratic form in the four neighbours' Gram
//! entries, `‖Σ w_k f_k‖² = Σ_k Σ_l w_k w_l ⟨f_k, f_l⟩`. Both are exact; the module's tests check
//! that the result equals the literal formulation in [`naive`] (same argmax pixels, similarities
//! within 1e-5) on random feature maps.
//!
//! [`Describer`] turns matches and a depth image into descriptors, filling depth holes at the
//! matched pixel from the median of a small window, else from the keypoint's previous position,
//! and counting each event ([`DepthEvents`]). [`KeypointPerception`] chains a backbone, the
//! matcher and the describer into the runtime's [`Perception`](skil_runtime::Perception) stage.
//!
//! [`Reference::save`] / [`Reference::load`] read and write `reference.safetensors` (see the
//! `file` module's layout); [`DescriptorCache`] computes the descriptors of a whole dataset once
//! and keeps them beside it, keyed by backbone, weights and reference.

mod bilinear;
pub mod cache;
mod depth;
mod error;
mod file;
mod ground_truth;
mod locate;
mod matcher;
pub mod naive;
mod perception;
mod reference;

#[cfg(test)]
mod ground_truth_tests;
#[cfg(test)]
mod store_tests;
#[cfg(test)]
mod tests;

pub use bilinear::{AxisTap, axis_taps};
pub use cache::{
    CacheError, CacheStatus, DescriptorCache, EpisodeDescriptors, check_episode_files,
};
pub use depth::{DepthConfig, DepthEvents, DepthSource, Described, Describer};
pub use error::KeypointError;
pub use file::{REFERENCE_FILE, ReferenceFileError};
pub use ground_truth::{Anchor, GroundTruthAnchors};
pub use locate::{locate, true_positions};
pub use matcher::{Matcher, Matches};
pub use perception::{KeypointFrame, KeypointPerception};
pub use reference::Reference;
