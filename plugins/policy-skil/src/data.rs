//! Training data: episodes of descriptors, states and actions; the normalisers; Diffusion
//! Policy's padded window sampling; batch assembly with noise and token dropout.

use std::ops::Range;

use burn::tensor::{Bool, Device, Tensor, TensorData};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skil_dataset::EpisodeData;
use skil_keypoints::EpisodeDescriptors;
use skil_nn::MinMaxNormalizer;

use crate::{PolicyError, SkilPolicyConfig, frame};

/// One demonstration for training: per frame the N × (N+3) descriptors, the robot state and
/// the action, as flat row-major arrays (`[T, N, N+3]`, `[T, S]`, `[T, A]`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainEpisode {
    label: String,
    frames: usize,
    num_keypoints: usize,
    descriptors: Vec<f32>,
    states: Vec<f32>,
    actions: Vec<f32>,
}

impl TrainEpisode {
    /// Wraps the arrays of one episode; `label` names it in errors (e.g. `episode_00003`).
    /// Fails, naming the array and both shapes, when the lengths do not fit N, S, A.
    pub fn new(
        label: impl Into<String>,
        num_keypoints: usize,
        state_dim: usize,
        action_dim: usize,
        descriptors: Vec<f32>,
        states: Vec<f32>,
        actions: Vec<f32>,
    ) -> Result<Self, PolicyError> {
        let label = label.into();
        if num_keypoints == 0 || state_dim == 0 || action_dim == 0 {
            return Err(PolicyError::shape(
                format!("episode {label}"),
                "N, S, A ≥ 1",
                format!("N {num_keypoints}, S {state_dim}, A {action_dim}"),
            ));
        }
        let n = num_keypoints;
        if states.is_empty() || !states.len().is_multiple_of(state_dim) {
            return Err(PolicyError::shape(
                format!("episode {label} states"),
                format!("[T ≥ 1, {state_dim}]"),
                format!("{} values", states.len()),
            ));
        }
        let frames = states.len() / state_dim;
        if descriptors.len() != frames * n * (n + 3) {
            return Err(PolicyError::shape(
                format!("episode {label} descriptors"),
                format!(
                    "[{frames}, {n}, {}] ({} values)",
                    n + 3,
                    frames * n * (n + 3)
                ),
                format!("{} values", descriptors.len()),
            ));
        }
        if actions.len() != frames * action_dim {
            return Err(PolicyError::shape(
                format!("episode {label} actions"),
                format!("[{frames}, {action_dim}] ({} values)", frames * action_dim),
                format!("{} values", actions.len()),
            ));
        }
        Ok(Self {
            label,
            frames,
            num_keypoints,
            descriptors,
            states,
            actions,
        })
    }

    /// An episode from a descriptor-cache entry and the dataset episode it was computed from.
    pub fn from_cache(
        label: impl Into<String>,
        descriptors: &EpisodeDescriptors,
        episode: &EpisodeData,
    ) -> Result<Self, PolicyError> {
        let label = label.into();
        let action_dim = episode.action_dim().ok_or_else(|| {
            PolicyError::shape(
                format!("episode {label} actions"),
                "[T, A]",
                "none (an episode without actions cannot train the policy)",
            )
        })?;
        if descriptors.frames() != episode.frames() {
            return Err(PolicyError::shape(
                format!("episode {label} descriptor cache"),
                format!("{} frames", episode.frames()),
                format!("{} frames", descriptors.frames()),
            ));
        }
        Self::new(
            label,
            descriptors.count(),
            episode.state_dim(),
            action_dim,
            descriptors.as_slice().to_vec(),
            episode.state().to_vec(),
            episode.action().to_vec(),
        )
    }

