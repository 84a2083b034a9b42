//! Where each stream goes in a recording: the entity paths and timelines a user finds in the
//! viewer (and a script finds in the `.rrd`).
//!
//! ```text
//! world                              the robot base frame (right-handed, z up)
//! ├── robot/<link>                   each URDF link's pose per tick
//! │   └── shape_<k>                  its collision solids (boxes, spheres, cylinders, capsules)
//! ├── camera                         the camera's pose in the base frame
//! │   └── image                      pinhole model (OpenCV axes)
//! │       ├── rgb · depth · segmentation
//! │       ├── keypoints              matched keypoints (class id = keypoint index)
//! │       └── trails                 their last TRAIL_TICKS pixels
//! ├── keypoints                      the keypoints' 3-D positions (descriptors' p_i)
//! └── keypoint_trails                their 3-D paths in the episode
//! action/<i>/commanded · executed    the policy's action and the one the robot was given
//! guard/verdict                      0 accepted, 1 clamped, 2 rejected; guard/log the reasons
//! episode                            episode starts and ends (text log)
//! train/loss · train/lr · train/val_loss
//! ```
//!
//! Timelines: `step` counts every tick of the recording and `episode` its episodes (both across
//! every runtime the recording watched: `skil run` collects and evaluates in two), `tick` is the
//! tick within the episode; training uses `train_step`.

/// The base frame.
pub const WORLD: &str = "world";
/// Parent of the robot's links.
pub const ROBOT: &str = "world/robot";
/// The camera's pose.
pub const CAMERA: &str = "world/camera";
/// The pinhole image plane; the images and 2-D keypoints are its children.
pub const IMAGE: &str = "world/camera/image";
/// The colour image.
pub const RGB: &str = "world/camera/image/rgb";
/// The depth image (metres).
pub const DEPTH: &str = "world/camera/image/depth";
/// The segmentation image (ids labelled by object and part).
pub const SEGMENTATION: &str = "world/camera/image/segmentation";
/// The matched keypoints' pixels.
pub const KEYPOINTS_2D: &str = "world/camera/image/keypoints";
/// The keypoints' recent pixels.
pub const TRAILS_2D: &str = "world/camera/image/trails";
/// The keypoints' 3-D positions in the base frame.
pub const KEYPOINTS_3D: &str = "world/keypoints";
/// The keypoints' 3-D paths.
pub const TRAILS_3D: &str = "world/keypoint_trails";
/// Parent of the per-dimension action series.
pub const ACTION: &str = "action";
/// The guard's verdict of each tick.
pub const GUARD_VERDICT: &str = "guard/verdict";
/// The guard's reasons (text log).
pub const GUARD_LOG: &str = "guard/log";
/// Episode starts and ends (text log).
pub const EPISODE: &str = "episode";
/// Training loss per step.
pub const TRAIN_LOSS: &str = "train/loss";
/// Learning rate per step.
pub const TRAIN_LR: &str = "train/lr";
/// Validation loss where it was computed.
pub const TRAIN_VAL_LOSS: &str = "train/val_loss";

/// Timeline over every tick of a recording.
pub const STEP: &str = "step";
/// Timeline of the episode index.
pub const EPISODE_TIMELINE: &str = "episode";
/// Timeline of the tick within an episode.
pub const TICK: &str = "tick";
/// Timeline of training steps.
pub const TRAIN_STEP: &str = "train_step";

/// Ticks of history a 2-D trail shows.
pub const TRAIL_TICKS: usize = 20;

/// The entity of link `name` of the robot.
pub fn link(name: &str) -> String {
    format!("{ROBOT}/{}", escape(name))
}

/// The entity of action dimension `i`, `kind` being `commanded` or `executed`.
pub fn action(i: usize, kind: &str) -> String {
    format!("{ACTION}/{i}/{kind}")
}

/// A URDF name as one entity-path part: characters rerun reads as separators are replaced.
fn escape(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}
