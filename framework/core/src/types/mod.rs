//! Data types that cross plugin boundaries: images, cameras, features, keypoints, robot state,
//! commands, actions and observation windows.
//!
//! Conventions used throughout:
//! - lengths in metres, angles in radians, time in seconds;
//! - images are row-major, `(u, v)` = (column, row) with the origin at the top-left pixel centre;
//! - the camera frame is OpenCV's (x right, y down, z forward);
//! - poses are `Isometry3<f64>` mapping points of the child frame into the parent frame, and the
//!   parent of every pose in a [`RobotState`] or [`CameraExtrinsics`] is the robot base frame.

mod action;
mod camera;
mod features;
mod image;
mod keypoint;
mod labels;
mod observation;
mod robot;
mod robot_description;
mod segment_poses;
mod track;

pub use action::{Action, ActionChunk};
pub use camera::{CameraExtrinsics, CameraFrame, CameraIntrinsics};
pub use features::FeatureMap;
pub use image::{DepthImage, Mask, Pixel, RgbImage, SegmentationImage};
pub use keypoint::{DescriptorFrame, KeypointDescriptor};
pub use labels::{SegmentLabel, SegmentLabels, UnknownSegment};
pub use observation::{ObsFrame, ObsWindow};
pub use robot::{Command, GripperCommand, RobotState, TcpTarget};
pub use robot_description::{
    FingerLayout, GripperLayout, ModelLayout, RobotDescription, RobotHome,
};
pub use segment_poses::{POSE_VALUES, SegmentPoses};
pub use track::{TrackPoint, Tracks, Video};

/// A shape mismatch in a data type: what was expected and what was given.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what}: expected {expected}, got {actual}")]
pub struct ShapeError {
    /// Which buffer or argument has the wrong shape.
    pub what: String,
    /// The shape that was required, e.g. `224×224×3 = 150528 bytes`.
    pub expected: String,
    /// The shape that was given.
    pub actual: String,
}

impl ShapeError {
    /// A shape error: `what` had `actual` where `expected` was required.
    pub fn new(
        what: impl Into<String>,
        expected: impl std::fmt::Display,
        actual: impl std::fmt::Display,
    ) -> Self {
        Self {
            what: what.into(),
            expected: expected.to_string(),
            actual: actual.to_string(),
        }
    }
}
