//! Training data: robot demonstrations and action-free videos with their descriptors and
//! trajectory labels, the normalisers, SKIL's padded windows and the batches of both modules.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skil_nn::MinMaxNormalizer;
use skil_policy_skil::{PolicyError, PolicyNormalizer, TrainEpisode, gaussian, keep_masks};

use crate::SkilHConfig;

/// The robot state and actions of a demonstration (`[T, S]`, `[T, A]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    /// Robot states `[T, S]`.
    pub states: Vec<f32>,
    /// Actions `[T, A]`.
    pub actions: Vec<f32>,
}

/// One episode for SKIL-H: per frame the N × (N+3) descriptors and the N keypoints' tracked
/// base-frame positions, and for a robot demonstration its states and actions.
#[derive(Debug, Clone, PartialEq)]
pub struct SkilHEpisode {
    /// Names it in errors (`episode_00003`).
    pub label: String,
    /// Who performed it (`robot`, `human`).
    pub embodiment: String,
    /// Frames T.
    pub frames: usize,
    /// Descriptors `[T, N, N+3]`.
    pub descriptors: Vec<f32>,
    /// Keypoint positions `[T, N, 3]` in metres, every value finite.
    pub tracks: Vec<f32>,
    /// States and actions; `None` for a video without them.
    pub demonstration: Option<Demonstration>,
}

impl SkilHEpisode {
    /// Wraps an episode's arrays, checking their lengths against the configuration (the error
    /// names the episode, the array and both shapes).
    ///
    /// Tracks may hold NaN where a point had no depth reading yet (`skil track` lifts a point
    /// once its first depth reading arrives): such leading frames take the point's first known
    /// position, and a point never lifted takes its descriptor's position.
    pub fn new(
        label: impl Into<String>,
        embodiment: impl Into<String>,
        config: &SkilHConfig,
        descriptors: Vec<f32>,
        mut tracks: Vec<f32>,
        demonstration: Option<Demonstration>,
    ) -> Result<Self, PolicyError> {
        let label = label.into();
        let c = &config.skil;
        let (n, w) = (c.num_keypoints, c.token_dim());
        if descriptors.is_empty() || !descriptors.len().is_multiple_of(n * w) {
            return Err(PolicyError::shape(
                format!("episode {label} descriptors"),
                format!("[T ≥ 1, {n}, {w}]"),
                format!("{} values", descriptors.len()),
            ));
        }
        let frames = descriptors.len() / (n * w);
        if tracks.len() != frames * n * 3 {
            return Err(PolicyError::shape(
                format!("episode {label} trajectory labels"),
                format!("[{frames}, {n}, 3] ({} values)", frames * n * 3),
                format!("{} values", tracks.len()),
            ));
        }
        if let Some(d) = &demonstration {
            for (what, values, dim) in [
                ("states", &d.states, c.state_dim),
                ("actions", &d.actions, c.action_dim),
            ] {
                if values.len() != frames * dim {
                    return Err(PolicyError::shape(
                        format!("episode {label} {what}"),
                        format!("[{frames}, {dim}] ({} values)", frames * dim),
                        format!("{} values", values.len()),
                    ));
                }
            }
        }
        fill_unlifted(&mut tracks, &descriptors, frames, n, w);
        let episode = Self {
            label,
            embodiment: embodiment.into(),
            frames,
            descriptors,
            tracks,
            demonstration,
        };
        episode.check_finite(config)?;
        Ok(episode)
    }

    /// Whether it has robot states and actions.
    pub fn is_demonstration(&self) -> bool {
        self.demonstration.is_some()
    }