    /// The label given at construction.
    pub fn label(&self) -> &str {
        &self.label
    }
    /// Frames T.
    pub fn frames(&self) -> usize {
        self.frames
    }
    /// Keypoints N.
    pub fn num_keypoints(&self) -> usize {
        self.num_keypoints
    }
    /// State dimension S.
    pub fn state_dim(&self) -> usize {
        self.states.len() / self.frames
    }
    /// Action dimension A.
    pub fn action_dim(&self) -> usize {
        self.actions.len() / self.frames
    }
    /// `[T, N, N+3]` descriptors.
    pub fn descriptors(&self) -> &[f32] {
        &self.descriptors
    }
    /// `[T, S]` states.
    pub fn states(&self) -> &[f32] {
        &self.states
    }
    /// `[T, A]` actions.
    pub fn actions(&self) -> &[f32] {
        &self.actions
    }

    /// Checks N, S and A against the policy configuration.
    pub(crate) fn check(&self, config: &SkilPolicyConfig) -> Result<(), PolicyError> {
        for (what, got, want) in [
            ("keypoints N", self.num_keypoints, config.num_keypoints),
            ("state dimension S", self.state_dim(), config.state_dim),
            ("action dimension A", self.action_dim(), config.action_dim),
        ] {
            if got != want {
                return Err(PolicyError::shape(
                    format!("episode {} {what}", self.label),
                    want,
                    got,
                ));
            }
        }
        Ok(())
    }
}

/// Min/max over the finite values of each dimension (non-finite values are reported later, by
/// the batch that contains them, with their step and source).
fn fit_finite<'a>(rows: impl Iterator<Item = &'a [f32]>, dim: usize) -> MinMaxNormalizer {
    let mut lo = vec![f64::INFINITY; dim];
    let mut hi = vec![f64::NEG_INFINITY; dim];
    for row in rows {
        for (j, v) in row.iter().enumerate() {
            if v.is_finite() {
                lo[j] = lo[j].min(f64::from(*v));
                hi[j] = hi[j].max(f64::from(*v));
            }
        }
    }
    for j in 0..dim {
        if lo[j] > hi[j] {
            (lo[j], hi[j]) = (0.0, 0.0);
        }
    }
    MinMaxNormalizer::from_limits(lo, hi)
}

/// The normalisers saved with a checkpoint: robot state and actions per dimension to [−1, 1]
/// (Diffusion Policy's "limits"), and optionally the keypoints' 3D positions per axis (shared
/// by all keypoints). Similarities are cosines, already in [−1, 1], and stay as they are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyNormalizer {
    /// Robot state, S dimensions.
    pub state: MinMaxNormalizer,
    /// Actions, A dimensions.
    pub action: MinMaxNormalizer,
    /// Keypoint positions, 3 axes (absent: positions are used as they are).
    pub position: Option<MinMaxNormalizer>,
    /// With TCP-relative actions, the limits of the demonstrations' actions as the robot takes
    /// them: predictions are clamped to these after the translation back, so that a relative
    /// prediction cannot take the hand where no demonstration went (below the grasp height,
    /// say). Absent otherwise, and in checkpoints written without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub absolute_action: Option<MinMaxNormalizer>,
}

impl PolicyNormalizer {
    /// Fits the limits on `episodes` (the training split). With TCP-relative positions the
    /// limits are those of the relative values of every training window.
    pub fn fit(episodes: &[&TrainEpisode], config: &SkilPolicyConfig) -> Self {
        if config.tcp_relative() {
            return Self::fit_windows(episodes, config);
        }
        let (s, a, w) = (config.state_dim, config.action_dim, config.token_dim());
        let state = fit_finite(episodes.iter().flat_map(|e| e.states.chunks_exact(s)), s);
        let action = fit_finite(episodes.iter().flat_map(|e| e.actions.chunks_exact(a)), a);
        let position = config.normalize_positions.then(|| {
            fit_finite(
                episodes
                    .iter()
                    .flat_map(|e| e.descriptors.chunks_exact(w).map(|t| &t[w - 3..])),
                3,
            )
        });
        Self {
            state,
            action,
            position,
            absolute_action: None,
        }
    }

