//! `ground-truth`: the simulator's point tracks, for tests and as the upper bound of a real
//! tracker.
//!
//! Each query pixel of the first frame is lifted with its depth to a base-frame point; when it
//! lies on a segment with a body (the frame's segment poses say where each is), the point is
//! fixed on that body and moves with it, otherwise (the table, the background) it stays where it
//! is. In every frame the point is projected into the camera, and it is visible when the camera
//! [sees](skil_core::types::CameraFrame::sees) it: inside the image, with nothing more than
//! [`OCCLUSION_MARGIN`] nearer at its pixel.

use nalgebra::Point3;
use skil_core::plugin::{
    ParamReader, PluginContext, PluginError, PluginResult, PointTracker, Registry, kind,
};
use skil_core::types::{CameraFrame, Pixel, TrackPoint, Tracks, Video};

use crate::PREFIX;

const NAME: &str = "ground-truth";

/// A true point counts as hidden when the depth seen at its pixel is nearer than its own depth by
/// more than this, metres (as `skil keypoints --accuracy` counts occlusion).
pub const OCCLUSION_MARGIN: f64 = 0.01;

/// The `ground-truth` tracker (simulated frames only: they need segmentation and segment poses).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GroundTruthTracker;

/// Where a query point lives: on a segment's body (by segment id) or still in the base frame.
enum Attachment {
    Body { segment: u16, local: Point3<f64> },
    Still(Point3<f64>),
}

fn missing(what: &str, t: usize) -> PluginError {
    PluginError::failed(
        NAME,
        format!(
            "frame {t} has no {what}; the ground-truth tracker needs simulated frames (a \
             simulator or a dataset it recorded)"
        ),
    )
}

impl GroundTruthTracker {
    /// The base-frame position of every query point in `frame` (frame index `t` for errors).
    fn positions(
        attachments: &[Attachment],
        frame: &CameraFrame,
        t: usize,
    ) -> PluginResult<Vec<Point3<f64>>> {
        let poses = frame
            .segment_poses
            .as_ref()
            .ok_or_else(|| missing("segment poses", t))?;
        attachments
            .iter()
            .enumerate()
            .map(|(i, a)| match a {
                Attachment::Still(p) => Ok(*p),
                Attachment::Body { segment, local } => poses
                    .get(*segment)
                    .map(|pose| pose.transform_point(local))
                    .ok_or_else(|| {
                        PluginError::failed(
                            NAME,
                            format!("point {i}: segment {segment} has no body pose in frame {t}"),
                        )
                    }),
            })
            .collect()
    }

    /// The base-frame positions of the queries through the video: the 3-D ground truth the
    /// lifted tracks of a real tracker are compared with.
    pub fn trajectories(
        &self,
        video: &[CameraFrame],
        queries: &[Pixel],
    ) -> PluginResult<Vec<Vec<Point3<f64>>>> {
        let Some(first) = video.first() else {
            return Ok(Vec::new());
        };
        let attachments = attach(first, queries)?;
        video
            .iter()
            .enumerate()
            .map(|(t, frame)| Self::positions(&attachments, frame, t))
            .collect()
    }
}

/// Fixes each query of the first frame on its segment's body, or in the base frame.
fn attach(first: &CameraFrame, queries: &[Pixel]) -> PluginResult<Vec<Attachment>> {
    let seg = first
        .segmentation
        .as_ref()
        .ok_or_else(|| missing("segmentation", 0))?;
    let poses = first
        .segment_poses
        .as_ref()
        .ok_or_else(|| missing("segment poses", 0))?;
    queries
        .iter()
        .enumerate()
        .map(|(i, &q)| {
            if !seg.contains(q) {
                return Err(PluginError::failed(
                    NAME,
                    format!("query {i} at ({}, {}) is outside the image", q.u, q.v),
                ));
            }
            let point = first.point_in_base(q).ok_or_else(|| {
                PluginError::failed(
                    NAME,
                    format!(
                        "query {i} at ({}, {}): the depth has a hole there",
                        q.u, q.v
                    ),
                )
            })?;
            let segment = seg.id(q);
            Ok(match poses.get(segment) {
                Some(pose) => Attachment::Body {
                    segment,
                    local: pose.inverse_transform_point(&point),
                },
                None => Attachment::Still(point),
            })
        })
        .collect()
}

impl GroundTruthTracker {
    /// The tracks of base-frame `trajectories` (one row of points per frame of `video`, as
    /// [`GroundTruthTracker::trajectories`] gives them): each point projected, visible where the
    /// camera sees it.
    pub fn project(
        video: &[CameraFrame],
        trajectories: &[Vec<Point3<f64>>],
    ) -> PluginResult<Tracks> {
        let mut tracks = Tracks::new(trajectories.first().map_or(0, Vec::len));
        for (frame, points) in video.iter().zip(trajectories) {
            let to_camera = frame.extrinsics.camera_to_base.inverse();
            let row = points
                .iter()
                .map(|p| {
                    let (u, v) = frame
                        .intrinsics
                        .project(&to_camera.transform_point(p))
                        .unwrap_or((f64::NAN, f64::NAN));
                    TrackPoint::new(u as f32, v as f32, frame.sees(p, OCCLUSION_MARGIN))
                })
                .collect();
            tracks
                .push_frame(row)
                .map_err(|e| PluginError::failed(NAME, e.to_string()))?;
        }
        Ok(tracks)
    }
}

impl PointTracker for GroundTruthTracker {
    fn track(&mut self, video: &Video<'_>, queries: &[Pixel]) -> PluginResult<Tracks> {
        if video.frames.is_empty() {
            return Ok(Tracks::new(queries.len()));
        }
        Self::project(video.frames, &self.trajectories(video.frames, queries)?)
    }
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::TrackerKind>(
        NAME,
        "the simulator's true tracks: points fixed on the segments' bodies, projected, with \
         occlusion by depth",
        vec![],
        |ctx: &PluginContext<'_>| {
            ParamReader::new(ctx, PREFIX).finish()?;
            Ok(Box::new(GroundTruthTracker))
        },
    )
}
