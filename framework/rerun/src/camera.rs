//! The camera's streams: its pose and pinhole model, the RGB, depth and segmentation images, and
//! the keypoints on the image and in 3-D with their trails.

use std::collections::VecDeque;

use nalgebra::Isometry3;
use rerun::{
    AnnotationContext, ChannelDatatype, DepthImage, Image, ImageFormat, LineStrips2D, LineStrips3D,
    Pinhole, Points2D, Points3D, RecordingStream, SegmentationImage, Transform3D,
};
use skil_core::types::{CameraFrame, CameraIntrinsics, DescriptorFrame, Pixel, SegmentLabels};

use crate::paths;

/// A rigid pose as rerun's transform (parent from child).
pub(crate) fn transform(pose: &Isometry3<f64>) -> Transform3D {
    let t = pose.translation.vector.cast::<f32>();
    let q = pose.rotation.into_inner().coords.cast::<f32>();
    Transform3D::from_translation_rotation(
        [t.x, t.y, t.z],
        rerun::Quaternion::from_xyzw([q.x, q.y, q.z, q.w]),
    )
}

/// The 3-D positions `p_i` of a descriptor frame (the last three values of each token).
pub(crate) fn positions(descriptors: &DescriptorFrame) -> Vec<[f32; 3]> {
    (0..descriptors.count())
        .map(|i| {
            let t = descriptors.token(i);
            let n = t.len();
            [t[n - 3], t[n - 2], t[n - 1]]
        })
        .collect()
}

/// Logs camera frames and keypoints, keeping the trails of the current episode.
#[derive(Default)]
pub(crate) struct CameraLog {
    /// Recent pixels of each keypoint, oldest first.
    trails_2d: Vec<VecDeque<[f32; 2]>>,
    /// Every 3-D position of each keypoint this episode.
    trails_3d: Vec<Vec<[f32; 3]>>,
    /// The camera model last logged (logged again when it changes).
    intrinsics: Option<CameraIntrinsics>,
    /// Whether the segmentation labels were logged.
    labels_logged: bool,
}

impl CameraLog {
    /// Forgets the trails (a new episode).
    pub(crate) fn reset(&mut self) {
        self.trails_2d.clear();
        self.trails_3d.clear();
    }

    /// The camera's pose, model and images at the stream's current time.
    pub(crate) fn log_frame(&mut self, rec: &RecordingStream, frame: &CameraFrame) {
        let k = frame.intrinsics;
        let (w, h) = (k.width, k.height);
        log(
            rec,
            paths::CAMERA,
            &transform(&frame.extrinsics.camera_to_base),
        );
        if self.intrinsics != Some(k) {
            // OpenCV axes (x right, y down, z forward) are the pinhole's default.
            let pinhole = Pinhole::from_focal_length_and_resolution(
                [k.fx as f32, k.fy as f32],
                [w as f32, h as f32],
            )
            .with_principal_point([k.cx as f32, k.cy as f32]);
            log(rec, paths::IMAGE, &pinhole);
            self.intrinsics = Some(k);
        }
        log(
            rec,
            paths::RGB,
            &Image::from_rgb24(frame.rgb.as_slice().to_vec(), [w, h]),
        );
        // rerun reads 0 as "no measurement", as our depth images do; other holes become 0.
        let depth: Vec<f32> = frame
            .depth
            .as_slice()
            .iter()
            .map(|&d| if d.is_finite() && d > 0.0 { d } else { 0.0 })
            .collect();
        log(
            rec,
            paths::DEPTH,
            &DepthImage::from_data_type_and_bytes(
                bytemuck_f32(&depth),
                [w, h],
                ChannelDatatype::F32,
            )
            .with_meter(1.0),
        );
        if let Some(seg) = &frame.segmentation {
            if !self.labels_logged
                && let Some(labels) = &frame.labels
            {
                log_static(rec, paths::SEGMENTATION, &segment_annotations(labels));
                self.labels_logged = true;
            }
            let bytes: Vec<u8> = seg
                .as_slice()
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect();
            log(
                rec,
                paths::SEGMENTATION,
                &SegmentationImage::new(
                    bytes,
                    ImageFormat::segmentation([w, h], ChannelDatatype::U16),
                )
                .with_opacity(0.4),
            );
        }
    }

    /// The keypoints of the frame: pixels (`None` when the perception stage gives none) and
    /// 3-D positions, each with its trail.
    pub(crate) fn log_keypoints(
        &mut self,
        rec: &RecordingStream,
        pixels: Option<&[Pixel]>,
        positions: &[[f32; 3]],
    ) {
        if let Some(pixels) = pixels {
            let uv: Vec<[f32; 2]> = pixels.iter().map(|p| [p.u as f32, p.v as f32]).collect();
            self.trails_2d.resize_with(uv.len(), VecDeque::new);
            for (trail, p) in self.trails_2d.iter_mut().zip(&uv) {
                if trail.len() == paths::TRAIL_TICKS {
                    trail.pop_front();
                }
                trail.push_back(*p);
            }
            log(
                rec,
                paths::KEYPOINTS_2D,
                &Points2D::new(uv.iter().copied())
                    .with_class_ids(class_ids(uv.len()))
                    .with_radii([2.5]),
            );
            log(
                rec,
                paths::TRAILS_2D,
                &LineStrips2D::new(
                    self.trails_2d
                        .iter()
                        .map(|t| t.iter().copied().collect::<Vec<_>>()),
                )
                .with_class_ids(class_ids(uv.len())),
            );
        }
        if !positions.is_empty() {
            self.trails_3d.resize_with(positions.len(), Vec::new);
            for (trail, p) in self.trails_3d.iter_mut().zip(positions) {
                trail.push(*p);
            }
            log(
                rec,
                paths::KEYPOINTS_3D,
                &Points3D::new(positions.iter().copied())
                    .with_class_ids(class_ids(positions.len()))
                    .with_radii([0.006]),
            );
            log(
                rec,
                paths::TRAILS_3D,
                &LineStrips3D::new(self.trails_3d.iter().cloned())
                    .with_class_ids(class_ids(positions.len()))
                    .with_radii([0.0015]),
            );
        }
    }
}

/// Class ids `0..n`: keypoint i is class i, so the viewer gives it one colour in the 2-D and
/// 3-D views and in its trails.
fn class_ids(n: usize) -> impl Iterator<Item = u16> {
    (0..n).map(|i| i as u16)
}

/// `object.part` names of the segment ids.
fn segment_annotations(labels: &SegmentLabels) -> AnnotationContext {
    let named: Vec<(u16, String)> = labels
        .iter()
        .enumerate()
        .map(|(i, l)| ((i + 1) as u16, format!("{}.{}", l.object, l.part)))
        .collect();
    let named: Vec<(u16, &str)> = named.iter().map(|(i, s)| (*i, s.as_str())).collect();
    AnnotationContext::new(named)
}

/// Little-endian bytes of `values`.
fn bytemuck_f32(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Logs `what` at `path`; the SDK reports a failed log itself, so it is only traced here.
pub(crate) fn log(rec: &RecordingStream, path: &str, what: &impl rerun::AsComponents) {
    if let Err(e) = rec.log(path, what) {
        tracing::warn!(path, error = %e, "rerun log failed");
    }
}

/// [`log`] for data that holds at every time.
pub(crate) fn log_static(rec: &RecordingStream, path: &str, what: &impl rerun::AsComponents) {
    if let Err(e) = rec.log_static(path, what) {
        tracing::warn!(path, error = %e, "rerun log failed");
    }
}
