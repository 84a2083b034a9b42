//! Training: padded windows from the training episodes, 20 % keypoint-token dropout, AdamW with
//! a cosine schedule and warm-up, EMA, validation on held-out episodes, the best-validation EMA
//! checkpoint, atomic resume checkpoints every K steps, and exact resumption.
//!
//! Reproducibility: every random draw of step `s` (DDPM steps, noise, token masks, the encoder's
//! dropout) comes from generators seeded by `(seed, s)`, the order of windows in epoch `e` from
//! `(seed, e)`, the validation draws from `(seed)` alone. The training state after step `s` is
//! therefore the weights, the EMA, the optimiser moments and the loss bookkeeping, all of which
//! a resume checkpoint stores, and a resumed run computes the same steps as an uninterrupted one.
//!
//! A step's gradient is computed in parts, one per core ([`TrainOptions::parts`],
//! [`skil_nn::parallel`]). The draws are made for the whole batch and each part takes its rows,
//! so the number of parts changes an update only by the order of float additions: a run resumed
//! with the same number computes exactly the same steps, with another one the same to rounding.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::Module;
use burn::tensor::{Bytes, Device};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use skil_nn::parallel::{batch_parts, parallel_gradients, resolve_parts};
use skil_nn::params::export_params;
use skil_nn::{CosineWarmup, DdpmSchedule, DropoutStream, Ema, OptimizerConfig};

use crate::checkpoint::{CHECKPOINT_FORMAT, CHECKPOINT_VERSION, Checkpoint, CheckpointMeta};
use crate::data::{NormEpisode, Window, assemble, windows};
use crate::metrics::{METRICS, MetricsLog};
use crate::train_state::{LossRecord, TrainSettings, TrainState};
use crate::{PolicyError, PolicyNormalizer, SkilModel, SkilPolicyConfig, TrainEpisode};

/// File name of the resume checkpoint in the output folder.
pub const LAST_CHECKPOINT: &str = "last.safetensors";
/// File name of the best-validation EMA checkpoint in the output folder.
pub const BEST_CHECKPOINT: &str = "best.safetensors";
/// File name of the loss-curve picture in the output folder.
pub const LOSS_CURVE: &str = "loss.png";

/// What the progress callback sees after every step.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Steps done.
    pub step: usize,
    /// Steps of the whole run.
    pub total_steps: usize,
    /// Epoch of the step (0-based).
    pub epoch: usize,
    /// Training loss of the step.
    pub loss: f32,
    /// Learning rate of the step.
    pub lr: f64,
    /// Training windows per second in this process so far.
    pub samples_per_sec: f64,
    /// Validation loss, when computed after this step.
    pub val_loss: Option<f32>,
}

/// How to run [`train`].
pub struct TrainOptions<'a> {
    /// Folder of the checkpoints and the loss curve.
    pub out_dir: PathBuf,
    /// Continue from `out_dir/last.safetensors` (an error when it is missing or made with other
    /// settings).
    pub resume: bool,
    /// Stop (after writing the resume checkpoint) once this many steps are done, as if killed.
    pub stop_after: Option<usize>,
    /// Hash of the task spec, recorded in the checkpoints.
    pub spec_hash: Option<String>,
    /// Called after every step.
    pub progress: Option<&'a mut dyn FnMut(&Progress)>,
    /// Write the loss-curve PNG (at every resume checkpoint and at the end).
    pub loss_curve: bool,
    /// Where the network trains (`[policy.params] device`; default the CPU). Not a training
    /// setting: a run resumes on any device.
    pub device: Device,
    /// Parts each batch's gradient is computed in, one thread and model copy each
    /// ([`skil_nn::parallel`]); `None`: [`skil_nn::parallel::default_parts`] on the CPU, 1 on
    /// other devices. Not a training setting either: the parts draw the whole batch's random
    /// values, so a step's update is the same in any number of parts up to float rounding, and
    /// a run may resume with another number.
    pub parts: Option<usize>,
}

impl TrainOptions<'_> {
    /// Defaults: no resume, no early stop, no spec hash, no callback, a loss curve.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            out_dir: out_dir.into(),
            resume: false,
            stop_after: None,
            spec_hash: None,
            progress: None,
            loss_curve: true,
            device: Device::flex(),
            parts: None,
        }
    }
}

