//! `meta.json`: what a dataset holds. Fields are declared in alphabetical order so the JSON has
//! sorted keys whatever serde_json's map features are.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use skil_core::types::{CameraExtrinsics, CameraIntrinsics, SegmentLabels};

use super::FeatureStats;

/// The `format` value of every SKIL dataset.
pub const FORMAT: &str = "skil-dataset";

/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// File name of episode `index`: `episode_NNNNN.safetensors`.
pub fn episode_file_name(index: usize) -> String {
    format!("episode_{index:05}.safetensors")
}

/// The camera the frames were taken with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraMeta {
    /// Pose of the camera frame (OpenCV axes) in the robot base frame:
    /// `[x, y, z, qw, qx, qy, qz]`, metres.
    pub camera_to_base: [f64; 7],
    /// Principal point column, pixels.
    pub cx: f64,
    /// Principal point row, pixels.
    pub cy: f64,
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Image height, pixels.
    pub height: u32,
    /// Image width, pixels.
    pub width: u32,
}

impl CameraMeta {
    /// The record of a camera model.
    pub fn new(k: &CameraIntrinsics, e: &CameraExtrinsics) -> Self {
        let t = e.camera_to_base.translation.vector;
        let q = e.camera_to_base.rotation.quaternion();
        Self {
            camera_to_base: [t.x, t.y, t.z, q.w, q.i, q.j, q.k],
            cx: k.cx,
            cy: k.cy,
            fx: k.fx,
            fy: k.fy,
            height: k.height,
            width: k.width,
        }
    }

    /// The camera model back.
    pub fn model(&self) -> (CameraIntrinsics, CameraExtrinsics) {
        let [x, y, z, w, i, j, k] = self.camera_to_base;
        let k_ = CameraIntrinsics {
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            width: self.width,
            height: self.height,
        };
        let e = CameraExtrinsics {
            camera_to_base: Isometry3::from_parts(
                Translation3::from(Vector3::new(x, y, z)),
                UnitQuaternion::from_quaternion(Quaternion::new(w, i, j, k)),
            ),
        };
        (k_, e)
    }
}

/// Vector sizes of the robot's state and action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dims {
    /// Action dimension A (of the episodes that carry actions).
    pub action: usize,
    /// State dimension S.
    pub state: usize,
}

/// Element type and per-frame shape of one tensor of the episodes, as LeRobot's `info.json`
/// records its features.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureMeta {
    /// Element type: `uint8`, `uint16` or `float32`.
    pub dtype: String,
    /// Names of the axes, or of the dimensions of a vector when they are known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub names: Option<Vec<String>>,
    /// Shape of one frame's value.
    pub shape: Vec<usize>,
}

impl FeatureMeta {
    /// A feature of `dtype` and `shape` with named axes.
    pub fn new(dtype: &str, shape: &[usize], names: &[&str]) -> Self {
        Self {
            dtype: dtype.to_string(),
            names: (!names.is_empty()).then(|| names.iter().map(|n| n.to_string()).collect()),
            shape: shape.to_vec(),
        }
    }
}

/// What the writer is told about each episode besides its data.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct EpisodeInfo {
    /// Who acted: the robot's name for demonstrations, e.g. `human` for a human video.
    pub embodiment: String,
    /// Seed of the episode's randomisation, for simulated episodes.
    pub seed: Option<u64>,
    /// `train` or `test`, for simulated episodes.
    pub split: Option<String>,
    /// The paper's situation 0–3, for simulated episodes.
    pub situation: Option<u8>,
    /// Whether the task succeeded, when known.
    pub success: Option<bool>,
    /// Names of the segmentation ids, when the episode has a labelled segmentation channel.
    pub labels: Option<SegmentLabels>,
}

impl EpisodeInfo {
    /// A demonstration by `robot` with nothing else known.
    pub fn demo(robot: &str) -> Self {
        Self {
            embodiment: robot.to_string(),
            ..Self::default()
        }
    }
}

/// One entry of the episode list.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeMeta {
    /// Who acted (see [`EpisodeInfo::embodiment`]).
    pub embodiment: String,
    /// File name in the dataset folder.
    pub file: String,
    /// Number of frames T.
    pub frames: usize,
    /// Whether the file holds an `action` tensor.
    pub has_actions: bool,
    /// Whether the file holds a `seg` tensor.
    pub has_segmentation: bool,
    /// Whether the file holds a `state` tensor: false for a video of another embodiment (a
    /// human hand), which has neither robot state nor actions. Absent in `meta.json`: true.
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub has_state: bool,
    /// Position in the episode list.
    pub index: usize,
    /// Names of the segmentation ids (object and part), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels: Option<SegmentLabels>,
    /// Seed of the episode's randomisation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Hex sha256 of the episode file, checked on load.
    pub sha256: String,
    /// The paper's situation 0–3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub situation: Option<u8>,
    /// `train` or `test`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<String>,
    /// Whether the task succeeded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success: Option<bool>,
}