    fn check_finite(&self, config: &SkilHConfig) -> Result<(), PolicyError> {
        let c = &config.skil;
        let mut arrays: Vec<(&str, &[f32], usize)> = vec![
            (
                "descriptors",
                &self.descriptors,
                c.num_keypoints * c.token_dim(),
            ),
            ("trajectory labels", &self.tracks, c.num_keypoints * 3),
        ];
        if let Some(d) = &self.demonstration {
            arrays.push(("state", &d.states, c.state_dim));
            arrays.push(("action", &d.actions, c.action_dim));
        }
        for (field, values, per_frame) in arrays {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(PolicyError::NonFinite {
                    step: 0,
                    field: field.into(),
                    episode: self.label.clone(),
                    frame: i / per_frame,
                    value: values[i],
                });
            }
        }
        Ok(())
    }

    /// SKIL's view of a demonstration (for its normaliser).
    fn as_skil(&self, config: &SkilHConfig) -> Option<Result<TrainEpisode, PolicyError>> {
        let d = self.demonstration.as_ref()?;
        let c = &config.skil;
        Some(TrainEpisode::new(
            self.label.clone(),
            c.num_keypoints,
            c.state_dim,
            c.action_dim,
            self.descriptors.clone(),
            d.states.clone(),
            d.actions.clone(),
        ))
    }
}

/// Replaces the NaN positions of points not yet lifted (see [`SkilHEpisode::new`]).
fn fill_unlifted(tracks: &mut [f32], descriptors: &[f32], frames: usize, n: usize, w: usize) {
    for k in 0..n {
        let at = |t: usize| (t * n + k) * 3;
        let first = (0..frames).find(|&t| tracks[at(t)..at(t) + 3].iter().all(|v| v.is_finite()));
        for t in 0..frames {
            if tracks[at(t)..at(t) + 3].iter().all(|v| v.is_finite()) {
                continue;
            }
            let source: [f32; 3] = match first {
                Some(f) if f > t => [tracks[at(f)], tracks[at(f) + 1], tracks[at(f) + 2]],
                // A point lost after it was lifted keeps its last position.
                Some(_) => {
                    let p = at(t - 1);
                    [tracks[p], tracks[p + 1], tracks[p + 2]]
                }
                None => {
                    let d = (t * n + k) * w + w - 3;
                    [descriptors[d], descriptors[d + 1], descriptors[d + 2]]
                }
            };
            tracks[at(t)..at(t) + 3].copy_from_slice(&source);
        }
    }
}

/// The normalisers saved with a SKIL-H checkpoint: SKIL's (state and action fitted on the
/// training demonstrations, descriptor positions on every training episode) and the keypoints'
/// displacements per axis (fitted on every training window's, robot and human).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkilHNormalizer {
    /// SKIL's normaliser.
    pub policy: PolicyNormalizer,
    /// Displacements of keypoints from their position at the newest observation frame, 3 axes
    /// shared by all keypoints.
    pub displacement: MinMaxNormalizer,
}

impl SkilHNormalizer {
    /// Fits on the training split: `demonstrations` for SKIL's part, the windows of `all`
    /// (demonstrations and videos) for the displacements.
    pub fn fit(
        demonstrations: &[&SkilHEpisode],
        all: &[&SkilHEpisode],
        config: &SkilHConfig,
    ) -> Result<Self, PolicyError> {
        let skil: Vec<TrainEpisode> = demonstrations
            .iter()
            .filter_map(|e| e.as_skil(config))
            .collect::<Result<_, _>>()?;
        let refs: Vec<&TrainEpisode> = skil.iter().collect();
        let mut displacements = Vec::new();
        for e in all {
            for start in window_starts(e.frames, config) {
                displacements.extend(displacements_of(&e.tracks, e.frames, start, config));
            }
        }
        let mut policy = PolicyNormalizer::fit(&refs, &config.skil);
        // The trajectory module reads every episode's descriptors: their positions are
        // normalised by the range of all of them, videos included (a range of the
        // demonstrations alone would put other scenes' objects far outside [−1, 1]).
        if policy.position.is_some() {
            let w = config.skil.token_dim();
            let positions: Vec<f32> = all
                .iter()
                .flat_map(|e| {
                    e.descriptors
                        .chunks_exact(w)
                        .flat_map(|t| t[w - 3..].iter().copied())
                })
                .collect();
            policy.position = Some(MinMaxNormalizer::fit_flat(&positions, 3)?);
        }
        Ok(Self {
            policy,
            displacement: MinMaxNormalizer::fit_flat(&displacements, 3)?,
        })
    }
}

/// The window starts of an episode of `frames` frames: SKIL's, from −(T_o − 1) to
/// T − T_p + T_a − 1, as Diffusion Policy pads.
fn window_starts(frames: usize, config: &SkilHConfig) -> std::ops::RangeInclusive<i64> {
    let c = &config.skil;
    -(c.obs_horizon as i64 - 1)
        ..=frames as i64 - c.prediction_horizon as i64 + c.action_horizon as i64 - 1
}

