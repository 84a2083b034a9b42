//! A policy's input and output: the observation window the host lends ([`ObsRef`]) and the
//! action chunk the policy returns ([`ActionChunkBuf`]).

use super::error::{Error, lent_ref, lent_slice};
use crate::types::AbiObsWindow;

/// An observation window lent by the host, oldest frame first.
#[derive(Debug, Clone, Copy)]
pub struct ObsRef<'a> {
    frames: usize,
    state_dim: usize,
    keypoints: usize,
    state: &'a [f32],
    descriptors: &'a [f32],
    stamps: &'a [f64],
}

impl<'a> ObsRef<'a> {
    /// Wraps `frames` frames: `frames × state_dim` states, `frames × keypoints × (keypoints + 3)`
    /// descriptor values (`keypoints` = 0 when there are none) and `frames` stamps.
    pub fn new(
        frames: usize,
        state_dim: usize,
        keypoints: usize,
        state: &'a [f32],
        descriptors: &'a [f32],
        stamps: &'a [f64],
    ) -> Result<Self, Error> {
        let token = keypoints
            .checked_add(3)
            .and_then(|t| t.checked_mul(keypoints));
        let want_desc = token.and_then(|t| t.checked_mul(frames));
        if frames == 0
            || frames.checked_mul(state_dim) != Some(state.len())
            || want_desc != Some(descriptors.len())
            || stamps.len() != frames
        {
            return Err(Error::invalid_input(format!(
                "observation window: {frames} frames (≥ 1) need {frames}×{state_dim} state values \
                 (got {}), {frames}×{keypoints}×({keypoints}+3) descriptor values (got {}) and \
                 {frames} stamps (got {})",
                state.len(),
                descriptors.len(),
                stamps.len()
            )));
        }
        Ok(Self {
            frames,
            state_dim,
            keypoints,
            state,
            descriptors,
            stamps,
        })
    }

    /// # Safety
    /// `obs`, if non-null and aligned, must point at an [`AbiObsWindow`] whose buffers are
    /// valid for `'a`.
    pub(crate) unsafe fn from_abi(obs: *const AbiObsWindow) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let o = unsafe { lent_ref(obs, "obs") }?;
        // SAFETY: the host lends `state_len` values at `state` for the call.
        let state = unsafe { lent_slice(o.state, o.state_len, "obs.state") }?;
        // SAFETY: the host lends `descriptors_len` values at `descriptors` for the call.
        let descriptors =
            unsafe { lent_slice(o.descriptors, o.descriptors_len, "obs.descriptors") }?;
        // SAFETY: the host lends `stamps_len` values at `stamps` for the call.
        let stamps = unsafe { lent_slice(o.stamps, o.stamps_len, "obs.stamps") }?;
        Self::new(
            o.frames,
            o.state_dim,
            o.keypoints,
            state,
            descriptors,
            stamps,
        )
    }

    /// Number of frames T (the observation horizon).
    pub fn frames(&self) -> usize {
        self.frames
    }
    /// Length of each robot state vector.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }
    /// Number of keypoints N (0 without descriptors).
    pub fn keypoints(&self) -> usize {
        self.keypoints
    }
    /// Robot state of frame `t` (panics for `t ≥ frames`).
    pub fn state(&self, t: usize) -> &'a [f32] {
        &self.state[t * self.state_dim..(t + 1) * self.state_dim]
    }
    /// Descriptors of frame `t`: `N × (N + 3)` values, rows `[s_i, x, y, z]`.
    pub fn descriptors(&self, t: usize) -> &'a [f32] {
        let n = self.keypoints * (self.keypoints + 3);
        &self.descriptors[t * n..(t + 1) * n]
    }
    /// Time stamp of frame `t` in seconds since the episode start.
    pub fn stamp(&self, t: usize) -> f64 {
        self.stamps[t]
    }
}

/// A chunk of actions a policy returns: `steps × dim`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionChunkBuf {
    dim: usize,
    data: Vec<f32>,
}

impl ActionChunkBuf {
    /// Wraps a non-empty row-major buffer whose length is a multiple of `dim` (> 0).
    pub fn new(dim: usize, data: Vec<f32>) -> Result<Self, Error> {
        if dim == 0 || data.is_empty() || !data.len().is_multiple_of(dim) {
            return Err(Error::new(format!(
                "action chunk: expected a non-empty multiple of the action dimension {dim}, \
                 got {} values",
                data.len()
            )));
        }
        Ok(Self { dim, data })
    }
    /// Action dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// The flat row-major values.
    pub fn data(&self) -> &[f32] {
        &self.data
    }
    pub(crate) fn into_parts(self) -> (usize, Vec<f32>) {
        (self.dim, self.data)
    }
}