impl EpisodeMeta {
    /// Whether the episode is a demonstration a policy can learn actions from: it has the robot
    /// state and the actions (a video of another embodiment has neither).
    pub fn is_demonstration(&self) -> bool {
        self.has_actions && self.has_state
    }
}

/// What every episode of a dataset shares.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetHeader {
    /// Hex sha256 of the task spec the data was collected with (see [`super::dataset_hash`]).
    pub spec_hash: String,
    /// Task name.
    pub task: String,
    /// Robot plugin name.
    pub robot: String,
    /// The camera.
    pub camera: CameraMeta,
    /// State and action sizes.
    pub dims: Dims,
    /// Frames per second (the spec's `control_hz`), when known.
    pub fps: Option<f64>,
    /// The task in words (the spec's `[task] description`), when known.
    pub task_text: Option<String>,
}

impl DatasetHeader {
    /// A header; `state_dim` and `action_dim` are S and A.
    pub fn new(
        spec_hash: &str,
        task: &str,
        robot: &str,
        camera: CameraMeta,
        state_dim: usize,
        action_dim: usize,
    ) -> Self {
        Self {
            spec_hash: spec_hash.to_string(),
            task: task.to_string(),
            robot: robot.to_string(),
            camera,
            dims: Dims {
                action: action_dim,
                state: state_dim,
            },
            fps: None,
            task_text: None,
        }
    }

    /// The header with the frame rate, in frames per second.
    pub fn with_fps(mut self, fps: f64) -> Self {
        self.fps = Some(fps);
        self
    }

    /// The header with the task in words; an empty text records none.
    pub fn with_task_text(mut self, text: &str) -> Self {
        self.task_text = (!text.trim().is_empty()).then(|| text.to_string());
        self
    }
}

/// The contents of `meta.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetMeta {
    /// The camera.
    pub camera: CameraMeta,
    /// State and action sizes.
    pub dims: Dims,
    /// The complete episodes, in order.
    pub episodes: Vec<EpisodeMeta>,
    /// Type and shape of each tensor per frame: `rgb`, `depth`, `state`, `action`, and `seg` and
    /// `segment_pose` once an episode has them (empty in datasets written before it was kept).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub features: BTreeMap<String, FeatureMeta>,
    /// Always [`FORMAT`].
    pub format: String,
    /// Frames per second, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fps: Option<f64>,
    /// Robot plugin name.
    pub robot: String,
    /// Hex sha256 of the task spec.
    pub spec_hash: String,
    /// Statistics of `rgb` (per channel), `depth`, `state` and `action` (per dimension) over the
    /// episodes that have them.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub stats: BTreeMap<String, FeatureStats>,
    /// Task name.
    pub task: String,
    /// The task in words, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task_text: Option<String>,
    /// Format version ([`FORMAT_VERSION`]).
    pub version: u32,
}

impl DatasetMeta {
    /// An empty episode list for `header`.
    pub fn new(header: DatasetHeader) -> Self {
        let (h, w) = (header.camera.height as usize, header.camera.width as usize);
        let features = BTreeMap::from([
            (
                "rgb".to_string(),
                FeatureMeta::new("uint8", &[h, w, 3], &["height", "width", "channel"]),
            ),
            (
                "depth".to_string(),
                FeatureMeta::new("float32", &[h, w], &["height", "width"]),
            ),
            (
                "state".to_string(),
                FeatureMeta::new("float32", &[header.dims.state], &[]),
            ),
            (
                "action".to_string(),
                FeatureMeta::new("float32", &[header.dims.action], &[]),
            ),
        ]);
        Self {
            camera: header.camera,
            dims: header.dims,
            episodes: Vec::new(),
            features,
            format: FORMAT.to_string(),
            fps: header.fps,
            robot: header.robot,
            spec_hash: header.spec_hash,
            stats: BTreeMap::new(),
            task: header.task,
            task_text: header.task_text,
            version: FORMAT_VERSION,
        }
    }

    /// The header the dataset was written with.
    pub fn header(&self) -> DatasetHeader {
        DatasetHeader {
            spec_hash: self.spec_hash.clone(),
            task: self.task.clone(),
            robot: self.robot.clone(),
            camera: self.camera.clone(),
            dims: self.dims,
            fps: self.fps,
            task_text: self.task_text.clone(),
        }
    }

    /// Total frames over all episodes.
    pub fn total_frames(&self) -> usize {
        self.episodes.iter().map(|e| e.frames).sum()
    }
}

fn yes() -> bool {
    true
}

fn is_true(b: &bool) -> bool {
    *b
}