    /// The limits of the values training windows take: each window's observations and actions
    /// expressed relative to its newest frame's TCP position.
    fn fit_windows(episodes: &[&TrainEpisode], config: &SkilPolicyConfig) -> Self {
        let (s, a, w) = (config.state_dim, config.action_dim, config.token_dim());
        let (mut positions, mut states, mut actions) = (Vec::new(), Vec::new(), Vec::new());
        for e in episodes {
            let view = e.view();
            for start in window_starts(e.frames, config) {
                let mut window = view.window(start, config);
                window.make_relative(config);
                positions.extend(window.descriptors.chunks_exact(w).flat_map(|t| &t[w - 3..]));
                states.extend_from_slice(&window.states);
                actions.extend_from_slice(&window.actions);
            }
        }
        Self {
            state: fit_finite(states.chunks_exact(s), s),
            action: fit_finite(actions.chunks_exact(a), a),
            position: config
                .normalize_positions
                .then(|| fit_finite(positions.chunks_exact(3), 3)),
            absolute_action: config
                .tcp_relative_actions
                .then(|| fit_finite(episodes.iter().flat_map(|e| e.actions.chunks_exact(a)), a)),
        }
    }

    /// Normalises descriptor tokens (last axis N + 3) in place.
    pub fn normalize_descriptors(&self, token_dim: usize, values: &mut [f32]) {
        let Some(p) = &self.position else { return };
        for token in values.chunks_exact_mut(token_dim) {
            for (k, v) in token[token_dim - 3..].iter_mut().enumerate() {
                *v = (f64::from(*v) * p.scale[k] + p.offset[k]) as f32;
            }
        }
    }

    /// Normalises descriptors, states and actions of training data in place, whose dimensions
    /// were checked against `config` (so normalising cannot fail; NaN stays NaN for the batch
    /// check).
    fn normalize_checked(
        &self,
        config: &SkilPolicyConfig,
        descriptors: &mut [f32],
        states: &mut [f32],
        actions: &mut [f32],
    ) {
        self.normalize_descriptors(config.token_dim(), descriptors);
        let _ = self.state.normalize_in_place(states);
        let _ = self.action.normalize_in_place(actions);
    }

    /// Normalises states (last axis S) in place.
    pub fn normalize_states(&self, values: &mut [f32]) -> Result<(), PolicyError> {
        Ok(self.state.normalize_in_place(values)?)
    }

    /// Maps normalised actions (last axis A) back to the robot's action space in place, clamped
    /// to the range the demonstrations covered.
    pub fn unnormalize_actions(&self, values: &mut [f32]) -> Result<(), PolicyError> {
        self.action.unnormalize_in_place(values)?;
        Ok(self.action.clamp_to_limits(values)?)
    }

    /// Clamps actions in the robot's action space (last axis A) to the demonstrations' absolute
    /// limits, when TCP-relative actions recorded them.
    pub fn clamp_absolute_actions(&self, values: &mut [f32]) -> Result<(), PolicyError> {
        match &self.absolute_action {
            Some(limits) => Ok(limits.clamp_to_limits(values)?),
            None => Ok(()),
        }
    }

    /// Checks the dimensions against a configuration.
    pub(crate) fn check(&self, config: &SkilPolicyConfig) -> Result<(), String> {
        if self.state.dim() != config.state_dim {
            return Err(format!(
                "state normaliser has {} dimensions, the network {}",
                self.state.dim(),
                config.state_dim
            ));
        }
        if self.action.dim() != config.action_dim {
            return Err(format!(
                "action normaliser has {} dimensions, the network {}",
                self.action.dim(),
                config.action_dim
            ));
        }
        if self.position.as_ref().is_some_and(|p| p.dim() != 3) {
            return Err("position normaliser must have 3 axes".into());
        }
        if let Some(limits) = &self.absolute_action
            && (!config.tcp_relative_actions || limits.dim() != config.action_dim)
        {
            return Err(format!(
                "absolute action limits of {} dimensions, but tcp_relative_actions is {} and the network has {} action dimensions",
                limits.dim(),
                config.tcp_relative_actions,
                config.action_dim
            ));
        }
        if self.position.is_some() != config.normalize_positions {
            return Err(format!(
                "position normaliser present: {}, but normalize_positions is {}",
                self.position.is_some(),
                config.normalize_positions
            ));
        }
        Ok(())
    }
}

