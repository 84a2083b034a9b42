//! Optimiser setup: AdamW and a cosine learning-rate schedule with linear warm-up.

use burn::config::Config;
use burn::lr_scheduler::{LrScheduler, LrSchedulerRecord};
use burn::optim::{AdamWConfig, ModuleOptimizer};
use serde::{Deserialize, Serialize};

use crate::NnError;

/// AdamW and learning-rate schedule settings; defaults are SKIL's / Diffusion Policy's
/// (lr 1e-4, weight decay 1e-6, betas (0.95, 0.999), ε 1e-8, 500 warm-up steps).
///
/// The optimiser is burn's [`AdamW`](burn::optim::AdamW), whose update is PyTorch's
/// `torch.optim.AdamW` (decoupled weight decay, Loshchilov & Hutter): per step
/// `θ ← θ·(1 − lr·λ)`, then `θ ← θ − lr · m̂ / (√v̂ + ε)` with the bias-corrected moments
/// `m̂ = m / (1 − β₁ᵗ)`, `v̂ = v / (1 − β₂ᵗ)`. The decay is applied to the parameters directly, not
/// added to the gradient, and is scaled by the current learning rate, as in PyTorch (the test
/// `adamw_matches_pytorch_update` checks six steps against a NumPy transcription). burn's
/// default ε is 1e-5; this configuration passes PyTorch's 1e-8.
#[derive(Config, Debug)]
pub struct OptimizerConfig {
    /// Peak learning rate.
    #[config(default = 1e-4)]
    pub lr: f64,
    /// Decoupled weight decay λ.
    #[config(default = 1e-6)]
    pub weight_decay: f32,
    /// β₁.
    #[config(default = 0.95)]
    pub beta_1: f32,
    /// β₂.
    #[config(default = 0.999)]
    pub beta_2: f32,
    /// ε.
    #[config(default = 1e-8)]
    pub epsilon: f32,
    /// Linear warm-up steps of the cosine schedule.
    #[config(default = 500)]
    pub warmup_steps: usize,
}

impl OptimizerConfig {
    /// burn's AdamW configuration with these settings.
    pub fn adamw(&self) -> AdamWConfig {
        AdamWConfig::new()
            .with_beta_1(self.beta_1)
            .with_beta_2(self.beta_2)
            .with_epsilon(self.epsilon)
            .with_weight_decay(self.weight_decay)
    }

    /// The AdamW optimiser for a whole module (step it with
    /// `optimizer.step(lr, module, GradientsParams::from_grads(loss.backward(), &module))`).
    pub fn init(&self) -> ModuleOptimizer {
        self.adamw().init()
    }

    /// The learning-rate schedule over `total_steps` optimiser steps.
    pub fn schedule(&self, total_steps: usize) -> Result<CosineWarmup, NnError> {
        CosineWarmup::new(self.lr, self.warmup_steps, total_steps)
    }
}

/// Cosine learning-rate schedule with linear warm-up, as diffusers'
/// `get_cosine_schedule_with_warmup` (half a cosine period):
/// `lr(s) = base · s / max(1, W)` for `s < W`, else
/// `base · max(0, ½(1 + cos(π · 2c · p)))` with `p = (s − W) / max(1, S − W)` and `c` = 0.5.
///
/// Step `s` is the index of the optimiser step (0 first), so the first step runs with lr 0,
/// as PyTorch's `LambdaLR`. As a burn [`LrScheduler`], each `step()` returns `lr(s)` and then
/// advances `s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CosineWarmup {
    /// Peak learning rate.
    pub base_lr: f64,
    /// Warm-up steps W.
    pub warmup_steps: usize,
    /// Total steps S.
    pub total_steps: usize,
    /// Cosine periods over the decay (0.5: from the peak down to 0).
    pub num_cycles: f64,
    /// The next step's index.
    pub step: usize,
}

impl CosineWarmup {
    /// The schedule at step 0; fails on a non-finite or negative learning rate or
    /// `warmup_steps > total_steps`.
    pub fn new(base_lr: f64, warmup_steps: usize, total_steps: usize) -> Result<Self, NnError> {
        if !(base_lr.is_finite() && base_lr >= 0.0) {
            return Err(NnError::Config(format!(
                "learning rate {base_lr} must be finite and non-negative"
            )));
        }
        if warmup_steps > total_steps {
            return Err(NnError::Config(format!(
                "warmup_steps {warmup_steps} exceed total_steps {total_steps}"
            )));
        }
        Ok(Self {
            base_lr,
            warmup_steps,
            total_steps,
            num_cycles: 0.5,
            step: 0,
        })
    }

    /// The multiplier of the base rate at `step`.
    pub fn factor(&self, step: usize) -> f64 {
        if step < self.warmup_steps {
            return step as f64 / self.warmup_steps.max(1) as f64;
        }
        let progress = (step - self.warmup_steps) as f64
            / (self.total_steps.saturating_sub(self.warmup_steps)).max(1) as f64;
        let c = 0.5 * (1.0 + (std::f64::consts::PI * self.num_cycles * 2.0 * progress).cos());
        c.max(0.0)
    }

    /// The learning rate at `step`.
    pub fn lr_at(&self, step: usize) -> f64 {
        self.base_lr * self.factor(step)
    }
}

impl LrScheduler for CosineWarmup {
    fn step(&mut self) -> f64 {
        let lr = self.lr_at(self.step);
        self.step += 1;
        lr
    }

    fn to_record(&self) -> LrSchedulerRecord {
        LrSchedulerRecord::new().with_scalar("step", self.step)
    }

    fn load_record(&mut self, record: LrSchedulerRecord) {
        if let Some(step) = record.scalar::<usize>("step") {
            self.step = step;
        }
    }
}
