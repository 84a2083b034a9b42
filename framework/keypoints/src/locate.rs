//! One frame's keypoints by the reference's source: matched by features, or the ground-truth
//! tracks. The runtime's perception stage and the descriptor cache both locate through here, so
//! training and evaluation see keypoints found the same way.

use nalgebra::Point3;

use super::{
    Describer, GroundTruthAnchors, KeypointError, KeypointFrame, Matcher, Matches, Reference,
};
use skil_core::plugin::BackboneId;
use skil_core::spec::KeypointSource;
use skil_core::types::{CameraFrame, FeatureMap, Pixel};

/// Finds and describes the keypoints of `frame`, whose feature map from `backbone` is `features`.
pub fn locate(
    matcher: &mut Matcher,
    describer: &mut Describer,
    frame: &CameraFrame,
    features: &FeatureMap,
    backbone: &BackboneId,
    reference: &Reference,
) -> Result<KeypointFrame, KeypointError> {
    match (reference.source(), reference.anchors()) {
        (KeypointSource::GroundTruth, Some(anchors)) => {
            reference.check_features(backbone, features)?;
            let positions = anchors.positions(frame)?;
            let pixels = GroundTruthAnchors::project(frame, &positions);
            let matches = similarity_at(features, reference, pixels)?;
            let described = describer.describe_at(frame, &matches, &positions)?;
            Ok(KeypointFrame { matches, described })
        }
        (KeypointSource::GroundTruth, None) => Err(KeypointError::GroundTruth(
            "the reference has no anchors".into(),
        )),
        (KeypointSource::Matched, _) => {
            let matches = matcher.match_features(features, backbone, reference)?;
            let described = describer.describe(frame, &matches)?;
            Ok(KeypointFrame { matches, described })
        }
    }
}

/// The true positions of the reference keypoints in `frame`, when the reference has anchors and
/// the frame has segment poses (for measuring a matcher's error against them).
pub fn true_positions(reference: &Reference, frame: &CameraFrame) -> Option<Vec<Point3<f64>>> {
    reference.anchors()?.positions(frame).ok()
}

/// Matches at given pixels: `s_i` is the cosine similarity of the bilinearly upsampled feature
/// at pixel `i` to every reference feature (what [`Matcher`] computes at its argmax pixels).
fn similarity_at(
    features: &FeatureMap,
    reference: &Reference,
    pixels: Vec<Pixel>,
) -> Result<Matches, KeypointError> {
    let (n, d) = (reference.count(), reference.dim());
    let norms: Vec<f64> = (0..n).map(|j| norm(reference.feature(j))).collect();
    let mut f = vec![0.0f32; d];
    let mut similarity = Vec::with_capacity(n * n);
    for p in &pixels {
        features.sample_bilinear(f64::from(p.u), f64::from(p.v), &mut f);
        let fnorm = norm(&f);
        for (j, rn) in norms.iter().enumerate() {
            let dot: f64 = f
                .iter()
                .zip(reference.feature(j))
                .map(|(a, b)| f64::from(*a) * f64::from(*b))
                .sum();
            let denom = fnorm * rn;
            similarity.push(if denom > 0.0 {
                (dot / denom) as f32
            } else {
                0.0
            });
        }
    }
    Ok(Matches::from_parts(
        pixels,
        similarity,
        features.image_size(),
    )?)
}

fn norm(v: &[f32]) -> f64 {
    v.iter()
        .map(|x| f64::from(*x) * f64::from(*x))
        .sum::<f64>()
        .sqrt()
}