/// An episode ready for training: its values normalised once, or — with TCP-relative positions,
/// whose values depend on each window's newest frame — kept as they are and normalised per
/// window by [`assemble`].
#[derive(Debug, Clone)]
pub(crate) struct NormEpisode {
    pub label: String,
    pub frames: usize,
    pub descriptors: Vec<f32>,
    pub states: Vec<f32>,
    pub actions: Vec<f32>,
}

impl NormEpisode {
    pub fn new(e: &TrainEpisode, norm: &PolicyNormalizer, config: &SkilPolicyConfig) -> Self {
        let mut descriptors = e.descriptors.clone();
        let mut states = e.states.clone();
        let mut actions = e.actions.clone();
        if !config.tcp_relative() {
            norm.normalize_checked(config, &mut descriptors, &mut states, &mut actions);
        }
        Self {
            label: e.label.clone(),
            frames: e.frames,
            descriptors,
            states,
            actions,
        }
    }

    fn view(&self) -> EpisodeView<'_> {
        EpisodeView::new(self.frames, &self.descriptors, &self.states, &self.actions)
    }
}

impl TrainEpisode {
    fn view(&self) -> EpisodeView<'_> {
        EpisodeView::new(self.frames, &self.descriptors, &self.states, &self.actions)
    }
}

/// The arrays of one episode, raw or normalised.
struct EpisodeView<'a> {
    frames: usize,
    descriptors: &'a [f32],
    states: &'a [f32],
    actions: &'a [f32],
}

/// The values of one window: T_o observation frames and T_p action frames, padded.
struct WindowValues {
    descriptors: Vec<f32>,
    states: Vec<f32>,
    actions: Vec<f32>,
}

impl<'a> EpisodeView<'a> {
    fn new(frames: usize, descriptors: &'a [f32], states: &'a [f32], actions: &'a [f32]) -> Self {
        Self {
            frames,
            descriptors,
            states,
            actions,
        }
    }

    /// Frame `start + i` of the window, clamped into the episode (padding repeats the first or
    /// last frame).
    fn frame(&self, start: i64, i: usize) -> usize {
        (start + i as i64).clamp(0, self.frames as i64 - 1) as usize
    }

    fn window(&self, start: i64, config: &SkilPolicyConfig) -> WindowValues {
        let (nw, s, a) = (
            config.num_keypoints * config.token_dim(),
            config.state_dim,
            config.action_dim,
        );
        let mut out = WindowValues {
            descriptors: Vec::with_capacity(config.obs_horizon * nw),
            states: Vec::with_capacity(config.obs_horizon * s),
            actions: Vec::with_capacity(config.prediction_horizon * a),
        };
        for i in 0..config.obs_horizon {
            let f = self.frame(start, i);
            out.descriptors
                .extend_from_slice(&self.descriptors[f * nw..(f + 1) * nw]);
            out.states
                .extend_from_slice(&self.states[f * s..(f + 1) * s]);
        }
        for i in 0..config.prediction_horizon {
            let f = self.frame(start, i);
            out.actions
                .extend_from_slice(&self.actions[f * a..(f + 1) * a]);
        }
        out
    }
}

impl WindowValues {
    fn make_relative(&mut self, config: &SkilPolicyConfig) {
        let origin = frame::window_origin(config, &self.states);
        frame::to_relative(
            config,
            origin,
            &mut self.descriptors,
            &mut self.states,
            Some(&mut self.actions),
        );
    }

    fn normalize(&mut self, config: &SkilPolicyConfig, norm: &PolicyNormalizer) {
        norm.normalize_checked(
            config,
            &mut self.descriptors,
            &mut self.states,
            &mut self.actions,
        );
    }
}

/// The window starts of an episode of `frames` frames (see [`windows`]).
fn window_starts(frames: usize, config: &SkilPolicyConfig) -> std::ops::RangeInclusive<i64> {
    let pad_before = config.obs_horizon as i64 - 1;
    let pad_after = config.action_horizon as i64 - 1;
    -pad_before..=frames as i64 - config.prediction_horizon as i64 + pad_after
}