/// Frame `start + i` of an episode of `frames` frames, clamped into it (padding repeats the
/// first or last frame).
fn clamp_frame(frames: usize, start: i64, i: usize) -> usize {
    (start + i as i64).clamp(0, frames as i64 - 1) as usize
}

/// The keypoints' displacements `[H_p, N, 3]` over the H_p frames after the window's newest
/// observation frame t, from their tracked positions at t: `p(t + q) − p(t)`.
fn displacements_of(tracks: &[f32], frames: usize, start: i64, config: &SkilHConfig) -> Vec<f32> {
    let nv = config.skil.num_keypoints * 3;
    let newest = clamp_frame(frames, start, config.skil.obs_horizon - 1);
    let origin = &tracks[newest * nv..(newest + 1) * nv];
    let mut out = Vec::with_capacity(config.trajectory_len());
    for q in 1..=config.trajectory_horizon {
        let f = clamp_frame(frames, newest as i64, q);
        out.extend(
            tracks[f * nv..(f + 1) * nv]
                .iter()
                .zip(origin)
                .map(|(p, o)| p - o),
        );
    }
    out
}

/// An episode's arrays normalised for training.
pub(crate) struct NormEpisode {
    pub label: String,
    pub frames: usize,
    /// Normalised descriptors.
    pub descriptors: Vec<f32>,
    /// Tracked positions in metres (displacements are normalised per window).
    pub tracks: Vec<f32>,
    /// Empty for a video.
    pub states: Vec<f32>,
    /// Empty for a video.
    pub actions: Vec<f32>,
}

impl NormEpisode {
    pub fn new(
        e: &SkilHEpisode,
        norm: &SkilHNormalizer,
        config: &SkilHConfig,
    ) -> Result<Self, PolicyError> {
        let mut descriptors = e.descriptors.clone();
        norm.policy
            .normalize_descriptors(config.skil.token_dim(), &mut descriptors);
        let tracks = e.tracks.clone();
        let (states, actions) = match &e.demonstration {
            Some(d) => (
                norm.policy.state.normalize(&d.states)?,
                norm.policy.action.normalize(&d.actions)?,
            ),
            None => (Vec::new(), Vec::new()),
        };
        Ok(Self {
            label: e.label.clone(),
            frames: e.frames,
            descriptors,
            tracks,
            states,
            actions,
        })
    }

    /// Frame `start + i`, clamped into the episode (padding repeats the first or last frame).
    fn frame(&self, start: i64, i: usize) -> usize {
        clamp_frame(self.frames, start, i)
    }
}

/// A training window: its episode and its first observation frame (negative when padded).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) struct Window {
    pub episode: usize,
    pub start: i64,
}

/// SKIL's windows of `episodes` (indices into `all`; see `window_starts`).
pub(crate) fn windows(
    all: &[NormEpisode],
    episodes: &[usize],
    config: &SkilHConfig,
) -> Vec<Window> {
    episodes
        .iter()
        .flat_map(|&e| {
            window_starts(all[e].frames, config).map(move |start| Window { episode: e, start })
        })
        .collect()
}

/// The normalised displacements `[H_p, N, 3]` of a window (the trajectory module's target).
pub(crate) fn future_displacements(
    e: &NormEpisode,
    start: i64,
    norm: &SkilHNormalizer,
    config: &SkilHConfig,
) -> Result<Vec<f32>, PolicyError> {
    let d = displacements_of(&e.tracks, e.frames, start, config);
    Ok(norm.displacement.normalize(&d)?)
}

/// The normalised descriptor positions `[N, 3]` of the window's newest observation frame, where
/// the trajectory-to-action module's trajectories start.
pub(crate) fn newest_positions(e: &NormEpisode, start: i64, config: &SkilHConfig) -> Vec<f32> {
    let (n, w) = (config.skil.num_keypoints, config.skil.token_dim());
    let f = e.frame(start, config.skil.obs_horizon - 1);
    token_positions(&e.descriptors[f * n * w..(f + 1) * n * w], w)
}

