//! The dataset format of demonstrations and human videos, written by `skil collect` and read by
//! `skil describe`, `train` and `keypoints`.
//!
//! A dataset is a folder:
//!
//! ```text
//! meta.json                     spec hash, robot, camera, dims, fps, task text, features,
//!                               per-feature statistics, the episode list
//! episode_00000.safetensors     rgb u8 [T,H,W,3], depth f32 [T,H,W], seg u16 [T,H,W],
//! episode_00001.safetensors     state f32 [T,S], action f32 [T,A]
//! ```
//!
//! An episode may carry no actions and another embodiment (a human video for SKIL-H), and may
//! have no segmentation (real cameras); `meta.json` says so per episode. Every file is written to
//! a temporary name in the same folder and renamed, so a killed run never leaves half a file (the
//! next writer removes the temporaries of dead writers; see [`atomic`]), and `meta.json` is
//! rewritten after each episode, so it always lists exactly the complete episodes.
//!
//! Files are byte-identical for identical input: `meta.json` has its keys in sorted order and no
//! timestamps, and the episode files hold their tensors in safetensors' canonical order.
//!
//! ```
//! use skil_dataset::{CameraMeta, Dataset, DatasetHeader, DatasetWriter, EpisodeData, EpisodeInfo};
//! use skil_core::types::{CameraExtrinsics, CameraIntrinsics};
//! # let dir = tempfile::tempdir().unwrap();
//! let k = CameraIntrinsics::from_fov_y(4, 3, 60.0);
//! let header = DatasetHeader::new("0123abcd", "demo", "franka", CameraMeta::new(&k, &CameraExtrinsics {
//!     camera_to_base: nalgebra::Isometry3::identity(),
//! }), 8, 7);
//! let mut writer = DatasetWriter::create(dir.path(), header, false)?;
//! let mut ep = EpisodeData::new(4, 3, 8, Some(7), true);
//! ep.push_raw(&[0; 36], &[1.0; 12], Some(&[0; 12]), &[0.0; 8], Some(&[0.0; 7]))?;
//! writer.write_episode(&ep, EpisodeInfo::demo("franka"))?;
//! let data = Dataset::open(dir.path())?;
//! assert_eq!(data.load_episode(0)?, ep);
//! # Ok::<(), skil_dataset::DatasetError>(())
//! ```

pub mod atomic;
mod episode;
mod error;
mod meta;
mod reader;
mod spec_hash;
mod stats;
mod writer;

#[cfg(test)]
mod tests;

pub use atomic::{is_temporary, remove_stale_temporaries, unheld_pid, write_atomic};
pub use episode::EpisodeData;
pub use error::DatasetError;
pub use meta::{
    CameraMeta, DatasetHeader, DatasetMeta, Dims, EpisodeInfo, EpisodeMeta, FORMAT, FORMAT_VERSION,
    FeatureMeta, episode_file_name,
};
pub use reader::Dataset;
pub use spec_hash::{NOT_IN_CHECKPOINT, NOT_IN_DATASET, content_hash, dataset_hash, spec_hash};
pub use stats::{FeatureStats, RunningStats, episode_stats};
pub use writer::DatasetWriter;

/// Name of the metadata file in a dataset folder.
pub const META_FILE: &str = "meta.json";