/// A training sample: T_p consecutive frames of one episode starting at `start` (negative when
/// padded before the first frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Window {
    pub episode: usize,
    pub start: i64,
}

/// Diffusion Policy's `SequenceSampler` windows with `pad_before = T_o − 1` and
/// `pad_after = T_a − 1`: starts from `−pad_before` to `T − T_p + pad_after`; frames outside the
/// episode repeat its first (before) or last (after) frame.
pub(crate) fn windows(
    episodes: &[NormEpisode],
    indices: &[usize],
    config: &SkilPolicyConfig,
) -> Vec<Window> {
    indices
        .iter()
        .flat_map(|&e| {
            window_starts(episodes[e].frames, config).map(move |start| Window { episode: e, start })
        })
        .collect()
}

/// A batch on the host, ready for upload.
#[derive(Debug, Clone)]
pub(crate) struct HostBatch {
    pub size: usize,
    pub descriptors: Vec<f32>,
    pub states: Vec<f32>,
    pub actions: Vec<f32>,
    pub keep: Option<Vec<bool>>,
    pub noise: Vec<f32>,
    pub timesteps: Vec<usize>,
}

/// A standard normal draw (Box–Muller), the noise of training batches and of sampling.
pub fn gaussian(rng: &mut ChaCha8Rng) -> f32 {
    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random::<f64>();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// `frames × N` keep flags with exactly `drop` tokens dropped per frame, chosen at random.
pub fn keep_masks(rng: &mut ChaCha8Rng, frames: usize, n: usize, drop: usize) -> Vec<bool> {
    let mut keep = vec![true; frames * n];
    let mut idx: Vec<usize> = (0..n).collect();
    for f in 0..frames {
        for i in 0..drop {
            let j = rng.random_range(i..n);
            idx.swap(i, j);
            keep[f * n + idx[i]] = false;
        }
    }
    keep
}

fn find_non_finite(values: &[f32]) -> Option<(usize, f32)> {
    values
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
        .map(|(i, v)| (i, *v))
}

/// Assembles the windows into a batch: padded observation frames `[0, T_o)` and action frames
/// `[0, T_p)` of each window (made TCP-relative and normalised with `norm` here when the
/// configuration asks for relative positions), DDPM steps and noise from `rng`, and token
/// keep-masks when `dropout`. A non-finite input value is an error naming the step, episode,
/// frame and array.
pub(crate) fn assemble(
    episodes: &[NormEpisode],
    norm: &PolicyNormalizer,
    batch: &[Window],
    config: &SkilPolicyConfig,
    step: usize,
    rng: &mut ChaCha8Rng,
    dropout: bool,
) -> Result<HostBatch, PolicyError> {
    let (t_o, t_p) = (config.obs_horizon, config.prediction_horizon);
    let (n, w, s, a) = (
        config.num_keypoints,
        config.token_dim(),
        config.state_dim,
        config.action_dim,
    );
    let b = batch.len();
    let mut descriptors = Vec::with_capacity(b * t_o * n * w);
    let mut states = Vec::with_capacity(b * t_o * s);
    let mut actions = Vec::with_capacity(b * t_p * a);
    for win in batch {
        let e = &episodes[win.episode];
        let view = e.view();
        let mut window = view.window(win.start, config);
        // Report the first non-finite value by the frame it came from.
        let rows = [
            ("descriptors", &window.descriptors, n * w, t_o),
            ("state", &window.states, s, t_o),
            ("action", &window.actions, a, t_p),
        ];
        for (field, values, len, count) in rows {
            if let Some((i, v)) = find_non_finite(values) {
                let frame = view.frame(win.start, (i / len).min(count - 1));
                return Err(PolicyError::NonFinite {
                    step,
                    field: field.into(),
                    episode: e.label.clone(),
                    frame,
                    value: v,
                });
            }
        }
        if config.tcp_relative() {
            window.make_relative(config);
            window.normalize(config, norm);
        }
        descriptors.extend_from_slice(&window.descriptors);
        states.extend_from_slice(&window.states);
        actions.extend_from_slice(&window.actions);
    }
    let timesteps: Vec<usize> = (0..b)
        .map(|_| rng.random_range(0..config.train_timesteps))
        .collect();
    let noise: Vec<f32> = (0..b * t_p * a).map(|_| gaussian(rng)).collect();
    let keep = (dropout && config.dropped_tokens() > 0)
        .then(|| keep_masks(rng, b * t_o, n, config.dropped_tokens()));
    Ok(HostBatch {
        size: b,
        descriptors,
        states,
        actions,
        keep,
        noise,
        timesteps,
    })
}

/// The tensors of a batch on `device`.
pub(crate) struct DeviceBatch {
    pub descriptors: Tensor<4>,
    pub states: Tensor<3>,
    pub keep: Option<Tensor<2, Bool>>,
    pub actions: Tensor<3>,
    pub noise: Tensor<3>,
}

impl DeviceBatch {
    /// Samples `rows` of the batch (a view: slicing the leading dimension copies nothing);
    /// `obs_horizon` keep rows per sample.
    pub fn part(&self, rows: Range<usize>, obs_horizon: usize) -> DeviceBatch {
        let (start, len) = (rows.start, rows.len());
        DeviceBatch {
            descriptors: self.descriptors.clone().narrow(0, start, len),
            states: self.states.clone().narrow(0, start, len),
            keep: (self.keep.clone()).map(|k| k.narrow(0, start * obs_horizon, len * obs_horizon)),
            actions: self.actions.clone().narrow(0, start, len),
            noise: self.noise.clone().narrow(0, start, len),
        }
    }
}

impl HostBatch {
    pub fn upload(&self, config: &SkilPolicyConfig, device: &Device) -> DeviceBatch {
        let (b, t_o, t_p) = (self.size, config.obs_horizon, config.prediction_horizon);
        let (n, w) = (config.num_keypoints, config.token_dim());
        let f = |v: &[f32], shape: Vec<usize>| TensorData::new(v.to_vec(), shape);
        DeviceBatch {
            descriptors: Tensor::from_data(f(&self.descriptors, vec![b, t_o, n, w]), device),
            states: Tensor::from_data(f(&self.states, vec![b, t_o, config.state_dim]), device),
            keep: self
                .keep
                .as_ref()
                .map(|k| Tensor::from_data(TensorData::new(k.clone(), [b * t_o, n]), device)),
            actions: Tensor::from_data(f(&self.actions, vec![b, t_p, config.action_dim]), device),
            noise: Tensor::from_data(f(&self.noise, vec![b, t_p, config.action_dim]), device),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn episode(frames: usize) -> TrainEpisode {
        let (n, s, a) = (2, 1, 1);
        let desc: Vec<f32> = (0..frames * n * (n + 3)).map(|i| i as f32).collect();
        let states: Vec<f32> = (0..frames).map(|t| t as f32).collect();
        let actions: Vec<f32> = (0..frames).map(|t| 10.0 + t as f32).collect();
        TrainEpisode::new("ep", n, s, a, desc, states, actions).expect("episode")
    }

    #[test]
    fn windows_pad_like_diffusion_policy() {
        let cfg = SkilPolicyConfig::cpu(2, 1, 1).with_horizons(2, 4, 2);
        let e = episode(5);
        let norm = PolicyNormalizer::fit(&[&e], &cfg);
        let ne = vec![NormEpisode::new(&e, &norm, &cfg)];
        let w = windows(&ne, &[0], &cfg);
        // starts −1 ..= 5 − 4 + 1 = 2
        assert_eq!(
            w.iter().map(|w| w.start).collect::<Vec<_>>(),
            vec![-1, 0, 1, 2]
        );
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let b = assemble(&ne, &norm, &[w[0], w[3]], &cfg, 0, &mut rng, true).expect("batch");
        // States are t normalised over [0, 4]: frame t ↦ t/2 − 1.
        let st = |t: f32| t / 2.0 - 1.0;
        assert_eq!(b.states, vec![st(0.), st(0.), st(2.), st(3.)]);
        // Actions 10 + t over [10, 14]; the last window pads frame 5 with frame 4.
        assert_eq!(
            b.actions,
            vec![
                st(0.),
                st(0.),
                st(1.),
                st(2.),
                st(2.),
                st(3.),
                st(4.),
                st(4.)
            ]
        );
        // 20 % of 2 keypoints rounds to 0 dropped tokens: no mask.
        assert!(b.keep.is_none());
        let cfg5 = SkilPolicyConfig::cpu(5, 1, 1).with_horizons(2, 4, 2);
        assert_eq!(cfg5.dropped_tokens(), 1);
        let err = TrainEpisode::new("bad", 2, 1, 1, vec![0.0; 9], vec![0.0; 1], vec![0.0])
            .expect_err("length");
        assert!(err.to_string().contains("[1, 2, 5]"), "{err}");
    }

    #[test]
    fn tcp_relative_windows_are_fitted_and_normalised_per_window() {
        // N = 1, S = A = 3: keypoint at (1, 2, 3) + t, TCP at (t, 0, 0), action = next TCP.
        let cfg = SkilPolicyConfig::cpu(1, 3, 3)
            .with_horizons(2, 4, 2)
            .with_tcp_relative_observations(true)
            .with_tcp_relative_actions(true);
        let frames = 6;
        let desc: Vec<f32> = (0..frames)
            .flat_map(|t| [1.0, 1.0 + t as f32, 2.0, 3.0])
            .collect();
        let states: Vec<f32> = (0..frames).flat_map(|t| [t as f32, 0.0, 0.0]).collect();
        let actions: Vec<f32> = (0..frames)
            .flat_map(|t| [t as f32 + 1.0, 0.0, 0.0])
            .collect();
        let e = TrainEpisode::new("ep", 1, 3, 3, desc, states, actions).expect("episode");
        let norm = PolicyNormalizer::fit(&[&e], &cfg);
        // Relative to the newest TCP the keypoint is at (1 + t − t, 2, 3) = (1, 2, 3) in every
        // window but the padded first, whose older frame repeats frame 0.
        let p = norm.position.as_ref().expect("positions");
        assert_eq!((p.dim(), norm.state.dim(), norm.action.dim()), (3, 3, 3));
        let ne = vec![NormEpisode::new(&e, &norm, &cfg)];
        assert_eq!(ne[0].states, e.states, "kept raw, normalised per window");
        let w = windows(&ne, &[0], &cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let b = assemble(&ne, &norm, &w, &cfg, 0, &mut rng, false).expect("batch");
        let within = |v: &[f32]| v.iter().all(|x| (-1.0 - 1e-6..=1.0 + 1e-6).contains(x));
        assert!(within(&b.states) && within(&b.actions), "{b:?}");
        // Window 2 (start 1): frames 1, 2 observed, TCP origin x = 2; actions of frames 1..=4
        // are x = 2, 3, 4, 5, i.e. 0, 1, 2, 3 relative; the newest state is the origin.
        let mut expect_state = vec![-1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        norm.state
            .normalize_in_place(&mut expect_state)
            .expect("dims");
        assert_eq!(b.states[2 * 6..3 * 6], expect_state[..]);
        let mut expect_actions: Vec<f32> = (0..4).flat_map(|k| [k as f32, 0.0, 0.0]).collect();
        norm.action
            .normalize_in_place(&mut expect_actions)
            .expect("dims");
        assert_eq!(b.actions[2 * 12..3 * 12], expect_actions[..]);
        let mut expect_desc = vec![1.0, 0.0, 2.0, 3.0, 1.0, 1.0, 2.0, 3.0];
        norm.normalize_descriptors(4, &mut expect_desc);
        assert_eq!(b.descriptors[2 * 8..3 * 8], expect_desc[..]);
    }

    #[test]
    fn masks_drop_exactly_k_per_frame() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let m = keep_masks(&mut rng, 50, 20, 4);
        for f in m.chunks(20) {
            assert_eq!(f.iter().filter(|k| !**k).count(), 4);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let g: Vec<f32> = (0..20000).map(|_| gaussian(&mut rng)).collect();
        let mean = g.iter().sum::<f32>() / g.len() as f32;
        let var = g.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / g.len() as f32;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }
}
