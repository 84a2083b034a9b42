//! What a resume checkpoint carries besides its tensors: the run's settings and loss
//! bookkeeping. It sits beside [`Checkpoint`](crate::Checkpoint), which stores it, so that
//! reading a checkpoint (inference does) needs nothing of the trainer.

use serde::{Deserialize, Serialize};
use skil_core::spec::TrainSpec;

use crate::PolicyError;

/// Training settings (the spec's `[policy.train]` plus the seed and run-length controls).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainSettings {
    /// Passes over the training windows.
    pub epochs: usize,
    /// Windows per optimiser step.
    pub batch_size: usize,
    /// Peak learning rate.
    pub lr: f64,
    /// AdamW decoupled weight decay.
    pub weight_decay: f64,
    /// Linear warm-up steps (capped at the total step count).
    pub warmup_steps: usize,
    /// Fraction of episodes held out for validation (at least one when > 0 and there are ≥ 2
    /// episodes; at least one episode always trains).
    pub validation_fraction: f64,
    /// Write the resume checkpoint every this many steps.
    pub checkpoint_every: usize,
    /// Compute the validation loss (and record the loss history) every this many steps.
    pub validate_every: usize,
    /// Seed of every random draw.
    pub seed: u64,
    /// Stop after this many steps even if the epochs are not done.
    pub max_steps: Option<usize>,
}

impl TrainSettings {
    /// Settings from a spec's `[policy.train]` table; `validate_every` is `checkpoint_every`.
    pub fn from_spec(spec: &TrainSpec, seed: u64) -> Self {
        Self {
            epochs: spec.epochs,
            batch_size: spec.batch_size,
            lr: spec.lr,
            weight_decay: spec.weight_decay,
            warmup_steps: spec.warmup_steps,
            validation_fraction: spec.validation_fraction,
            checkpoint_every: spec.checkpoint_every,
            validate_every: spec.checkpoint_every,
            seed,
            max_steps: None,
        }
    }

    /// Checks the settings; the error names the `[policy.train]` key.
    pub fn validate(&self) -> Result<(), PolicyError> {
        let fail = |field: &str, message: String| {
            Err(PolicyError::Config {
                field: format!("policy.train.{field}"),
                message,
            })
        };
        if self.epochs == 0 {
            return fail("epochs", "must be ≥ 1".into());
        }
        if self.batch_size == 0 {
            return fail("batch_size", "must be ≥ 1".into());
        }
        if self.checkpoint_every == 0 {
            return fail("checkpoint_every", "must be ≥ 1".into());
        }
        if self.validate_every == 0 {
            return fail("validate_every", "must be ≥ 1".into());
        }
        if !(self.lr.is_finite() && self.lr >= 0.0) {
            return fail("lr", format!("{} must be finite and ≥ 0", self.lr));
        }
        if !(0.0..1.0).contains(&self.validation_fraction) {
            return fail(
                "validation_fraction",
                format!("{} must be in [0, 1)", self.validation_fraction),
            );
        }
        Ok(())
    }
}

/// One point of the loss history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LossRecord {
    /// Optimiser steps done.
    pub step: usize,
    /// Mean training loss over the steps since the previous record.
    pub train_loss: f32,
    /// Validation loss of the EMA weights (absent without a validation split).
    pub val_loss: Option<f32>,
    /// Learning rate of the last step.
    pub lr: f64,
}

/// The training state a resume checkpoint carries besides the tensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// The settings of the run.
    pub settings: TrainSettings,
    /// Steps of the whole run.
    pub total_steps: usize,
    /// Lowest validation loss so far.
    pub best_val_loss: Option<f32>,
    /// Step of that loss.
    pub best_step: Option<usize>,
    /// Loss history.
    pub history: Vec<LossRecord>,
    /// Training losses since the last history record.
    pub pending_losses: Vec<f32>,
    /// Labels of the training episodes.
    pub train_episodes: Vec<String>,
    /// Labels of the validation episodes.
    pub val_episodes: Vec<String>,
}

impl TrainSettings {
    /// The run's warm-up and total steps for `steps_per_epoch`: `epochs × steps_per_epoch`, cut
    /// to `max_steps`. A run shortened that way keeps the full run's share of warm-up, so that
    /// its schedule still warms up and then decays to the end (a 200-step look at a spec with
    /// 500 warm-up steps would otherwise warm up for its whole length).
    pub fn schedule(&self, steps_per_epoch: usize) -> (usize, usize) {
        let full = self.epochs * steps_per_epoch;
        let total = self.max_steps.map_or(full, |m| full.min(m));
        let warmup = if total < full {
            (self.warmup_steps as u128 * total as u128 / full as u128) as usize
        } else {
            self.warmup_steps
        };
        (warmup.min(total), total)
    }
}

impl TrainState {
    /// Closes the record of `step`: the mean of the training losses since the previous record,
    /// with `val_loss` and `lr`. Pushes it onto the history and returns it.
    pub fn record(&mut self, step: usize, val_loss: Option<f32>, lr: f64) -> LossRecord {
        let n = self.pending_losses.len().max(1) as f64;
        let mean = self
            .pending_losses
            .iter()
            .map(|l| f64::from(*l))
            .sum::<f64>()
            / n;
        let record = LossRecord {
            step,
            train_loss: mean as f32,
            val_loss,
            lr,
        };
        self.history.push(record.clone());
        self.pending_losses.clear();
        record
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shortened_run_keeps_its_share_of_warm_up() {
        let spec: TrainSpec = toml::from_str("").expect("the defaults");
        let mut settings = TrainSettings::from_spec(&spec, 0);
        settings.epochs = 10;
        settings.warmup_steps = 500;
        // A full run of 4800 steps warms up for 500 of them.
        assert_eq!(settings.schedule(480), (500, 4800));
        // Cut to 480 steps, a tenth of the run, it warms up for a tenth as long.
        settings.max_steps = Some(480);
        assert_eq!(settings.schedule(480), (50, 480));
        // A run shorter than its warm-up warms up for all of it.
        settings.max_steps = None;
        assert_eq!(settings.schedule(20), (200, 200));
    }
}
