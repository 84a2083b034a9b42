//! One episode's arrays and their safetensors encoding.

use std::path::Path;

use safetensors::tensor::{Dtype, TensorView};

use super::DatasetError;
use crate::types::{CameraFrame, DepthImage, RgbImage, SegmentationImage};

/// The `__metadata__` of every episode file. One entry only: safetensors keeps metadata in a
/// `HashMap`, whose order (and so the file's bytes) would vary from run to run with two.
const FILE_TAG: (&str, &str) = ("format", "skil-episode-1");

/// The frames of one episode as flat row-major buffers, time first.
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
    /// segmentation is kept when the episode has a segmentation channel (and then required).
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
        self.push_raw(
            frame.rgb.as_slice(),
            frame.depth.as_slice(),
            seg,
            state,
            action,
        )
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
        let depth = le_bytes(&self.depth, f32::to_le_bytes);
        let state = le_bytes(&self.state, f32::to_le_bytes);
        let seg = le_bytes(&self.seg, u16::to_le_bytes);
        let action = le_bytes(&self.action, f32::to_le_bytes);
        fn view<'a>(
            dtype: Dtype,
            shape: Vec<usize>,
            data: &'a [u8],
            path: &Path,
        ) -> Result<TensorView<'a>, DatasetError> {
            TensorView::new(dtype, shape, data)
                .map_err(|e| DatasetError::format(path, format!("tensor layout: {e}")))
        }
        let mut tensors = vec![
            ("rgb", view(Dtype::U8, vec![t, h, w, 3], &self.rgb, path)?),
            ("depth", view(Dtype::F32, vec![t, h, w], &depth, path)?),
            (
                "state",
                view(Dtype::F32, vec![t, self.state_dim], &state, path)?,
            ),
        ];
        if self.has_segmentation {
            tensors.push(("seg", view(Dtype::U16, vec![t, h, w], &seg, path)?));
        }
        if let Some(a) = self.action_dim {
            tensors.push(("action", view(Dtype::F32, vec![t, a], &action, path)?));
        }
        let meta =
            std::collections::HashMap::from([(FILE_TAG.0.to_string(), FILE_TAG.1.to_string())]);
        safetensors::serialize(tensors, Some(meta))
            .map_err(|e| DatasetError::format(path, format!("safetensors: {e}")))
    }

    /// Decodes an episode file, checking every tensor against the sizes the dataset declares.
    pub(super) fn from_bytes(
        bytes: &[u8],
        path: &Path,
        expect: &Expected,
    ) -> Result<Self, DatasetError> {
        let st = safetensors::SafeTensors::deserialize(bytes)
            .map_err(|e| DatasetError::format(path, format!("not a safetensors file: {e}")))?;
        let (t, h, w) = (expect.frames, expect.height as usize, expect.width as usize);
        let get = |name: &str, dtype: Dtype, shape: Vec<usize>| -> Result<Vec<u8>, DatasetError> {
            let v = st
                .tensor(name)
                .map_err(|_| DatasetError::format(path, format!("missing tensor `{name}`")))?;
            if v.dtype() != dtype || v.shape() != shape.as_slice() {
                return Err(DatasetError::format(
                    path,
                    format!(
                        "tensor `{name}` is {:?} {:?}, expected {dtype:?} {shape:?}",
                        v.dtype(),
                        v.shape()
                    ),
                ));
            }
            Ok(v.data().to_vec())
        };
        let rgb = get("rgb", Dtype::U8, vec![t, h, w, 3])?;
        let depth = from_le(
            &get("depth", Dtype::F32, vec![t, h, w])?,
            f32::from_le_bytes,
        );
        let state = from_le(
            &get("state", Dtype::F32, vec![t, expect.state_dim])?,
            f32::from_le_bytes,
        );
        let seg = if expect.segmentation {
            from_le(&get("seg", Dtype::U16, vec![t, h, w])?, u16::from_le_bytes)
        } else {
            Vec::new()
        };
        let action = match expect.action_dim {
            Some(a) => from_le(&get("action", Dtype::F32, vec![t, a])?, f32::from_le_bytes),
            None => Vec::new(),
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

fn le_bytes<T: Copy, const N: usize>(values: &[T], f: fn(T) -> [u8; N]) -> Vec<u8> {
    let mut out = Vec::with_capacity(values.len() * N);
    for &v in values {
        out.extend_from_slice(&f(v));
    }
    out
}

fn from_le<T, const N: usize>(bytes: &[u8], f: fn([u8; N]) -> T) -> Vec<T> {
    bytes
        .chunks_exact(N)
        .map(|c| {
            let mut a = [0u8; N];
            a.copy_from_slice(c);
            f(a)
        })
        .collect()
}
