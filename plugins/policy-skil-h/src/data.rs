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

/// The normalisers saved with a SKIL-H checkpoint: SKIL's (descriptor positions, state,
/// action; fitted on the training demonstrations) and the trajectory positions per axis
/// (fitted on every training episode's tracks, robot and human).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkilHNormalizer {
    /// SKIL's normaliser.
    pub policy: PolicyNormalizer,
    /// Keypoint trajectory positions, 3 axes shared by all keypoints.
    pub trajectory: MinMaxNormalizer,
}

impl SkilHNormalizer {
    /// Fits on the training split: `demonstrations` for SKIL's part, `all` (demonstrations and
    /// videos) for the trajectories.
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
        let positions: Vec<f32> = all.iter().flat_map(|e| e.tracks.iter().copied()).collect();
        Ok(Self {
            policy: PolicyNormalizer::fit(&refs, &config.skil),
            trajectory: MinMaxNormalizer::fit_flat(&positions, 3)?,
        })
    }
}

/// An episode's arrays normalised for training.
pub(crate) struct NormEpisode {
    pub label: String,
    pub frames: usize,
    pub descriptors: Vec<f32>,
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
        let tracks = norm.trajectory.normalize(&e.tracks)?;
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
        (start + i as i64).clamp(0, self.frames as i64 - 1) as usize
    }
}

/// A training window: its episode and its first observation frame (negative when padded).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) struct Window {
    pub episode: usize,
    pub start: i64,
}

/// SKIL's windows of `episodes` (indices into `all`): starts from −(T_o − 1) to
/// T − T_p + T_a − 1, as Diffusion Policy pads.
pub(crate) fn windows(
    all: &[NormEpisode],
    episodes: &[usize],
    config: &SkilHConfig,
) -> Vec<Window> {
    let c = &config.skil;
    let mut out = Vec::new();
    for &e in episodes {
        let first = -(c.obs_horizon as i64 - 1);
        let last = all[e].frames as i64 - c.prediction_horizon as i64 + c.action_horizon as i64 - 1;
        out.extend((first..=last).map(|start| Window { episode: e, start }));
    }
    out
}

/// The normalised positions `[H_p, N, 3]` of the H_p frames after the window's newest
/// observation frame (the trajectory module's target, the action module's input).
pub(crate) fn future_positions(e: &NormEpisode, start: i64, config: &SkilHConfig) -> Vec<f32> {
    let nv = config.skil.num_keypoints * 3;
    let newest = start + config.skil.obs_horizon as i64 - 1;
    let mut out = Vec::with_capacity(config.trajectory_len());
    for q in 1..=config.trajectory_horizon {
        let f = e.frame(newest, q);
        out.extend_from_slice(&e.tracks[f * nv..(f + 1) * nv]);
    }
    out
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
    config: &SkilHConfig,
    rng: &mut ChaCha8Rng,
    training: bool,
) -> TrajectoryBatch {
    let c = &config.skil;
    let size = windows.len();
    let mut descriptors = Vec::new();
    let mut targets = Vec::new();
    for w in windows {
        let e = &episodes[w.episode];
        descriptors.extend(window_descriptors(e, w.start, config));
        targets.extend(future_positions(e, w.start, config));
    }
    let drop = c.dropped_tokens();
    let keep = (training && drop > 0)
        .then(|| keep_masks(rng, size * c.obs_horizon, c.num_keypoints, drop));
    let (noise, timesteps) = noise_and_steps(rng, size, config.trajectory_len(), config);
    TrajectoryBatch {
        size,
        descriptors,
        keep,
        targets,
        noise,
        timesteps,
    }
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

/// The action module's batch of `windows`, each window's input trajectory `[H_p, N, 3]` from
/// `trajectory` (arranged into the N tokens here).
pub(crate) fn action_batch(
    episodes: &[NormEpisode],
    windows: &[Window],
    trajectory: &dyn Fn(&Window) -> Vec<f32>,
    config: &SkilHConfig,
    rng: &mut ChaCha8Rng,
) -> ActionBatch {
    let c = &config.skil;
    let (s, a) = (c.state_dim, c.action_dim);
    let size = windows.len();
    let (mut tokens, mut states, mut actions) = (Vec::new(), Vec::new(), Vec::new());
    for w in windows {
        let e = &episodes[w.episode];
        tokens.extend(tokens_of(&trajectory(w), config));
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

/// The N trajectory tokens `[N, 3·H_p]` of positions `[H_p, N, 3]` (as
/// [`crate::trajectory_tokens`] on tensors).
pub(crate) fn tokens_of(positions: &[f32], config: &SkilHConfig) -> Vec<f32> {
    let (n, h) = (config.skil.num_keypoints, config.trajectory_horizon);
    let mut out = Vec::with_capacity(positions.len());
    for k in 0..n {
        for q in 0..h {
            let i = (q * n + k) * 3;
            out.extend_from_slice(&positions[i..i + 3]);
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
        let positions: Vec<f32> = (0..2)
            .flat_map(|q| {
                (0..2).flat_map(move |k| (0..3).map(move |a| (10 * q + 3 * k + a) as f32))
            })
            .collect();
        assert_eq!(
            tokens_of(&positions, &c),
            [
                0.0, 1.0, 2.0, 10.0, 11.0, 12.0, 3.0, 4.0, 5.0, 13.0, 14.0, 15.0
            ]
        );
        let e = NormEpisode {
            label: "e".into(),
            frames: 3,
            descriptors: vec![0.0; 3 * 2 * c.skil.token_dim()],
            tracks: (0..18).map(|v| v as f32).collect(),
            states: Vec::new(),
            actions: Vec::new(),
        };
        // Window start −1: the newest observation is frame 0, the targets frames 1 and 2.
        assert_eq!(
            future_positions(&e, -1, &c),
            (6..18).map(|v| v as f32).collect::<Vec<_>>()
        );
        // At the end the last frame repeats.
        assert_eq!(
            future_positions(&e, 1, &c)[..6],
            future_positions(&e, 1, &c)[6..]
        );
    }
}
