//! One episode's arrays and their safetensors encoding.

use std::path::Path;

use skil_tensor_io::{Dtype, TensorFile, TensorIoError, TensorWriter};

use super::DatasetError;
use skil_core::types::{
    CameraFrame, DepthImage, POSE_VALUES, RgbImage, SegmentPoses, SegmentationImage,
};

/// The `__metadata__` of every episode file. One entry only: safetensors keeps metadata in a
/// `HashMap`, whose order (and so the file's bytes) would vary from run to run with two.
const FILE_TAG: (&str, &str) = ("format", "skil-episode-1");

/// Name of the optional tensor of segment poses, `F32 [T, K, 7]`.
const SEGMENT_POSE: &str = "segment_pose";

/// The frames of one episode as flat row-major buffers, time first.
///
/// Besides the images, states and actions, an episode recorded in a simulator keeps the pose of
/// every segment's body per frame (`segment_pose F32 [T, K, 7]`, see [`SegmentPoses`]), the
/// ground truth that keypoint tracks are measured against. Episodes without it (real cameras,
/// older datasets) read as before.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeData {
    width: u32,
    height: u32,
    state_dim: usize,
    action_dim: Option<usize>,
    has_segmentation: bool,
    frames: usize,
    rgb: Vec<u8>,
    depth: Vec<f32>,
    seg: Vec<u16>,
    state: Vec<f32>,
    action: Vec<f32>,
    /// Segments K per frame of `segment_pose`, set by the first frame that has poses.
    segment_count: Option<usize>,
    segment_pose: Vec<f32>,
}

impl EpisodeData {
    /// An empty episode of `width × height` frames with state size `state_dim`, action size
    /// `action_dim` (`None`: the episode carries no actions), and a segmentation channel when
    /// `segmentation`.
    pub fn new(
        width: u32,
        height: u32,
        state_dim: usize,
        action_dim: Option<usize>,
        segmentation: bool,
    ) -> Self {
        Self {
            width,
            height,
            state_dim,
            action_dim,
            has_segmentation: segmentation,
            frames: 0,
            rgb: Vec::new(),
            depth: Vec::new(),
            seg: Vec::new(),
            state: Vec::new(),
            action: Vec::new(),
            segment_count: None,
            segment_pose: Vec::new(),
        }
    }

    fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Appends one frame from flat buffers: `rgb` H×W×3, `depth` and `seg` H×W, `state` S and
    /// `action` A values. `seg` and `action` must be given exactly when the episode has them.
    pub fn push_raw(
        &mut self,
        rgb: &[u8],
        depth: &[f32],
        seg: Option<&[u16]>,
        state: &[f32],
        action: Option<&[f32]>,
    ) -> Result<(), DatasetError> {
        let n = self.pixels();
        let t = self.frames;
        let check = |what: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(DatasetError::shape(
                    format!("frame {t} {what}"),
                    format!("{want} values"),
                    format!("{got} values"),
                ))
            }
        };
        check("rgb", rgb.len(), 3 * n)?;
        check("depth", depth.len(), n)?;
        check("state", state.len(), self.state_dim)?;
        match (seg, self.has_segmentation) {
            (Some(s), true) => check("seg", s.len(), n)?,
            (None, false) => {}
            (s, has) => {
                return Err(DatasetError::shape(
                    format!("frame {t} seg"),
                    if has {
                        "a segmentation image"
                    } else {
                        "none (the episode has no segmentation)"
                    },
                    if s.is_some() { "one" } else { "none" },
                ));
            }
        }
        match (action, self.action_dim) {
            (Some(a), Some(dim)) => check("action", a.len(), dim)?,
            (None, None) => {}
            (a, dim) => {
                return Err(DatasetError::shape(
                    format!("frame {t} action"),
                    match dim {
                        Some(d) => format!("{d} values"),
                        None => "none (the episode has no actions)".into(),
                    },
                    if a.is_some() { "an action" } else { "none" },
                ));
            }
        }
        self.rgb.extend_from_slice(rgb);
        self.depth.extend_from_slice(depth);
        if let Some(s) = seg {
            self.seg.extend_from_slice(s);
        }
        self.state.extend_from_slice(state);
        if let Some(a) = action {
            self.action.extend_from_slice(a);
        }
        self.frames += 1;
        Ok(())
    }

    /// Appends a camera frame with the robot state and the action taken from it. The frame's
    /// segmentation is kept when the episode has a segmentation channel (and then required), and
    /// its segment poses when the first frame had them (and then every frame must, for as many
    /// segments).
    pub fn push_frame(
        &mut self,
        frame: &CameraFrame,
        state: &[f32],
        action: Option<&[f32]>,
    ) -> Result<(), DatasetError> {
        if (frame.rgb.width(), frame.rgb.height()) != (self.width, self.height) {
            return Err(DatasetError::shape(
                format!("frame {} image", self.frames),
                format!("{}×{}", self.width, self.height),
                format!("{}×{}", frame.rgb.width(), frame.rgb.height()),
            ));
        }
        let seg = if self.has_segmentation {
            let s = frame.segmentation.as_ref().ok_or_else(|| {
                DatasetError::shape(
                    format!("frame {} seg", self.frames),
                    "a segmentation image",
                    "none",
                )
            })?;
            Some(s.as_slice())
        } else {
            None
        };
        let poses = frame.segment_poses.as_ref();
        let expected = if self.frames == 0 {
            poses.map(SegmentPoses::len)
        } else {
            self.segment_count
        };
        if poses.map(SegmentPoses::len) != expected {
            let count = |k: Option<usize>| match k {
                Some(k) => format!("poses of {k} segments"),
                None => "no segment poses".to_string(),
            };
            return Err(DatasetError::shape(
                format!("frame {} segment poses", self.frames),
                count(expected),
                count(poses.map(SegmentPoses::len)),
            ));
        }
        self.push_raw(
            frame.rgb.as_slice(),
            frame.depth.as_slice(),
            seg,
            state,
            action,
        )?;
        self.segment_count = expected;
        if let Some(p) = poses {
            self.segment_pose.extend(p.to_rows());
        }
        Ok(())
    }

    /// Image width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Image height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Number of frames T.
    pub fn frames(&self) -> usize {
        self.frames
    }
    /// State size S.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }
    /// Action size A, `None` when the episode has no actions.
    pub fn action_dim(&self) -> Option<usize> {
        self.action_dim
    }
    /// Whether the episode has a segmentation channel.
    pub fn has_segmentation(&self) -> bool {
        self.has_segmentation
    }
    /// All RGB bytes, `T × H × W × 3`.
    pub fn rgb(&self) -> &[u8] {
        &self.rgb
    }
    /// All depths, `T × H × W`, metres.
    pub fn depth(&self) -> &[f32] {
        &self.depth
    }
    /// All segment ids, `T × H × W` (empty without segmentation).
    pub fn seg(&self) -> &[u16] {
        &self.seg
    }
    /// All states, `T × S`.
    pub fn state(&self) -> &[f32] {
        &self.state
    }
    /// All actions, `T × A` (empty without actions).
    pub fn action(&self) -> &[f32] {
        &self.action
    }
    /// The state at frame `t`.
    pub fn state_at(&self, t: usize) -> &[f32] {
        &self.state[t * self.state_dim..(t + 1) * self.state_dim]
    }
    /// The action at frame `t`, `None` without actions.
    pub fn action_at(&self, t: usize) -> Option<&[f32]> {
        self.action_dim.map(|a| &self.action[t * a..(t + 1) * a])
    }

    /// The segment poses of frame `t`, when the episode recorded them.
    pub fn segment_poses_at(&self, t: usize) -> Option<SegmentPoses> {
        let k = self.segment_count?;
        let rows = self
            .segment_pose
            .get(t * k * POSE_VALUES..(t + 1) * k * POSE_VALUES)?;
        SegmentPoses::from_rows(rows).ok()
    }

    /// Number of segments K of the recorded poses, `None` without them.
    pub fn segment_count(&self) -> Option<usize> {
        self.segment_count
    }

    /// All segment poses, `T × K × 7` (empty without them; see [`SegmentPoses`] for the layout).
    pub fn segment_pose(&self) -> &[f32] {
        &self.segment_pose
    }

    /// Sets the poses of `segments` segments for every frame pushed so far, as `T × K × 7` rows
    /// (for episodes read from another format; the simulator's frames carry them instead).
    pub fn set_segment_poses(
        &mut self,
        segments: usize,
        rows: Vec<f32>,
    ) -> Result<(), DatasetError> {
        let want = self.frames * segments * POSE_VALUES;
        if rows.len() != want {
            return Err(DatasetError::shape(
                "segment poses",
                format!(
                    "{want} values ({} frames × {segments} segments × {POSE_VALUES})",
                    self.frames
                ),
                format!("{} values", rows.len()),
            ));
        }
        self.segment_count = Some(segments);
        self.segment_pose = rows;
        Ok(())
    }

    /// Whether the episode recorded its segments' poses.
    pub fn has_segment_poses(&self) -> bool {
        self.segment_count.is_some()
    }

    /// The images of frame `t` (`t < frames`).
    pub fn images_at(&self, t: usize) -> (RgbImage, DepthImage, Option<SegmentationImage>) {
        let n = self.pixels();
        let (w, h) = (self.width, self.height);
        // The buffers were checked on push and on load, so the sizes always match.
        let rgb = RgbImage::from_raw(w, h, self.rgb[3 * n * t..3 * n * (t + 1)].to_vec());
        let depth = DepthImage::from_raw(w, h, self.depth[n * t..n * (t + 1)].to_vec());
        let seg = self
            .has_segmentation
            .then(|| SegmentationImage::from_raw(w, h, self.seg[n * t..n * (t + 1)].to_vec()));
        match (rgb, depth, seg.transpose()) {
            (Ok(r), Ok(d), Ok(s)) => (r, d, s),
            _ => unreachable!("episode buffers are checked on push and on load"),
        }
    }

    /// The safetensors bytes of the episode.
    pub(super) fn to_bytes(&self, path: &Path) -> Result<Vec<u8>, DatasetError> {
        if self.frames == 0 {
            return Err(DatasetError::format(
                path,
                "an episode needs at least one frame",
            ));
        }
        let (t, h, w) = (self.frames, self.height as usize, self.width as usize);
        let layout = |e: TensorIoError| DatasetError::format(path, format!("tensor layout: {e}"));
        let mut file = TensorWriter::new();
        file.metadata(FILE_TAG.0, FILE_TAG.1);
        file.push("rgb", &[t, h, w, 3], &self.rgb).map_err(layout)?;
        file.push("depth", &[t, h, w], &self.depth)
            .map_err(layout)?;
        if self.state_dim > 0 {
            file.push("state", &[t, self.state_dim], &self.state)
                .map_err(layout)?;
        }
        if self.has_segmentation {
            file.push("seg", &[t, h, w], &self.seg).map_err(layout)?;
        }
        if let Some(a) = self.action_dim {
            file.push("action", &[t, a], &self.action).map_err(layout)?;
        }
        if let Some(k) = self.segment_count {
            if self.segment_pose.len() != t * k * POSE_VALUES {
                return Err(DatasetError::format(
                    path,
                    format!(
                        "segment poses of {} frames for {t} frames (frames were pushed without \
                         poses)",
                        self.segment_pose.len() / (k * POSE_VALUES).max(1)
                    ),
                ));
            }
            file.push(SEGMENT_POSE, &[t, k, POSE_VALUES], &self.segment_pose)
                .map_err(layout)?;
        }
        file.to_bytes()
            .map_err(|e| DatasetError::format(path, format!("safetensors: {e}")))
    }

    /// Decodes an episode file, checking every tensor against the sizes the dataset declares.
    pub(super) fn from_bytes(
        bytes: &[u8],
        path: &Path,
        expect: &Expected,
    ) -> Result<Self, DatasetError> {
        let file =
            TensorFile::parse(bytes).map_err(|e| DatasetError::format(path, e.to_string()))?;
        let bad = |e: TensorIoError| DatasetError::format(path, e.to_string());
        let (t, h, w) = (expect.frames, expect.height as usize, expect.width as usize);
        let rgb = file.values::<u8>("rgb", &[t, h, w, 3]).map_err(bad)?;
        let depth = file.values::<f32>("depth", &[t, h, w]).map_err(bad)?;
        let state = if expect.state_dim > 0 {
            file.values::<f32>("state", &[t, expect.state_dim])
                .map_err(bad)?
        } else {
            Vec::new()
        };
        let seg = if expect.segmentation {
            file.values::<u16>("seg", &[t, h, w]).map_err(bad)?
        } else {
            Vec::new()
        };
        let action = match expect.action_dim {
            Some(a) => file.values::<f32>("action", &[t, a]).map_err(bad)?,
            None => Vec::new(),
        };
        let (segment_count, segment_pose) = if file.contains(SEGMENT_POSE) {
            let k = file
                .expect_rank(SEGMENT_POSE, Dtype::F32, 3)
                .map_err(bad)?
                .shape()[1];
            let rows = file
                .values::<f32>(SEGMENT_POSE, &[t, k, POSE_VALUES])
                .map_err(bad)?;
            (Some(k), rows)
        } else {
            (None, Vec::new())
        };
        Ok(Self {
            width: expect.width,
            height: expect.height,
            state_dim: expect.state_dim,
            action_dim: expect.action_dim,
            has_segmentation: expect.segmentation,
            frames: t,
            rgb,
            depth,
            seg,
            state,
            action,
            segment_count,
            segment_pose,
        })
    }
}

