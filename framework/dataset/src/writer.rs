//! Writing a dataset folder, one episode at a time.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use super::episode::EpisodeData;
use super::meta::{
    DatasetHeader, DatasetMeta, EpisodeInfo, EpisodeMeta, FeatureMeta, episode_file_name,
};
use super::stats::{RunningStats, episode_stats};
use super::{DatasetError, META_FILE, remove_stale_temporaries, write_atomic};

pub(super) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Writes episodes into a dataset folder. `meta.json` is rewritten (atomically) after every
/// episode, so the folder is a complete dataset of the episodes written so far at every moment.
#[derive(Debug)]
pub struct DatasetWriter {
    dir: PathBuf,
    meta: DatasetMeta,
    stats: BTreeMap<String, RunningStats>,
}

impl DatasetWriter {
    /// Creates `dir` (and its parents) for a new dataset. The temporaries of killed writers are
    /// removed first; a folder that still holds files is refused unless `overwrite`; then the
    /// previous dataset's `meta.json` and episode files are removed (other files are left alone).
    pub fn create(
        dir: &Path,
        header: DatasetHeader,
        overwrite: bool,
    ) -> Result<Self, DatasetError> {
        std::fs::create_dir_all(dir).map_err(|e| DatasetError::io(dir, e))?;
        remove_stale_temporaries(dir)?;
        let entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| DatasetError::io(dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        if !entries.is_empty() {
            if !overwrite {
                return Err(DatasetError::NotEmpty {
                    path: dir.to_path_buf(),
                    entries: entries.len(),
                });
            }
            for p in entries.iter().filter(|p| is_dataset_file(p)) {
                std::fs::remove_file(p).map_err(|e| DatasetError::io(p, e))?;
            }
        }
        let writer = Self {
            dir: dir.to_path_buf(),
            meta: DatasetMeta::new(header),
            stats: BTreeMap::new(),
        };
        writer.write_meta()?;
        Ok(writer)
    }

    /// Opens the dataset in `dir` to add episodes after its last (human videos after a robot's
    /// demonstrations, say). A dataset whose task, spec, robot, camera or sizes differ from
    /// `header` is refused, naming what differs; the temporaries of killed writers are removed.
    pub fn append(dir: &Path, header: DatasetHeader) -> Result<Self, DatasetError> {
        remove_stale_temporaries(dir)?;
        let meta = crate::Dataset::open(dir)?.meta().clone();
        let wanted = DatasetMeta::new(header);
        let differs = [
            ("task", meta.task != wanted.task, &meta.task, &wanted.task),
            (
                "spec hash",
                meta.spec_hash != wanted.spec_hash,
                &meta.spec_hash,
                &wanted.spec_hash,
            ),
            (
                "robot",
                meta.robot != wanted.robot,
                &meta.robot,
                &wanted.robot,
            ),
        ];
        if let Some((what, _, have, want)) = differs.iter().find(|d| d.1) {
            return Err(DatasetError::format(
                dir.join(META_FILE),
                format!(
                    "cannot append: the dataset's {what} is `{have}`, these episodes' is `{want}` \
                     (collect them into their own folder)"
                ),
            ));
        }
        if meta.camera != wanted.camera || meta.dims != wanted.dims {
            return Err(DatasetError::format(
                dir.join(META_FILE),
                format!(
                    "cannot append: the dataset's camera or state/action sizes ({:?}) differ from \
                     these episodes' ({:?})",
                    meta.dims, wanted.dims
                ),
            ));
        }
        let stats = meta
            .stats
            .iter()
            .map(|(k, s)| (k.clone(), RunningStats::resume(s)))
            .collect();
        Ok(Self {
            dir: dir.to_path_buf(),
            meta,
            stats,
        })
    }

    /// The dataset folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The metadata written so far.
    pub fn meta(&self) -> &DatasetMeta {
        &self.meta
    }

    /// Appends an episode: its file first, then the updated `meta.json`. Returns its entry.
    pub fn write_episode(
        &mut self,
        episode: &EpisodeData,
        info: EpisodeInfo,
    ) -> Result<&EpisodeMeta, DatasetError> {
        let index = self.meta.episodes.len();
        let file = episode_file_name(index);
        let path = self.dir.join(&file);
        self.check(episode, &path)?;
        let bytes = episode.to_bytes(&path)?;
        let sha256 = hex(&Sha256::digest(&bytes));
        write_atomic(&path, &bytes)?;
        self.note_features_and_stats(episode);
        self.meta.episodes.push(EpisodeMeta {
            embodiment: info.embodiment,
            file,
            frames: episode.frames(),
            has_actions: episode.action_dim().is_some(),
            has_segmentation: episode.has_segmentation(),
            has_state: episode.state_dim() > 0,
            index,
            labels: info.labels,
            seed: info.seed,
            sha256,
            situation: info.situation,
            split: info.split,
            success: info.success,
        });
        self.write_meta()?;
        Ok(&self.meta.episodes[index])
    }

    /// Ends writing and returns the final metadata.
    pub fn finish(self) -> DatasetMeta {
        self.meta
    }

    /// Adds the features only some episodes have (`seg`, `segment_pose`) when the first such
    /// episode comes, and merges the episode's statistics into the dataset's.
    fn note_features_and_stats(&mut self, ep: &EpisodeData) {
        let (h, w) = (ep.height() as usize, ep.width() as usize);
        if ep.has_segmentation() {
            self.meta
                .features
                .entry("seg".into())
                .or_insert_with(|| FeatureMeta::new("uint16", &[h, w], &["height", "width"]));
        }
        if let Some(k) = ep.segment_count() {
            // The most segments of any episode: embodiments differ in their links (a robot's
            // and a human hand's), and a fixed-shape format pads the others.
            let feature = self
                .meta
                .features
                .entry("segment_pose".into())
                .or_insert_with(|| {
                    FeatureMeta::new(
                        "float32",
                        &[k, skil_core::types::POSE_VALUES],
                        &["segment", "pose"],
                    )
                });
            if feature.shape.first().is_some_and(|&have| have < k) {
                feature.shape[0] = k;
            }
        }
        for (name, s) in episode_stats(ep) {
            self.stats
                .entry(name)
                .and_modify(|all| all.merge(&s))
                .or_insert(s);
        }
        self.meta.stats = self
            .stats
            .iter()
            .filter_map(|(k, s)| Some((k.clone(), s.finish()?)))
            .collect();
    }

    fn check(&self, ep: &EpisodeData, path: &Path) -> Result<(), DatasetError> {
        let cam = &self.meta.camera;
        if (ep.width(), ep.height()) != (cam.width, cam.height) {
            return Err(DatasetError::shape(
                format!("{} images", path.display()),
                format!("{}×{} (the dataset's camera)", cam.width, cam.height),
                format!("{}×{}", ep.width(), ep.height()),
            ));
        }
        // A video of another embodiment (no state, no actions) fits any robot's dataset.
        let video = ep.state_dim() == 0 && ep.action_dim().is_none();
        if ep.state_dim() != self.meta.dims.state && !video {
            return Err(DatasetError::shape(
                format!("{} state", path.display()),
                format!("{} values (the dataset's state size)", self.meta.dims.state),
                format!("{} values", ep.state_dim()),
            ));
        }
        if let Some(a) = ep.action_dim()
            && a != self.meta.dims.action
        {
            return Err(DatasetError::shape(
                format!("{} action", path.display()),
                format!(
                    "{} values (the dataset's action size)",
                    self.meta.dims.action
                ),
                format!("{a} values"),
            ));
        }
        Ok(())
    }

    fn write_meta(&self) -> Result<(), DatasetError> {
        let path = self.dir.join(META_FILE);
        let mut json = serde_json::to_vec_pretty(&self.meta)
            .map_err(|e| DatasetError::format(&path, e.to_string()))?;
        json.push(b'\n');
        write_atomic(&path, &json)
    }
}

/// Whether `p` is a file a previous dataset in this folder wrote.
fn is_dataset_file(p: &Path) -> bool {
    let Some(name) = p.file_name().and_then(|n| n.to_str()) else {
        return false;
    };
    p.is_file()
        && (name == META_FILE || (name.starts_with("episode_") && name.ends_with(".safetensors")))
}
