//! Ground-truth keypoint tracks: each reference keypoint as a point fixed on the segment it was
//! proposed on, moved with that segment's body.
//!
//! On the reference frame, keypoint `i`'s pixel is back-projected with the frame's depth to a
//! base-frame point `p_i`, the segmentation says which segment (object and part) it lies on, and
//! the frame's [`SegmentPoses`](skil_core::types::SegmentPoses) give that segment's body pose
//! `T_s`; the anchor is the point in the body's frame, `a_i = T_s⁻¹ p_i`. On any later frame that
//! carries segment poses (a simulator's, or a recorded simulated episode's) the true position is
//! `T_s(t) a_i` and its true pixel the projection of that point — whether or not the point is
//! visible. Training and evaluating on these tracks instead of matched ones separates what
//! perception gets wrong from what the policy gets wrong; comparing the two measures the
//! matcher's error per frame.

use nalgebra::Point3;

use super::KeypointError;
use skil_core::types::{CameraFrame, Pixel, SegmentLabel, SegmentLabels, SegmentPoses};

/// A reference keypoint as a point on a segment's body.
#[derive(Debug, Clone, PartialEq)]
pub struct Anchor {
    /// The segment (object and part) the keypoint lies on.
    pub segment: SegmentLabel,
    /// The point in that segment's body frame, metres.
    pub local: Point3<f64>,
}

/// The anchors of every reference keypoint, in the reference's order.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruthAnchors {
    anchors: Vec<Anchor>,
}

fn missing(what: &str) -> KeypointError {
    KeypointError::GroundTruth(format!(
        "the frame has no {what}; ground-truth keypoints need a simulator (or a dataset it \
         recorded) that reports segment labels and poses"
    ))
}

/// The frame's segment labels and poses, both of which ground truth needs.
fn labels_and_poses(frame: &CameraFrame) -> Result<(&SegmentLabels, &SegmentPoses), KeypointError> {
    let labels = frame
        .labels
        .as_deref()
        .ok_or_else(|| missing("segment labels"))?;
    let poses = frame
        .segment_poses
        .as_ref()
        .ok_or_else(|| missing("segment poses"))?;
    Ok((labels, poses))
}

impl GroundTruthAnchors {
    /// Wraps anchors (one per reference keypoint).
    pub fn new(anchors: Vec<Anchor>) -> Self {
        Self { anchors }
    }

    /// The anchors of the keypoints at `pixels` of the reference `frame`. Fails, naming the
    /// keypoint and its pixel, when the frame lacks segmentation, labels, segment poses or depth
    /// there, or when the pixel lies on the background or on a segment without a body.
    pub fn from_reference_frame(
        pixels: &[Pixel],
        frame: &CameraFrame,
    ) -> Result<Self, KeypointError> {
        let seg = frame
            .segmentation
            .as_ref()
            .ok_or_else(|| missing("segmentation"))?;
        let (labels, poses) = labels_and_poses(frame)?;
        let anchors = pixels
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                let at = |why: String| {
                    KeypointError::GroundTruth(format!(
                        "reference keypoint {i} at pixel ({}, {}): {why}",
                        p.u, p.v
                    ))
                };
                if !seg.contains(p) {
                    return Err(at("outside the segmentation image".into()));
                }
                let id = seg.id(p);
                let label = labels
                    .get(id)
                    .ok_or_else(|| at(format!("lies on the background (segment id {id})")))?;
                let pose = poses.get(id).ok_or_else(|| {
                    at(format!(
                        "segment `{}.{}` has no body pose",
                        label.object, label.part
                    ))
                })?;
                let point = frame
                    .point_in_base(p)
                    .ok_or_else(|| at("the depth image has a hole there".into()))?;
                Ok(Anchor {
                    segment: label.clone(),
                    local: pose.inverse_transform_point(&point),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { anchors })
    }

    /// The anchors, in the reference's keypoint order.
    pub fn anchors(&self) -> &[Anchor] {
        &self.anchors
    }

    /// Number of keypoints.
    pub fn count(&self) -> usize {
        self.anchors.len()
    }

    /// The true base-frame position of every keypoint in `frame`. Segments are found by name,
    /// so the ids may differ from the reference frame's (another episode, other distractors).
    pub fn positions(&self, frame: &CameraFrame) -> Result<Vec<Point3<f64>>, KeypointError> {
        let (labels, poses) = labels_and_poses(frame)?;
        self.anchors
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let name = format!("{}.{}", a.segment.object, a.segment.part);
                let id = labels
                    .iter()
                    .position(|l| *l == a.segment)
                    .and_then(|k| u16::try_from(k + 1).ok())
                    .ok_or_else(|| {
                        KeypointError::GroundTruth(format!(
                            "keypoint {i}: segment `{name}` is not in this frame's scene"
                        ))
                    })?;
                let pose = poses.get(id).ok_or_else(|| {
                    KeypointError::GroundTruth(format!(
                        "keypoint {i}: segment `{name}` has no body pose in this frame"
                    ))
                })?;
                Ok(pose.transform_point(&a.local))
            })
            .collect()
    }

    /// The pixel each base-frame point projects to, clamped into the image (a point behind the
    /// camera goes to the nearest border pixel of its direction's projection, or the centre).
    pub fn project(frame: &CameraFrame, points: &[Point3<f64>]) -> Vec<Pixel> {
        let k = &frame.intrinsics;
        let to_camera = frame.extrinsics.camera_to_base.inverse();
        let (w, h) = (k.width, k.height);
        points
            .iter()
            .map(|p| {
                let (u, v) = k
                    .project(&to_camera.transform_point(p))
                    .unwrap_or((f64::from(w) / 2.0, f64::from(h) / 2.0));
                let clamp = |x: f64, n: u32| x.round().clamp(0.0, f64::from(n - 1)) as u32;
                Pixel::new(clamp(u, w), clamp(v, h))
            })
            .collect()
    }
}