/// The 3-D positions `[N, 3]` (the last three values of each token) of one frame's descriptor
/// tokens `[N, w]`.
pub(crate) fn token_positions(tokens: &[f32], w: usize) -> Vec<f32> {
    tokens
        .chunks_exact(w)
        .flat_map(|t| t[w - 3..].iter().copied())
        .collect()
}

/// The normalised descriptors `[T_o, N, N+3]` of a window.
pub(crate) fn window_descriptors(e: &NormEpisode, start: i64, config: &SkilHConfig) -> Vec<f32> {
    let nw = config.skil.num_keypoints * config.skil.token_dim();
    (0..config.skil.obs_horizon)
        .flat_map(|i| {
            let f = e.frame(start, i);
            e.descriptors[f * nw..(f + 1) * nw].iter().copied()
        })
        .collect()
}

/// Gaussian noise of `len` values and one DDPM step per sample in `0..train_timesteps`.
pub(crate) fn noise_and_steps(
    rng: &mut ChaCha8Rng,
    samples: usize,
    len: usize,
    config: &SkilHConfig,
) -> (Vec<f32>, Vec<usize>) {
    let steps = (0..samples)
        .map(|_| rng.random_range(0..config.skil.train_timesteps))
        .collect();
    let noise = (0..samples * len).map(|_| gaussian(rng)).collect();
    (noise, steps)
}

/// A batch of the trajectory module on the host.
pub(crate) struct TrajectoryBatch {
    pub size: usize,
    pub descriptors: Vec<f32>,
    pub keep: Option<Vec<bool>>,
    pub targets: Vec<f32>,
    pub noise: Vec<f32>,
    pub timesteps: Vec<usize>,
}

/// The trajectory module's batch of `windows`; with `training`, SKIL's token dropout.
pub(crate) fn trajectory_batch(
    episodes: &[NormEpisode],
    windows: &[Window],
    norm: &SkilHNormalizer,
    config: &SkilHConfig,
    rng: &mut ChaCha8Rng,
    training: bool,
) -> Result<TrajectoryBatch, PolicyError> {
    let c = &config.skil;
    let size = windows.len();
    let mut descriptors = Vec::new();
    let mut targets = Vec::new();
    for w in windows {
        let e = &episodes[w.episode];
        descriptors.extend(window_descriptors(e, w.start, config));
        targets.extend(future_displacements(e, w.start, norm, config)?);
    }
    let drop = c.dropped_tokens();
    let keep = (training && drop > 0)
        .then(|| keep_masks(rng, size * c.obs_horizon, c.num_keypoints, drop));
    let (noise, timesteps) = noise_and_steps(rng, size, config.trajectory_len(), config);
    Ok(TrajectoryBatch {
        size,
        descriptors,
        keep,
        targets,
        noise,
        timesteps,
    })
}

/// A batch of the trajectory-to-action module on the host.
pub(crate) struct ActionBatch {
    pub size: usize,
    pub tokens: Vec<f32>,
    pub states: Vec<f32>,
    pub actions: Vec<f32>,
    pub noise: Vec<f32>,
    pub timesteps: Vec<usize>,
}

/// The action module's batch of `windows`, each window's input displacements `[H_p, N, 3]`
/// from `predicted`, which holds every one of them (arranged into the N tokens here, after the
/// newest positions).
pub(crate) fn action_batch(
    episodes: &[NormEpisode],
    windows: &[Window],
    predicted: &std::collections::HashMap<Window, Vec<f32>>,
    config: &SkilHConfig,
    rng: &mut ChaCha8Rng,
) -> ActionBatch {
    let c = &config.skil;
    let (s, a) = (c.state_dim, c.action_dim);
    let size = windows.len();
    let (mut tokens, mut states, mut actions) = (Vec::new(), Vec::new(), Vec::new());
    for w in windows {
        let e = &episodes[w.episode];
        tokens.extend(tokens_of(
            &newest_positions(e, w.start, config),
            &predicted[w],
            config,
        ));
        for i in 0..c.obs_horizon {
            let f = e.frame(w.start, i);
            states.extend_from_slice(&e.states[f * s..(f + 1) * s]);
        }
        for i in 0..c.prediction_horizon {
            let f = e.frame(w.start, i);
            actions.extend_from_slice(&e.actions[f * a..(f + 1) * a]);
        }
    }
    let (noise, timesteps) = noise_and_steps(rng, size, c.prediction_horizon * a, config);
    ActionBatch {
        size,
        tokens,
        states,
        actions,
        noise,
        timesteps,
    }
}

