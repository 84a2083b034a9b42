//! The safe traits a plugin implements ([`FeatureExtractor`], [`KeypointProposer`],
//! [`Policy`]) and the types only they use ([`BackboneId`], [`PolicyInfo`]).

use super::error::Error;
use super::features::{FeatureBuf, FeaturesRef};
use super::images::{ImageRef, MaskRef, Pixel};
use super::obs::{ActionChunkBuf, ObsRef};
use super::params::Params;
use crate::types::{AbiParamDoc, AbiPolicyInfo};

/// Horizons and dimensions of a policy (see [`Policy::info`]).
pub type PolicyInfo = AbiPolicyInfo;

/// Identifies the features a backbone produces (model name and weights fingerprint).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct BackboneId {
    /// Model name.
    pub model: String,
    /// Fingerprint of the weights (e.g. hex sha256), or a fixed string for analytic features.
    pub weights: String,
}

/// A feature extractor, implemented safely by a plugin and exported with
/// [`export_plugin!`](crate::export_plugin). The host-side trait of the same name in skil-core
/// wraps it.
pub trait FeatureExtractor: Sized + Send + 'static {
    /// Name shown by `skil plugins`.
    const NAME: &'static str;
    /// One line on what it does.
    const DESCRIPTION: &'static str;
    /// Its parameters.
    const PARAMS: &'static [AbiParamDoc];
    /// Builds an instance from its parameters (call [`Params::finish`] to reject unknown keys).
    fn create(params: Params<'_>) -> Result<Self, Error>;
    /// Which model and weights produce the features.
    fn backbone_id(&self) -> BackboneId;
    /// Feature dimension D of the maps [`FeatureExtractor::extract`] returns.
    fn feature_dim(&self) -> usize;
    /// The patch-grid feature map of `image`.
    fn extract(&mut self, image: ImageRef<'_>) -> Result<FeatureBuf, Error>;
}

/// A keypoint proposer, implemented safely by a plugin.
pub trait KeypointProposer: Sized + Send + 'static {
    /// Name shown by `skil plugins`.
    const NAME: &'static str;
    /// One line on what it does.
    const DESCRIPTION: &'static str;
    /// Its parameters.
    const PARAMS: &'static [AbiParamDoc];
    /// Builds an instance from its parameters.
    fn create(params: Params<'_>) -> Result<Self, Error>;
    /// `count` pixels inside `mask`, chosen from the reference image's `features`; `seed` makes
    /// stochastic proposers reproducible.
    fn propose(
        &mut self,
        features: FeaturesRef<'_>,
        mask: MaskRef<'_>,
        count: usize,
        seed: u64,
    ) -> Result<Vec<Pixel>, Error>;
}

/// A policy, implemented safely by a plugin.
pub trait Policy: Sized + Send + 'static {
    /// Name shown by `skil plugins`.
    const NAME: &'static str;
    /// One line on what it does.
    const DESCRIPTION: &'static str;
    /// Its parameters.
    const PARAMS: &'static [AbiParamDoc];
    /// Builds an instance from its parameters.
    fn create(params: Params<'_>) -> Result<Self, Error>;
    /// Horizons and dimensions.
    fn info(&self) -> PolicyInfo;
    /// Clears per-episode state.
    fn reset(&mut self) -> Result<(), Error>;
    /// The actions to execute next, `action_horizon × action_dim`, oldest first.
    fn act(&mut self, obs: ObsRef<'_>) -> Result<ActionChunkBuf, Error>;
}