/// What a training run did.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainReport {
    /// Steps done (over all runs of a resumed training).
    pub steps: usize,
    /// Steps of the whole run.
    pub total_steps: usize,
    /// Whether it stopped at `stop_after` before the end.
    pub stopped_early: bool,
    /// Training loss of the last step.
    pub last_loss: f32,
    /// Lowest validation loss and its step.
    pub best_val: Option<(f32, usize)>,
    /// Loss history.
    pub history: Vec<LossRecord>,
    /// The resume checkpoint.
    pub last_checkpoint: PathBuf,
    /// The best-validation (or, without validation episodes, final) EMA checkpoint; `None`
    /// when stopped early before any validation.
    pub best_checkpoint: Option<PathBuf>,
    /// Training episodes' labels.
    pub train_episodes: Vec<String>,
    /// Validation episodes' labels.
    pub val_episodes: Vec<String>,
}

const STREAM_SPLIT: u64 = 1;
const STREAM_INIT: u64 = 2;
const STREAM_EPOCH: u64 = 3;
const STREAM_STEP: u64 = 4;
const STREAM_DROPOUT: u64 = 5;
const STREAM_VAL: u64 = 6;

/// A 64-bit seed for `(seed, stream, index)` (SplitMix64's finaliser over a combination).
pub fn mix(seed: u64, stream: u64, index: u64) -> u64 {
    skil_core::rng::mix64(
        seed ^ stream.wrapping_mul(skil_core::rng::GOLDEN_GAMMA)
            ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03).rotate_left(17),
    )
}

/// Episode indices `(training, validation)`: the validation split is a seeded choice of
/// round(fraction · E) episodes, at least 1 when fraction > 0 and E ≥ 2, at most E − 1.
pub fn split(count: usize, fraction: f64, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let mut idx: Vec<usize> = (0..count).collect();
    let n_val = if count < 2 || fraction <= 0.0 {
        0
    } else {
        ((fraction * count as f64).round() as usize).clamp(1, count - 1)
    };
    idx.shuffle(&mut ChaCha8Rng::seed_from_u64(mix(seed, STREAM_SPLIT, 0)));
    let mut val = idx[..n_val].to_vec();
    let mut train = idx[n_val..].to_vec();
    val.sort_unstable();
    train.sort_unstable();
    (train, val)
}

struct Run<'a> {
    config: &'a SkilPolicyConfig,
    settings: &'a TrainSettings,
    schedule: DdpmSchedule,
    episodes: Vec<NormEpisode>,
    normalizer: PolicyNormalizer,
    spec_hash: Option<String>,
    /// The device of the network without autodiff (validation runs there).
    device: Device,
}

impl Run<'_> {
    fn meta(&self, step: usize, ema_step: usize, train: Option<TrainState>) -> CheckpointMeta {
        CheckpointMeta {
            format: CHECKPOINT_FORMAT.into(),
            version: CHECKPOINT_VERSION,
            config: self.config.clone(),
            normalizer: self.normalizer.clone(),
            spec_hash: self.spec_hash.clone(),
            step,
            ema_step,
            train,
        }
    }

    /// Mean validation loss of `model` (inner backend, no dropout) over `val` windows with
    /// fixed draws.
    fn validation_loss(
        &self,
        model: &SkilModel,
        val: &[Window],
        step: usize,
    ) -> Result<f32, PolicyError> {
        let device = self.device.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(mix(self.settings.seed, STREAM_VAL, 0));
        let mut sum = 0.0f64;
        for chunk in val.chunks(self.settings.batch_size) {
            let host = assemble(
                &self.episodes,
                &self.normalizer,
                chunk,
                self.config,
                step,
                &mut rng,
                false,
            )?;
            let b = host.upload(self.config, &device);
            let loss = model
                .loss(
                    &self.schedule,
                    b.descriptors,
                    b.states,
                    None,
                    b.actions,
                    b.noise,
                    &host.timesteps,
                    None,
                )?
                .into_scalar::<f32>();
            if !loss.is_finite() {
                return Err(self.loss_error(step, "validation", loss, chunk));
            }
            sum += f64::from(loss) * chunk.len() as f64;
        }
        Ok((sum / val.len() as f64) as f32)
    }

    fn loss_error(&self, step: usize, what: &str, loss: f32, batch: &[Window]) -> PolicyError {
        PolicyError::NonFiniteLoss {
            step,
            what: what.into(),
            loss,
            windows: batch
                .iter()
                .map(|w| (self.episodes[w.episode].label.clone(), w.start))
                .collect(),
        }
    }
}

