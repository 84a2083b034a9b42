//! Errors of keypoint matching and description.

use skil_core::plugin::{BackboneId, PluginError};
use skil_core::types::ShapeError;

/// What went wrong while building a reference, matching or describing keypoints.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KeypointError {
    /// An image, feature map or buffer had the wrong shape.
    #[error(transparent)]
    Shape(#[from] ShapeError),
    /// The features come from another backbone or weights file than the reference's.
    #[error(
        "the reference was made with backbone `{}` (weights {}) but the features come from `{}` \
         (weights {}); rebuild the reference with this backbone (`skil reference`)",
        reference.model, reference.weights, features.model, features.weights
    )]
    BackboneMismatch {
        /// The backbone the reference was built with.
        reference: BackboneId,
        /// The backbone that produced the features to match.
        features: BackboneId,
    },
    /// The reference is unusable (no keypoints, a zero feature, a pixel outside its image…).
    #[error("reference: {0}")]
    InvalidReference(String),
    /// No valid depth exists anywhere in the frame, so a keypoint with no previous position has no
    /// 3D point at all.
    #[error(
        "keypoint {index} at pixel ({u}, {v}): the depth image has no valid measurement \
         (all 0, NaN or beyond max_depth = {max_depth} m) and the keypoint has no previous position"
    )]
    NoDepth {
        /// Index of the keypoint.
        index: usize,
        /// Column of its matched pixel.
        u: u32,
        /// Row of its matched pixel.
        v: u32,
        /// The range limit in force, metres.
        max_depth: f32,
    },
    /// Ground-truth keypoints cannot be had from this frame or reference.
    #[error("ground-truth keypoints: {0}")]
    GroundTruth(String),
    /// A similarity channel had no finite value, which only non-finite features produce.
    #[error(
        "reference {index}: the cosine-similarity map has no finite value (NaN or infinite features?)"
    )]
    NonFinite {
        /// Index of the reference feature.
        index: usize,
    },
}

impl From<KeypointError> for PluginError {
    fn from(e: KeypointError) -> Self {
        match e {
            KeypointError::Shape(s) => PluginError::Shape(s),
            other => PluginError::failed("keypoints", other),
        }
    }
}
