//! Reading a dataset folder back, checking every file against `meta.json`.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use super::episode::{EpisodeData, Expected};
use super::meta::{DatasetMeta, FORMAT, FORMAT_VERSION, episode_file_name};
use super::writer::hex;
use super::{DatasetError, META_FILE};
use skil_core::types::CameraFrame;

/// An opened dataset: its metadata, with episodes loaded on demand.
#[derive(Debug, Clone)]
pub struct Dataset {
    dir: PathBuf,
    meta: DatasetMeta,
}

impl Dataset {
    /// Reads and checks `meta.json` of the dataset in `dir`.
    pub fn open(dir: &Path) -> Result<Self, DatasetError> {
        let path = dir.join(META_FILE);
        let text = std::fs::read(&path).map_err(|e| DatasetError::io(&path, e))?;
        let meta: DatasetMeta = serde_json::from_slice(&text)
            .map_err(|e| DatasetError::format(&path, format!("not a dataset meta.json: {e}")))?;
        if meta.format != FORMAT {
            return Err(DatasetError::format(
                &path,
                format!("`format` is \"{}\", expected \"{FORMAT}\"", meta.format),
            ));
        }
        if meta.version != FORMAT_VERSION {
            return Err(DatasetError::format(
                &path,
                format!(
                    "format version {} is not the version {FORMAT_VERSION} this build reads",
                    meta.version
                ),
            ));
        }
        for (i, e) in meta.episodes.iter().enumerate() {
            if e.index != i || e.file != episode_file_name(i) {
                return Err(DatasetError::format(
                    &path,
                    format!(
                        "episode entry {i} says index {} and file `{}`, expected {i} and `{}`",
                        e.index,
                        e.file,
                        episode_file_name(i)
                    ),
                ));
            }
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            meta,
        })
    }

    /// The dataset folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The metadata.
    pub fn meta(&self) -> &DatasetMeta {
        &self.meta
    }

    /// Number of episodes.
    pub fn len(&self) -> usize {
        self.meta.episodes.len()
    }

    /// Whether the dataset has no episodes.
    pub fn is_empty(&self) -> bool {
        self.meta.episodes.is_empty()
    }

    /// Frame `t` of episode `index` (loaded as `data`) as the camera saw it: images, the
    /// dataset's camera model, the segment labels, and the time stamp from the spec's `control_hz`
    /// (`dt` seconds per frame).
    pub fn camera_frame(
        &self,
        index: usize,
        data: &EpisodeData,
        t: usize,
        dt: f64,
    ) -> Result<CameraFrame, DatasetError> {
        if t >= data.frames() {
            return Err(DatasetError::format(
                self.dir.join(META_FILE),
                format!("no frame {t} in episode {index} ({} frames)", data.frames()),
            ));
        }
        let (rgb, depth, segmentation) = data.images_at(t);
        let (intrinsics, extrinsics) = self.meta.camera.model();
        let labels = self
            .meta
            .episodes
            .get(index)
            .and_then(|e| e.labels.clone())
            .map(std::sync::Arc::new);
        Ok(CameraFrame {
            rgb,
            depth,
            segmentation,
            labels,
            segment_poses: data.segment_poses_at(t),
            intrinsics,
            extrinsics,
            stamp: t as f64 * dt,
        })
    }

    /// Loads episode `index`, checking its hash and the shape of every tensor.
    pub fn load_episode(&self, index: usize) -> Result<EpisodeData, DatasetError> {
        let meta_path = self.dir.join(META_FILE);
        let e = self.meta.episodes.get(index).ok_or_else(|| {
            DatasetError::format(
                &meta_path,
                format!("no episode {index} (the dataset has {})", self.len()),
            )
        })?;
        let path = self.dir.join(&e.file);
        let bytes = std::fs::read(&path).map_err(|err| DatasetError::io(&path, err))?;
        let sha = hex(&Sha256::digest(&bytes));
        if sha != e.sha256 {
            return Err(DatasetError::format(
                &path,
                format!(
                    "sha256 is {sha}, but meta.json says {}; the file changed",
                    e.sha256
                ),
            ));
        }
        let expect = Expected {
            width: self.meta.camera.width,
            height: self.meta.camera.height,
            frames: e.frames,
            state_dim: if e.has_state { self.meta.dims.state } else { 0 },
            action_dim: e.has_actions.then_some(self.meta.dims.action),
            segmentation: e.has_segmentation,
        };
        EpisodeData::from_bytes(&bytes, &path, &expect)
    }
}
