//! The runtime's perception stage: backbone → matcher (or ground-truth tracks) → descriptors.

use super::{
    DepthConfig, DepthEvents, Described, Describer, KeypointError, Matcher, Matches, Reference,
    locate,
};
use skil_core::plugin::{BackboneId, FeatureExtractor, PluginResult};
use skil_core::types::{CameraFrame, DescriptorFrame, ShapeError};
use skil_runtime::Perception;

/// Everything perception computed for one frame (for overlays and logs; the policy only needs
/// [`Described::descriptors`]).
#[derive(Debug, Clone, PartialEq)]
pub struct KeypointFrame {
    /// Matched pixels and similarity vectors.
    pub matches: Matches,
    /// Descriptors, positions and depth-hole events.
    pub described: Described,
}

/// A [`Perception`] stage that extracts features with a backbone plugin, matches the task's
/// reference keypoints and computes their descriptors.
///
/// Depth-hole events accumulate until [`KeypointPerception::take_events`]; the runtime adds them
/// to its [`Metrics`](skil_runtime::Metrics) with [`DepthEvents::record`].
pub struct KeypointPerception {
    extractor: Box<dyn FeatureExtractor>,
    backbone: BackboneId,
    reference: Reference,
    matcher: Matcher,
    describer: Describer,
    events: DepthEvents,
    last: Option<KeypointFrame>,
    /// (backbone, matching + descriptors) seconds of each frame since the last
    /// `record_metrics`.
    timings: Vec<(f64, f64)>,
}

impl std::fmt::Debug for KeypointPerception {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KeypointPerception")
            .field("backbone", &self.backbone)
            .field("keypoints", &self.reference.count())
            .field("events", &self.events)
            .finish_non_exhaustive()
    }
}

impl KeypointPerception {
    /// Chains `extractor` with `reference`. Fails when the reference was made with another
    /// backbone or weights, or for another feature dimension.
    pub fn new(
        extractor: Box<dyn FeatureExtractor>,
        reference: Reference,
        depth: DepthConfig,
    ) -> Result<Self, KeypointError> {
        let backbone = extractor.backbone_id();
        reference.check_backbone(&backbone)?;
        if extractor.feature_dim() != reference.dim() {
            return Err(ShapeError::new(
                "backbone feature dimension D",
                format!("{} (the reference's)", reference.dim()),
                extractor.feature_dim(),
            )
            .into());
        }
        Ok(Self {
            extractor,
            backbone,
            reference,
            matcher: Matcher::new(),
            describer: Describer::new(depth),
            events: DepthEvents::default(),
            last: None,
            timings: Vec::new(),
        })
    }

    /// The reference keypoints.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Extracts, matches and describes one frame.
    pub fn process(&mut self, frame: &CameraFrame) -> PluginResult<&KeypointFrame> {
        frame.check()?;
        let t0 = std::time::Instant::now();
        let features = self.extractor.extract(&frame.rgb)?;
        let backbone_s = t0.elapsed().as_secs_f64();
        let size = (frame.rgb.width(), frame.rgb.height());
        if features.image_size() != size {
            return Err(ShapeError::new(
                format!(
                    "feature map image size from backbone `{}`",
                    self.backbone.model
                ),
                format!("{}×{} (the camera frame's)", size.0, size.1),
                format!("{}×{}", features.image_size().0, features.image_size().1),
            )
            .into());
        }
        let t1 = std::time::Instant::now();
        let located = locate(
            &mut self.matcher,
            &mut self.describer,
            frame,
            &features,
            &self.backbone,
            &self.reference,
        )?;
        self.timings.push((backbone_s, t1.elapsed().as_secs_f64()));
        self.events.add(&located.described.events);
        Ok(self.last.insert(located))
    }

    /// The result of the last successful [`KeypointPerception::process`].
    pub fn last(&self) -> Option<&KeypointFrame> {
        self.last.as_ref()
    }

    /// Depth-hole events since the last [`KeypointPerception::take_events`].
    pub fn events(&self) -> DepthEvents {
        self.events
    }

    /// Returns the accumulated depth-hole events and resets them.
    pub fn take_events(&mut self) -> DepthEvents {
        std::mem::take(&mut self.events)
    }

    /// Forgets previous keypoint positions (episode start).
    pub fn reset(&mut self) {
        self.describer.reset();
        self.last = None;
    }
}

impl Perception for KeypointPerception {
    fn perceive(&mut self, frame: &CameraFrame) -> PluginResult<DescriptorFrame> {
        Ok(self.process(frame)?.described.descriptors.clone())
    }
    fn reset(&mut self) {
        KeypointPerception::reset(self);
    }
    fn keypoint_pixels(&self) -> Option<Vec<skil_core::types::Pixel>> {
        self.last.as_ref().map(|l| l.matches.pixels().to_vec())
    }
    fn record_metrics(&mut self, metrics: &mut skil_runtime::Metrics) {
        self.take_events().record(metrics);
        for (backbone, matching) in self.timings.drain(..) {
            metrics.record_stage("backbone", backbone);
            metrics.record_stage("matching", matching);
        }
    }
}
