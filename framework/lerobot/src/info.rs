//! `meta/info.json` of a LeRobot v3 dataset, and the feature keys SKIL's tensors travel under.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use skil_dataset::{CameraMeta, Dims};

use super::LerobotError;

/// The codebase version this build writes; it reads every `v3.x`.
pub const CODEBASE_VERSION: &str = "v3.0";
/// Episode-metadata and data files per chunk folder (LeRobot's default).
pub const CHUNKS_SIZE: usize = 1000;
/// Size at which a data file is closed and the next one begun, MB (LeRobot's default).
pub const DATA_FILES_SIZE_IN_MB: usize = 100;
/// LeRobot's default for video files; recorded for its readers, no videos are written.
pub const VIDEO_FILES_SIZE_IN_MB: usize = 200;
/// Path template of the data files.
pub const DATA_PATH: &str = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet";

/// `meta/info.json`.
pub const INFO_PATH: &str = "meta/info.json";
/// `meta/stats.json`.
pub const STATS_PATH: &str = "meta/stats.json";
/// `meta/tasks.parquet`.
pub const TASKS_PATH: &str = "meta/tasks.parquet";
/// Folder of the episode-metadata parquet files.
pub const EPISODES_DIR: &str = "meta/episodes";

/// The feature keys SKIL's tensors are exported under, and looked for on import.
pub mod keys {
    /// RGB frames, an image feature (PNG inside the parquet).
    pub const IMAGE: &str = "observation.image";
    /// Depth in metres, `float32 [H, W]`.
    pub const DEPTH: &str = "observation.depth";
    /// Segment ids, `uint16 [H, W]`.
    pub const SEGMENTATION: &str = "observation.segmentation";
    /// Poses of the segments' bodies, `float32 [K, 7]`.
    pub const SEGMENT_POSE: &str = "observation.segment_pose";
    /// Pinhole intrinsics `[fx, fy, cx, cy]`, pixels, `float64 [4]`.
    pub const INTRINSICS: &str = "observation.camera.intrinsics";
    /// Camera pose in the robot base frame `[x, y, z, qw, qx, qy, qz]`, `float64 [7]`.
    pub const CAMERA_POSE: &str = "observation.camera.pose";
    /// Robot state.
    pub const STATE: &str = "observation.state";
    /// Action.
    pub const ACTION: &str = "action";
    /// Seconds since the episode began, `float32`.
    pub const TIMESTAMP: &str = "timestamp";
    /// Frame within the episode, `int64`.
    pub const FRAME_INDEX: &str = "frame_index";
    /// Episode, `int64`.
    pub const EPISODE_INDEX: &str = "episode_index";
    /// Frame within the dataset, `int64`.
    pub const INDEX: &str = "index";
    /// Task, `int64` (row of `meta/tasks.parquet`).
    pub const TASK_INDEX: &str = "task_index";
}

/// One entry of `features`: element type, shape, axis names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Feature {
    /// `image`, `video`, `float32`, `int64`, `string`, …
    pub dtype: String,
    /// Per-frame shape.
    pub shape: Vec<usize>,
    /// Axis or dimension names (a list, a map of lists, or null).
    #[serde(default)]
    pub names: serde_json::Value,
    /// Encoding details of video features.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub info: Option<serde_json::Value>,
}

impl Feature {
    /// A feature with axis names.
    pub fn new(dtype: &str, shape: &[usize], names: &[&str]) -> Self {
        Self {
            dtype: dtype.to_string(),
            shape: shape.to_vec(),
            names: if names.is_empty() {
                serde_json::Value::Null
            } else {
                names.iter().map(|n| serde_json::json!(n)).collect()
            },
            info: None,
        }
    }
}

/// What a SKIL export adds to `info.json` (key `skil`) so that an import restores `meta.json`
/// exactly; LeRobot's readers ignore it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkilInfo {
    /// The SKIL dataset format version exported.
    pub version: u32,
    /// Spec hash of the SKIL dataset.
    pub spec_hash: String,
    /// Task name.
    pub task: String,
    /// Robot plugin name.
    pub robot: String,
    /// The camera, in full precision.
    pub camera: CameraMeta,
    /// State and action sizes.
    pub dims: Dims,
    /// Frame rate in full precision (LeRobot's `fps` is an integer).
    #[serde(default)]
    pub fps: Option<f64>,
    /// The task in words.
    #[serde(default)]
    pub task_text: Option<String>,
}