/// The sizes an episode file must have, from `meta.json`.
pub(super) struct Expected {
    pub width: u32,
    pub height: u32,
    pub frames: usize,
    pub state_dim: usize,
    pub action_dim: Option<usize>,
    pub segmentation: bool,
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::{Dataset, META_FILE, episode_file_name};

    /// The fuzz seeds under `fuzz/seeds_dataset` are a dataset written before episodes went
    /// through skil-tensor-io (each file behind a one-byte fuzz mode).
    #[test]
    fn episodes_of_the_previous_writer_read_and_rewrite_byte_for_byte() {
        let seeds = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds_dataset");
        let dir = tempfile::tempdir().unwrap();
        let unwrap_seed =
            |name: &str| std::fs::read(seeds.join(format!("{name}.bin"))).unwrap()[1..].to_vec();
        std::fs::write(dir.path().join(META_FILE), unwrap_seed(META_FILE)).unwrap();
        let dataset_len = 2;
        let mut originals = Vec::new();
        for i in 0..dataset_len {
            let name = episode_file_name(i);
            let bytes = unwrap_seed(&name);
            std::fs::write(dir.path().join(&name), &bytes).unwrap();
            originals.push(bytes);
        }
        let dataset = Dataset::open(dir.path()).unwrap();
        assert_eq!(dataset.len(), dataset_len);
        for (i, original) in originals.iter().enumerate() {
            let episode = dataset.load_episode(i).unwrap();
            assert!(episode.frames() > 0);
            assert_eq!(
                episode.state().len(),
                episode.frames() * episode.state_dim()
            );
            let path = dir.path().join(episode_file_name(i));
            assert_eq!(&episode.to_bytes(&path).unwrap(), original, "episode {i}");
        }
    }
}
