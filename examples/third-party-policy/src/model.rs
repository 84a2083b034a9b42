//! The k-nearest-neighbour regressor from a robot state to a chunk of actions.

use anyhow::{bail, ensure};
use serde::{Deserialize, Serialize};
use skil_pipeline::TrainableEpisode;

/// Stored states (standardised) and the action chunks that followed them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KnnModel {
    /// Neighbours averaged.
    pub k: usize,
    /// Actions per chunk T_a.
    pub action_horizon: usize,
    /// State dimension S.
    pub state_dim: usize,
    /// Action dimension A.
    pub action_dim: usize,
    /// Per-dimension mean of the training states.
    pub mean: Vec<f32>,
    /// Per-dimension 1 / standard deviation (1 for constant dimensions).
    pub inv_std: Vec<f32>,
    /// Standardised states `[M, S]`.
    pub states: Vec<f32>,
    /// Action chunks `[M, T_a · A]`.
    pub chunks: Vec<f32>,
}

impl KnnModel {
    /// Fits the model to every frame of `episodes`.
    pub fn fit(
        episodes: &[TrainableEpisode],
        k: usize,
        action_horizon: usize,
        state_dim: usize,
        action_dim: usize,
    ) -> anyhow::Result<Self> {
        ensure!(k >= 1, "k must be ≥ 1");
        ensure!(action_horizon >= 1, "action_horizon must be ≥ 1");
        let (mut states, mut chunks) = (Vec::new(), Vec::new());
        for e in episodes {
            ensure!(
                e.states.len() == e.frames * state_dim && e.actions.len() == e.frames * action_dim,
                "{}: {} frames with {} state and {} action values (state dimension {state_dim}, \
                 action dimension {action_dim})",
                e.label,
                e.frames,
                e.states.len(),
                e.actions.len()
            );
            for t in 0..e.frames {
                states.extend_from_slice(&e.states[t * state_dim..(t + 1) * state_dim]);
                chunks.extend(chunk_at(e, t, action_horizon, action_dim));
            }
        }
        let m = states.len() / state_dim.max(1);
        if m == 0 {
            bail!("no training frames to fit the knn policy on");
        }
        let mut mean = vec![0.0f64; state_dim];
        for s in states.chunks_exact(state_dim) {
            for (acc, v) in mean.iter_mut().zip(s) {
                *acc += f64::from(*v) / m as f64;
            }
        }
        let mut var = vec![0.0f64; state_dim];
        for s in states.chunks_exact(state_dim) {
            for ((acc, v), mu) in var.iter_mut().zip(s).zip(&mean) {
                *acc += (f64::from(*v) - mu).powi(2) / m as f64;
            }
        }
        let mean: Vec<f32> = mean.iter().map(|v| *v as f32).collect();
        let inv_std: Vec<f32> = var
            .iter()
            .map(|v| {
                if v.sqrt() > 1e-6 {
                    (1.0 / v.sqrt()) as f32
                } else {
                    1.0
                }
            })
            .collect();
        let mut model = Self {
            k,
            action_horizon,
            state_dim,
            action_dim,
            mean,
            inv_std,
            states,
            chunks,
        };
        let standardised: Vec<f32> = model
            .states
            .chunks_exact(state_dim)
            .flat_map(|s| model.standardise(s))
            .collect();
        model.states = standardised;
        Ok(model)
    }

    /// Fails when the buffers do not fit the dimensions.
    pub fn check(&self) -> anyhow::Result<()> {
        let m = self.states.len() / self.state_dim.max(1);
        ensure!(
            self.k >= 1
                && self.state_dim >= 1
                && self.action_dim >= 1
                && self.action_horizon >= 1
                && m >= 1,
            "k, dimensions, horizon and stored states must all be ≥ 1"
        );
        ensure!(
            self.mean.len() == self.state_dim
                && self.inv_std.len() == self.state_dim
                && self.states.len() == m * self.state_dim
                && self.chunks.len() == m * self.action_horizon * self.action_dim,
            "buffer lengths do not fit {m} states of dimension {} and chunks of {} × {}",
            self.state_dim,
            self.action_horizon,
            self.action_dim
        );
        Ok(())
    }

    fn standardise(&self, state: &[f32]) -> Vec<f32> {
        state
            .iter()
            .zip(&self.mean)
            .zip(&self.inv_std)
            .map(|((v, m), s)| (v - m) * s)
            .collect()
    }

    /// The mean chunk (`T_a · A` values) of the `k` stored states nearest to `state`.
    pub fn predict(&self, state: &[f32]) -> anyhow::Result<Vec<f32>> {
        ensure!(
            state.len() == self.state_dim,
            "robot state of {} values, the policy was fitted on {}",
            state.len(),
            self.state_dim
        );
        let q = self.standardise(state);
        let mut dist: Vec<(f32, usize)> = self
            .states
            .chunks_exact(self.state_dim)
            .enumerate()
            .map(|(i, s)| (s.iter().zip(&q).map(|(a, b)| (a - b) * (a - b)).sum(), i))
            .collect();
        let k = self.k.min(dist.len());
        dist.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let len = self.action_horizon * self.action_dim;
        let mut out = vec![0.0f32; len];
        for &(_, i) in &dist[..k] {
            for (o, v) in out.iter_mut().zip(&self.chunks[i * len..(i + 1) * len]) {
                *o += v / k as f32;
            }
        }
        Ok(out)
    }

    /// Mean squared error of the predicted chunks on every frame of `episodes`.
    pub fn mse(&self, episodes: &[TrainableEpisode]) -> anyhow::Result<f64> {
        let (mut sum, mut n) = (0.0f64, 0usize);
        for e in episodes {
            for t in 0..e.frames {
                let s = &e.states[t * self.state_dim..(t + 1) * self.state_dim];
                let got = self.predict(s)?;
                let want = chunk_at(e, t, self.action_horizon, self.action_dim);
                for (g, w) in got.iter().zip(&want) {
                    sum += f64::from(g - w).powi(2);
                    n += 1;
                }
            }
        }
        Ok(sum / n.max(1) as f64)
    }
}

/// The actions `a_t … a_{t+T_a−1}` of `e`, the last action repeated past the episode's end.
fn chunk_at(e: &TrainableEpisode, t: usize, action_horizon: usize, action_dim: usize) -> Vec<f32> {
    (0..action_horizon)
        .flat_map(|j| {
            let u = (t + j).min(e.frames - 1);
            e.actions[u * action_dim..(u + 1) * action_dim]
                .iter()
                .copied()
        })
        .collect()
}
