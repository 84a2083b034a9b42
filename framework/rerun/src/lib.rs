//! Recordings of SKIL runs for the [rerun](https://rerun.io) viewer: a `.rrd` file or a live
//! viewer that `skil collect`, `eval`, `keypoints` and `train` stream into (`--rerun FILE.rrd`,
//! `--rerun-connect ADDR`).
//!
//! A [`Recording`] is one rerun recording stream. [`Recording::attach`] adds a system to a
//! [`skil_runtime::Runtime`] that logs every tick (the camera frame with the matched keypoints and
//! their trails, the 3-D keypoints and the robot's URDF links in the base frame, commanded and
//! executed actions, guard verdicts, episode starts and ends); [`Recording::train_step`] logs the
//! training curves; [`Recording::keypoint_frame`] logs one frame of a dataset with its matched
//! keypoints. Where each stream goes in the recording is listed in [`paths`].
//!
//! Only the logging SDK is linked (no viewer, no importers): open a file with `rerun FILE.rrd`
//! (`pip install rerun-sdk==0.36.*` ships the viewer).

#![warn(missing_docs)]

mod camera;
mod error;
mod layout;
pub mod paths;
mod recording;
mod robot;
mod ticks;

pub use error::RerunError;
pub use layout::Layout;
pub use recording::{FrameLog, Recording, RerunTarget};
pub use ticks::{TickLog, add_to_schedule};

#[cfg(test)]
mod tests;