/// The contents of `meta/info.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Info {
    /// Format version, `v3.0`.
    pub codebase_version: String,
    /// Robot type, free text.
    #[serde(default)]
    pub robot_type: Option<String>,
    /// Number of episodes.
    pub total_episodes: usize,
    /// Number of frames.
    pub total_frames: usize,
    /// Number of distinct tasks.
    pub total_tasks: usize,
    /// Files per chunk folder.
    #[serde(default = "default_chunks_size")]
    pub chunks_size: usize,
    /// Data file size limit, MB.
    #[serde(default)]
    pub data_files_size_in_mb: Option<usize>,
    /// Video file size limit, MB.
    #[serde(default)]
    pub video_files_size_in_mb: Option<usize>,
    /// Frames per second (written as an integer when it is one, as LeRobot's readers expect).
    #[serde(serialize_with = "whole_as_integer")]
    pub fps: f64,
    /// Named episode ranges, `"train": "0:N"`.
    #[serde(default)]
    pub splits: BTreeMap<String, String>,
    /// Path template of the data files.
    pub data_path: String,
    /// Path template of the video files, null without videos.
    #[serde(default)]
    pub video_path: Option<String>,
    /// The per-frame features.
    pub features: BTreeMap<String, Feature>,
    /// SKIL's own record, present in datasets SKIL exported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skil: Option<SkilInfo>,
}

fn whole_as_integer<S: serde::Serializer>(fps: &f64, s: S) -> Result<S::Ok, S::Error> {
    if fps.fract() == 0.0 && fps.abs() < 1e15 {
        s.serialize_i64(*fps as i64)
    } else {
        s.serialize_f64(*fps)
    }
}

fn default_chunks_size() -> usize {
    CHUNKS_SIZE
}

impl Info {
    /// Reads and checks `meta/info.json` under `root`: JSON, the fields LeRobot requires, a v3
    /// codebase version, a positive fps.
    pub fn read(root: &Path) -> Result<Self, LerobotError> {
        let path = root.join(INFO_PATH);
        let text = std::fs::read(&path).map_err(|e| LerobotError::io(&path, e))?;
        let value: serde_json::Value = serde_json::from_slice(&text)
            .map_err(|e| LerobotError::schema(&path, "(file)", format!("not JSON: {e}")))?;
        let version = value.get("codebase_version").and_then(|v| v.as_str());
        match version {
            Some(v) if v.starts_with("v3.") => {}
            Some(v) => {
                return Err(LerobotError::schema(
                    &path,
                    "codebase_version",
                    format!(
                        "\"{v}\" is not a v3 dataset; convert it with LeRobot first \
                         (`python -m lerobot.scripts.convert_dataset_v21_to_v30`)"
                    ),
                ));
            }
            None => {
                return Err(LerobotError::schema(
                    &path,
                    "codebase_version",
                    "missing (a LeRobot v3 info.json has \"codebase_version\": \"v3.0\")",
                ));
            }
        }
        let info: Info = serde_path_to_error::deserialize(value).map_err(|e| {
            let field = e.path().to_string();
            LerobotError::schema(&path, field, e.into_inner().to_string())
        })?;
        if !(info.fps.is_finite() && info.fps > 0.0) {
            return Err(LerobotError::schema(
                &path,
                "fps",
                format!("{} is not a positive frame rate", info.fps),
            ));
        }
        Ok(info)
    }

    /// The data file of chunk `chunk`, file `file`, from `data_path`.
    pub fn data_file(&self, chunk: i64, file: i64) -> String {
        fill_template(&self.data_path, chunk, file)
    }
}

/// `chunk-{chunk_index:03d}/file-{file_index:03d}`-style templates, as Python's `str.format`
/// fills them for the two keys LeRobot uses.
pub fn fill_template(template: &str, chunk: i64, file: i64) -> String {
    template
        .replace("{chunk_index:03d}", &format!("{chunk:03}"))
        .replace("{file_index:03d}", &format!("{file:03}"))
        .replace("{chunk_index}", &chunk.to_string())
        .replace("{file_index}", &file.to_string())
}

/// Path of episode-metadata file `file` of chunk `chunk`.
pub fn episodes_file(chunk: i64, file: i64) -> String {
    format!("{EPISODES_DIR}/chunk-{chunk:03}/file-{file:03}.parquet")
}
