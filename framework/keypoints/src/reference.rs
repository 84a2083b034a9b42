//! The one-time reference: N keypoint pixels on a reference image and their features.

use super::{GroundTruthAnchors, KeypointError};
use skil_core::plugin::BackboneId;
use skil_core::spec::KeypointSource;
use skil_core::types::{FeatureMap, Pixel, ShapeError};

/// The task's reference keypoints (paper, "One-time Reference Features Generation"): the N
/// proposed pixels `(h_r^i, w_r^i)` of the reference image and their upsampled features
/// `F_r[h_r^i, w_r^i] ∈ R^D`, together with what produced them.
///
/// The backbone id travels with the features because features of different models (or of one
/// model with other weights) live in unrelated spaces: matching them would give confident
/// nonsense, so [`Reference::check_features`] refuses it.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    backbone: BackboneId,
    image_hash: String,
    image_size: (u32, u32),
    pixels: Vec<Pixel>,
    dim: usize,
    features: Vec<f32>,
    /// Each keypoint as a point on a segment's body, when the reference frame came from a
    /// simulator that reports segment poses.
    anchors: Option<GroundTruthAnchors>,
    /// How a frame's keypoints are found (the spec's `[keypoints] source`, not stored in the
    /// reference file).
    source: KeypointSource,
}

impl Reference {
    /// Wraps N reference features (`features` is row-major `N × dim`) taken at `pixels` of a
    /// reference image of `image_size = (width, height)` whose content hash is `image_hash`
    /// (the caller's fingerprint of the image, e.g. hex sha256 of its bytes).
    ///
    /// Fails when there are no keypoints, the lengths disagree, a pixel lies outside the image,
    /// or a feature is zero or non-finite (its cosine similarity would be undefined).
    pub fn new(
        backbone: BackboneId,
        image_hash: impl Into<String>,
        image_size: (u32, u32),
        pixels: Vec<Pixel>,
        dim: usize,
        features: Vec<f32>,
    ) -> Result<Self, KeypointError> {
        let n = pixels.len();
        if n == 0 {
            return Err(KeypointError::InvalidReference(
                "no keypoints (N must be ≥ 1)".into(),
            ));
        }
        if dim == 0 || features.len() != n * dim {
            return Err(ShapeError::new(
                "reference features",
                format!("N × D = {n} × {dim} = {} values with D ≥ 1", n * dim),
                format!("{} values", features.len()),
            )
            .into());
        }
        let (w, h) = image_size;
        for (i, p) in pixels.iter().enumerate() {
            if p.u >= w || p.v >= h {
                return Err(KeypointError::InvalidReference(format!(
                    "keypoint {i} at pixel ({}, {}) lies outside the {w}×{h} reference image",
                    p.u, p.v
                )));
            }
        }
        for (i, f) in features.chunks_exact(dim).enumerate() {
            let norm2: f64 = f.iter().map(|&x| x as f64 * x as f64).sum();
            if !norm2.is_finite() || norm2 == 0.0 {
                return Err(KeypointError::InvalidReference(format!(
                    "feature {i} has squared norm {norm2}: cosine similarity needs a finite, \
                     non-zero feature"
                )));
            }
        }
        Ok(Self {
            backbone,
            image_hash: image_hash.into(),
            image_size,
            pixels,
            dim,
            features,
            anchors: None,
            source: KeypointSource::Matched,
        })
    }

    /// The reference with its keypoints found by `source` in every frame. Ground truth needs the
    /// reference's anchors ([`Reference::with_anchors`]).
    pub fn with_source(mut self, source: KeypointSource) -> Result<Self, KeypointError> {
        if source == KeypointSource::GroundTruth && self.anchors.is_none() {
            return Err(KeypointError::GroundTruth(
                "the reference has no anchors: make it again (`skil reference`) on a frame of a \
                 simulator or a dataset it recorded, which carries segment poses"
                    .into(),
            ));
        }
        self.source = source;
        Ok(self)
    }

    /// How a frame's keypoints are found.
    pub fn source(&self) -> KeypointSource {
        self.source
    }

    /// The reference with ground-truth anchors for its keypoints (one per keypoint, in order).
    pub fn with_anchors(mut self, anchors: GroundTruthAnchors) -> Result<Self, KeypointError> {
        if anchors.count() != self.count() {
            return Err(ShapeError::new(
                "reference ground-truth anchors",
                format!("{} (one per keypoint)", self.count()),
                anchors.count(),
            )
            .into());
        }
        self.anchors = Some(anchors);
        Ok(self)
    }

    /// Each keypoint as a point on a segment's body, when the reference was made on a frame with
    /// segment poses (a simulator's).
    pub fn anchors(&self) -> Option<&GroundTruthAnchors> {
        self.anchors.as_ref()
    }

    /// Takes the reference features at `pixels` of the reference image's feature map, by the same
    /// bilinear upsampling the matcher uses (so a frame identical to the reference image matches
    /// each keypoint with similarity 1 at its own pixel).
    pub fn from_feature_map(
        features: &FeatureMap,
        pixels: Vec<Pixel>,
        backbone: BackboneId,
        image_hash: impl Into<String>,
    ) -> Result<Self, KeypointError> {
        let (w, h) = features.image_size();
        let d = features.dim();
        let mut data = vec![0.0f32; pixels.len() * d];
        for (i, (p, out)) in pixels.iter().zip(data.chunks_exact_mut(d)).enumerate() {
            if p.u >= w || p.v >= h {
                return Err(KeypointError::InvalidReference(format!(
                    "keypoint {i} at pixel ({}, {}) lies outside the {w}×{h} reference image",
                    p.u, p.v
                )));
            }
            features.sample_bilinear(p.u as f64, p.v as f64, out);
        }
        Self::new(backbone, image_hash, (w, h), pixels, d, data)
    }

    /// The backbone (model and weights) the features come from.
    pub fn backbone(&self) -> &BackboneId {
        &self.backbone
    }
    /// The caller's fingerprint of the reference image.
    pub fn image_hash(&self) -> &str {
        &self.image_hash
    }
    /// Size `(width, height)` of the reference image.
    pub fn image_size(&self) -> (u32, u32) {
        self.image_size
    }
    /// The reference keypoints' pixels on the reference image.
    pub fn pixels(&self) -> &[Pixel] {
        &self.pixels
    }
    /// Number of keypoints N.
    pub fn count(&self) -> usize {
        self.pixels.len()
    }
    /// Feature dimension D.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// Reference feature `i`, length D.
    pub fn feature(&self, i: usize) -> &[f32] {
        &self.features[i * self.dim..(i + 1) * self.dim]
    }
    /// All reference features, row-major `N × D`.
    pub fn features(&self) -> &[f32] {
        &self.features
    }

    /// Refuses features from another model or weights file than the reference's.
    pub fn check_backbone(&self, backbone: &BackboneId) -> Result<(), KeypointError> {
        if *backbone != self.backbone {
            return Err(KeypointError::BackboneMismatch {
                reference: self.backbone.clone(),
                features: backbone.clone(),
            });
        }
        Ok(())
    }

    /// Checks that `features`, produced by `backbone`, can be matched against this reference:
    /// same backbone and weights, same feature dimension.
    pub fn check_features(
        &self,
        backbone: &BackboneId,
        features: &FeatureMap,
    ) -> Result<(), KeypointError> {
        self.check_backbone(backbone)?;
        if features.dim() != self.dim {
            return Err(ShapeError::new(
                "feature map dimension D",
                format!("{} (the reference's)", self.dim),
                features.dim(),
            )
            .into());
        }
        Ok(())
    }
}