/// Trains the SKIL policy on `episodes` and writes `last.safetensors` (resume checkpoint, every
/// `checkpoint_every` steps and at the end), `best.safetensors` (EMA weights with the lowest
/// validation loss; the final EMA weights when there is no validation split) and `loss.png`
/// into `options.out_dir`.
///
/// Fails before training on inconsistent dimensions or settings (naming the episode, array or
/// field), and during training on a non-finite value in a batch (naming the step, episode,
/// frame and array) or a non-finite loss (naming the step and the batch's windows).
pub fn train(
    config: &SkilPolicyConfig,
    settings: &TrainSettings,
    episodes: &[TrainEpisode],
    mut options: TrainOptions<'_>,
) -> Result<TrainReport, PolicyError> {
    config.validate()?;
    settings.validate()?;
    if episodes.is_empty() {
        return Err(PolicyError::shape("training episodes", "at least 1", 0));
    }
    for e in episodes {
        e.check(config)?;
    }
    let (train_idx, val_idx) = split(episodes.len(), settings.validation_fraction, settings.seed);
    let train_refs: Vec<&TrainEpisode> = train_idx.iter().map(|i| &episodes[*i]).collect();
    let normalizer = PolicyNormalizer::fit(&train_refs, config);
    let labels = |idx: &[usize]| -> Vec<String> {
        idx.iter()
            .map(|i| episodes[*i].label().to_string())
            .collect()
    };
    let mut run = Run {
        config,
        settings,
        schedule: config.schedule_config().init()?,
        episodes: Vec::new(),
        normalizer,
        spec_hash: options.spec_hash.clone(),
        device: options.device.clone(),
    };

    let out = options.out_dir.clone();
    std::fs::create_dir_all(&out).map_err(|e| PolicyError::io(&out, e))?;
    // Partial checkpoints of a killed run go before anything is read or written here.
    skil_dataset::remove_stale_temporaries(&out).map_err(|e| PolicyError::io(&out, e))?;
    let last_path = out.join(LAST_CHECKPOINT);
    let best_path = out.join(BEST_CHECKPOINT);

    let parts = resolve_parts(options.parts, &options.device, settings.batch_size)?;
    let device = options.device.clone().autodiff();
    let optim_config = OptimizerConfig::new()
        .with_lr(settings.lr)
        .with_weight_decay(settings.weight_decay as f32);

    // Fresh or resumed state.
    let mut model;
    let mut ema;
    let mut optim = optim_config.init();
    let mut state;
    let mut step;
    if options.resume {
        let ckpt = Checkpoint::read(&last_path)?;
        ckpt.expect_config(config)?;
        let train_state = ckpt
            .meta
            .train
            .clone()
            .ok_or_else(|| PolicyError::Checkpoint {
                path: last_path.clone(),
                message: "not a resume checkpoint (no training state)".into(),
            })?;
        if let Some((field, ours, theirs)) = first_difference(settings, &train_state.settings) {
            return Err(PolicyError::Mismatch {
                path: last_path,
                field: format!("policy.train.{field}"),
                expected: ours,
                found: theirs,
            });
        }
        if train_state.train_episodes != labels(&train_idx)
            || train_state.val_episodes != labels(&val_idx)
        {
            return Err(PolicyError::Mismatch {
                path: last_path,
                field: "episodes".into(),
                expected: format!("train {:?}, val {:?}", labels(&train_idx), labels(&val_idx)),
                found: format!(
                    "train {:?}, val {:?}",
                    train_state.train_episodes, train_state.val_episodes
                ),
            });
        }
        let weights = ckpt.model.as_ref().ok_or_else(|| PolicyError::Checkpoint {
            path: last_path.clone(),
            message: "no `model.*` training weights".into(),
        })?;
        model = ckpt.load_weights(weights, "model.", &device)?;
        ema = Ema::resume(ckpt.ema_model(&device)?, ckpt.meta.ema_step);
        let bytes = ckpt
            .optimizer
            .clone()
            .ok_or_else(|| PolicyError::Checkpoint {
                path: last_path.clone(),
                message: "no `optimizer` state".into(),
            })?;
        optim = optim
            .from_bytes(Bytes::from_bytes_vec(bytes))
            .map_err(|e| PolicyError::Checkpoint {
                path: last_path.clone(),
                message: format!("optimizer state: {e:?}"),
            })?;
        run.normalizer = ckpt.meta.normalizer.clone();
        step = ckpt.meta.step;
        state = train_state;
    } else {
        model = SkilModel::init(config, &device, mix(settings.seed, STREAM_INIT, 0))?;
        ema = Ema::new(model.clone());
        step = 0;
        state = TrainState {
            settings: settings.clone(),
            total_steps: 0,
            best_val_loss: None,
            best_step: None,
            history: Vec::new(),
            pending_losses: Vec::new(),
            train_episodes: labels(&train_idx),
            val_episodes: labels(&val_idx),
        };
    }
    run.episodes = episodes
        .iter()
        .map(|e| NormEpisode::new(e, &run.normalizer, config))
        .collect();
    let train_windows = windows(&run.episodes, &train_idx, config);
    let val_windows = windows(&run.episodes, &val_idx, config);
    if train_windows.is_empty() {
        return Err(PolicyError::shape(
            "training episodes",
            format!(
                "at least one episode of ≥ {} frames (T_p − T_a + 1)",
                config.prediction_horizon - config.action_horizon + 1
            ),
            "none",
        ));
    }
    let steps_per_epoch = train_windows.len().div_ceil(settings.batch_size);
    let (warmup, total) = settings.schedule(steps_per_epoch);
    if options.resume && state.total_steps != total {
        return Err(PolicyError::Mismatch {
            path: last_path,
            field: "total_steps".into(),
            expected: total.to_string(),
            found: state.total_steps.to_string(),
        });
    }
    state.total_steps = total;
    let lr_schedule = CosineWarmup::new(settings.lr, warmup, total)?;

    let write_last = |run: &Run,
                      model: &SkilModel,
                      ema: &Ema<SkilModel>,
                      optim_bytes: &[u8],
                      state: &TrainState,
                      step: usize| {
        Checkpoint::write(
            &last_path,
            &run.meta(step, ema.step(), Some(state.clone())),
            &export_params(ema.model())?,
            Some(&export_params(model)?),
            Some(optim_bytes),
        )
    };
    // The EMA weights alone, for inference.
    let write_best = |run: &Run, ema: &Ema<SkilModel>, step: usize| {
        Checkpoint::write(
            &best_path,
            &run.meta(step, ema.step(), None),
            &export_params(ema.model())?,
            None,
            None,
        )
    };
    let optim_bytes = |optim: &burn::optim::ModuleOptimizer| -> Result<Vec<u8>, PolicyError> {
        optim
            .into_bytes()
            .map(|b| b.to_vec())
            .map_err(|e| PolicyError::Checkpoint {
                path: out.join(LAST_CHECKPOINT),
                message: format!("optimizer state: {e:?}"),
            })
    };

    let mut metrics = MetricsLog::start(&out.join(METRICS), &state.history)?;
    let started = Instant::now();
    let first_step = step;
    let mut order: Option<(usize, Vec<usize>)> = None;
    let mut last_loss = f32::NAN;
    let mut stopped_early = false;
    while step < total {
        let epoch = step / steps_per_epoch;
        if order.as_ref().is_none_or(|(e, _)| *e != epoch) {
            let mut perm: Vec<usize> = (0..train_windows.len()).collect();
            perm.shuffle(&mut ChaCha8Rng::seed_from_u64(mix(
                settings.seed,
                STREAM_EPOCH,
                epoch as u64,
            )));
            order = Some((epoch, perm));
        }
        let perm = &order.as_ref().map(|(_, p)| p).expect("epoch order");
        let pos = (step % steps_per_epoch) * settings.batch_size;
        let batch: Vec<Window> = perm[pos..(pos + settings.batch_size).min(perm.len())]
            .iter()
            .map(|i| train_windows[*i])
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(mix(settings.seed, STREAM_STEP, step as u64));
        let host = assemble(
            &run.episodes,
            &run.normalizer,
            &batch,
            config,
            step,
            &mut rng,
            true,
        )?;
        let b = host.upload(config, &device);
        // The step's dropout masks come from (seed, step) alone, so a resumed run draws the
        // masks of an uninterrupted one and nothing else in the process can change them; each
        // part of the batch draws its rows of the whole batch's masks, as it takes its rows of
        // the batch's noise, steps and token masks, so the update does not depend on `parts`.
        let dropout_seed = mix(settings.seed, STREAM_DROPOUT, step as u64);
        let (grads, value) = parallel_gradients(
            &model,
            &device,
            batch.len(),
            &batch_parts(batch.len(), parts),
            |m: &SkilModel, rows: Range<usize>| {
                let mut dropout =
                    DropoutStream::rows(dropout_seed, rows.start, rows.len(), batch.len())?;
                let part = b.part(rows.clone(), config.obs_horizon);
                m.loss(
                    &run.schedule,
                    part.descriptors,
                    part.states,
                    part.keep,
                    part.actions,
                    part.noise,
                    &host.timesteps[rows],
                    Some(&mut dropout),
                )
            },
        )?;
        if !value.is_finite() {
            return Err(run.loss_error(step, "training", value, &batch));
        }
        let lr = lr_schedule.lr_at(step);
        model = optim.step(lr, model, grads);
        ema.update(&model)?;
        step += 1;
        last_loss = value;
        state.pending_losses.push(value);

        let mut val_loss = None;
        if step.is_multiple_of(settings.validate_every) || step == total {
            if !val_windows.is_empty() {
                let v = run.validation_loss(&ema.model().valid(), &val_windows, step)?;
                val_loss = Some(v);
                if state.best_val_loss.is_none_or(|b| v < b) {
                    state.best_val_loss = Some(v);
                    state.best_step = Some(step);
                    write_best(&run, &ema, step)?;
                }
            }
            metrics.append(&state.record(step, val_loss, lr))?;
        }
        let stop = options.stop_after.is_some_and(|k| step >= k) && step < total;
        if step.is_multiple_of(settings.checkpoint_every) || step == total || stop {
            write_last(&run, &model, &ema, &optim_bytes(&optim)?, &state, step)?;
            // The picture follows the checkpoints, so a running training can be looked at.
            if options.loss_curve {
                crate::plot::write_loss_curve(&out.join(LOSS_CURVE), &state.history)?;
            }
        }
        if let Some(cb) = options.progress.as_mut() {
            let secs = started.elapsed().as_secs_f64().max(1e-9);
            let done: usize = (step - first_step) * settings.batch_size;
            cb(&Progress {
                step,
                total_steps: total,
                epoch,
                loss: value,
                lr,
                samples_per_sec: done as f64 / secs,
                val_loss,
            });
        }
        if stop {
            stopped_early = true;
            break;
        }
    }
    if !stopped_early && val_windows.is_empty() {
        write_best(&run, &ema, step)?;
    }
    Ok(TrainReport {
        steps: step,
        total_steps: total,
        stopped_early,
        last_loss,
        best_val: state.best_val_loss.zip(state.best_step),
        history: state.history,
        last_checkpoint: out.join(LAST_CHECKPOINT),
        best_checkpoint: best_path_if_exists(&best_path),
        train_episodes: state.train_episodes,
        val_episodes: state.val_episodes,
    })
}

fn best_path_if_exists(p: &Path) -> Option<PathBuf> {
    p.exists().then(|| p.to_path_buf())
}

/// The first setting in which two runs differ, as `(name, a's, b's)` (resume checks).
pub fn first_difference(a: &TrainSettings, b: &TrainSettings) -> Option<(String, String, String)> {
    let a = serde_json::to_value(a).ok()?;
    let b = serde_json::to_value(b).ok()?;
    let (a, b) = (a.as_object()?, b.as_object()?);
    a.iter().find(|(k, v)| b.get(*k) != Some(v)).map(|(k, v)| {
        (
            k.clone(),
            v.to_string(),
            b.get(k).map_or("missing".into(), |x| x.to_string()),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_is_seeded_and_keeps_one_training_episode() {
        let (t, v) = split(10, 0.2, 5);
        assert_eq!((t.len(), v.len()), (8, 2));
        assert_eq!(split(10, 0.2, 5), (t, v));
        assert_eq!(split(2, 0.9, 1).0.len(), 1);
        assert_eq!(split(1, 0.5, 1).1.len(), 0);
        assert_eq!(split(5, 0.0, 1).1.len(), 0);
        assert_ne!(mix(1, 2, 3), mix(1, 2, 4));
    }
}
