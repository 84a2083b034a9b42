//! Reading a dataset's trajectory labels (`DIR/tracks/<tracker>.safetensors`, written by
//! [`crate::track()`]) for a trainer, with the checks that keep them honest: the file is refused
//! when it was made with another reference (other keypoints, so other tracks) or when an
//! episode it covers changed since, each error saying which and how to remake it.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use nalgebra::Point3;
use skil_dataset::Dataset;
use skil_tensor_io::{Dtype, TensorFile};

use crate::track::tracks_path;

/// The tracks of one episode: N points over T frames.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeTracks {
    /// Frames T.
    pub frames: usize,
    /// Points N (the reference's keypoints).
    pub points: usize,
    /// Pixel positions `[T, N, 2]`, row-major.
    pub uv: Vec<f32>,
    /// Whether the tracker sees each point, `[T, N]`.
    pub visible: Vec<bool>,
    /// Base-frame positions in metres `[T, N, 3]` (NaN before a point ever had depth).
    pub positions: Vec<f32>,
}

impl EpisodeTracks {
    /// The 3-D position of point `n` at frame `t`.
    pub fn position(&self, t: usize, n: usize) -> Point3<f32> {
        let i = (t * self.points + n) * 3;
        Point3::new(
            self.positions[i],
            self.positions[i + 1],
            self.positions[i + 2],
        )
    }
}

/// A dataset's trajectory labels from one tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackLabels {
    /// The tracker that made them.
    pub tracker: String,
    /// The file.
    pub file: PathBuf,
    /// The tracks of the dataset's first episodes, in order.
    pub episodes: Vec<EpisodeTracks>,
}

/// Reads `data`'s tracks by `tracker`, checking them against the reference of fingerprint
/// `reference` and against the dataset's episode files; `episodes` of them are needed (the
/// first ones).
pub fn read_tracks(
    data: &Dataset,
    dataset_dir: &Path,
    tracker: &str,
    reference: &str,
    episodes: usize,
) -> anyhow::Result<TrackLabels> {
    let file = tracks_path(dataset_dir, tracker);
    let remake = format!(
        "make them with `skil track SPEC --dataset {} --tracker {tracker}`",
        dataset_dir.display()
    );
    let bytes = std::fs::read(&file)
        .with_context(|| format!("no trajectory labels at {}; {remake}", file.display()))?;
    let parsed = TensorFile::parse(&bytes).with_context(|| format!("{}", file.display()))?;
    let meta: serde_json::Value = parsed
        .metadata("skil")
        .context("no `skil` metadata")
        .and_then(|m| Ok(serde_json::from_str(m)?))
        .with_context(|| format!("{}: not a skil track file", file.display()))?;
    if meta["format"] != "skil-tracks" || meta["version"] != 1 {
        bail!(
            "{}: format {} version {}, expected skil-tracks version 1",
            file.display(),
            meta["format"],
            meta["version"]
        );
    }
    if meta["reference"] != reference {
        bail!(
            "{} were tracked from another reference's keypoints (reference {}, the current one \
             is {reference}); {remake}",
            file.display(),
            meta["reference"]
        );
    }
    let hashes: Vec<&str> = meta["episodes"]
        .as_array()
        .map(|a| a.iter().filter_map(|h| h.as_str()).collect())
        .unwrap_or_default();
    if hashes.len() < episodes {
        bail!(
            "{} covers {} episodes, {episodes} are needed; {remake}",
            file.display(),
            hashes.len()
        );
    }
    let mut out = Vec::with_capacity(episodes);
    for (index, hash) in hashes.iter().enumerate().take(episodes) {
        let Some(e) = data.meta().episodes.get(index) else {
            bail!(
                "{} covers episode {index}, which the dataset does not have; {remake}",
                file.display()
            );
        };
        if e.sha256 != *hash {
            bail!(
                "episode {index} ({}) changed since it was tracked; {remake}",
                e.file
            );
        }
        let name = format!("episode_{index:05}");
        let bad = |e| anyhow::anyhow!("{}: {e}", file.display());
        let uv_view = parsed
            .expect_rank(&format!("{name}.uv"), Dtype::F32, 3)
            .map_err(bad)?;
        let (t, n) = (uv_view.shape()[0], uv_view.shape()[1]);
        if t != e.frames {
            bail!(
                "{}: episode {index} has {t} tracked frames, the dataset {}; {remake}",
                file.display(),
                e.frames
            );
        }
        let uv = parsed
            .values::<f32>(&format!("{name}.uv"), &[t, n, 2])
            .map_err(bad)?;
        let visible = parsed
            .values::<u8>(&format!("{name}.visible"), &[t, n])
            .map_err(bad)?
            .into_iter()
            .map(|v| v != 0)
            .collect();
        let positions = parsed
            .values::<f32>(&format!("{name}.points"), &[t, n, 3])
            .map_err(bad)?;
        out.push(EpisodeTracks {
            frames: t,
            points: n,
            uv,
            visible,
            positions,
        });
    }
    Ok(TrackLabels {
        tracker: meta["tracker"].as_str().unwrap_or(tracker).to_string(),
        file,
        episodes: out,
    })
}