/// The N trajectory tokens `[N, 3 + 3·H_p]` of keypoint positions `[N, 3]` and displacements
/// `[H_p, N, 3]`: keypoint i's token is its position, then its H_p displacements (as
/// [`crate::trajectory_tokens`] on tensors).
pub(crate) fn tokens_of(
    positions: &[f32],
    displacements: &[f32],
    config: &SkilHConfig,
) -> Vec<f32> {
    let (n, h) = (config.skil.num_keypoints, config.trajectory_horizon);
    let mut out = Vec::with_capacity(positions.len() + displacements.len());
    for k in 0..n {
        out.extend_from_slice(&positions[k * 3..k * 3 + 3]);
        for q in 0..h {
            let i = (q * n + k) * 3;
            out.extend_from_slice(&displacements[i..i + 3]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use skil_policy_skil::SkilPolicyConfig;

    fn config() -> SkilHConfig {
        let mut c = SkilHConfig::new(SkilPolicyConfig::cpu(2, 1, 1).with_horizons(2, 4, 2));
        c.trajectory_horizon = 2;
        c
    }

    #[test]
    fn unlifted_points_take_their_first_position_then_their_descriptor() {
        let c = config();
        let w = c.skil.token_dim();
        // 3 frames, 2 points; point 0 is lifted at frame 1, point 1 never.
        let mut descriptors = vec![0.0; 3 * 2 * w];
        for t in 0..3 {
            descriptors[(t * 2 + 1) * w + w - 3..(t * 2 + 2) * w].copy_from_slice(&[7.0, 8.0, 9.0]);
        }
        let nan = f32::NAN;
        let tracks = vec![
            nan, nan, nan, nan, nan, nan, // frame 0
            1.0, 2.0, 3.0, nan, nan, nan, // frame 1
            nan, nan, nan, nan, nan, nan, // frame 2: point 0 lost
        ];
        let e = SkilHEpisode::new("e", "human", &c, descriptors, tracks, None).expect("episode");
        assert_eq!(
            e.tracks,
            [
                1.0, 2.0, 3.0, 7.0, 8.0, 9.0, 1.0, 2.0, 3.0, 7.0, 8.0, 9.0, 1.0, 2.0, 3.0, 7.0,
                8.0, 9.0
            ]
        );
        assert!(!e.is_demonstration());
    }

    #[test]
    fn tokens_are_each_keypoints_trajectory_and_targets_follow_the_newest_frame() {
        let c = config();
        // [H_p = 2, N = 2, 3]: value = 10·q + 3·k + axis.
        let d: Vec<f32> = (0..2)
            .flat_map(|q| {
                (0..2).flat_map(move |k| (0..3).map(move |a| (10 * q + 3 * k + a) as f32))
            })
            .collect();
        let p = [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0];
        assert_eq!(
            tokens_of(&p, &d, &c),
            [
                -1.0, -2.0, -3.0, 0.0, 1.0, 2.0, 10.0, 11.0, 12.0, //
                -4.0, -5.0, -6.0, 3.0, 4.0, 5.0, 13.0, 14.0, 15.0
            ]
        );
        // 3 frames of 2 points; frame t holds t + 0.1·value.
        let tracks: Vec<f32> = (0..18)
            .map(|v| (v / 6) as f32 + 0.1 * (v % 6) as f32)
            .collect();
        // Window start −1: the newest observation is frame 0, the targets frames 1 and 2, each
        // minus frame 0.
        let expected: Vec<f32> = (0..12).map(|v| 1.0 + (v / 6) as f32).collect();
        let got = displacements_of(&tracks, 3, -1, &c);
        assert!(
            got.iter().zip(&expected).all(|(a, b)| (a - b).abs() < 1e-6),
            "{got:?}"
        );
        // At the end the last frame repeats: no motion.
        assert!(
            displacements_of(&tracks, 3, 1, &c)
                .iter()
                .all(|v| v.abs() < 1e-6)
        );
    }
}
