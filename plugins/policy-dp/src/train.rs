//! Training: the episodes' frames resized once, padded windows, random crops, AdamW with a
//! cosine schedule and warm-up, EMA, validation on held-out episodes, the best-validation EMA
//! checkpoint, resume checkpoints every K steps, and exact resumption — by SKIL's rules
//! ([`skil_policy_skil::split`], [`skil_policy_skil::mix`] seeds, [`TrainSettings`]) so that
//! the two policies are compared on the same footing.

use std::ops::Range;
use std::path::PathBuf;
use std::time::Instant;

use burn::module::Module;
use burn::tensor::{Bytes, Device};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use skil_nn::parallel::{batch_parts, parallel_gradients, resolve_parts};
use skil_nn::{CosineWarmup, DdpmSchedule, Ema, OptimizerConfig};
use skil_policy_skil::{
    LossRecord, METRICS, MetricsLog, TrainSettings, TrainState, first_difference, mix, split,
};

use crate::checkpoint::{CHECKPOINT_FORMAT, CHECKPOINT_VERSION, DpCheckpoint, DpCheckpointMeta};
use crate::data::{FrameObs, ImageEpisode, Window, assemble, fit_normalizer, windows};
use crate::image::resize;
use crate::{DpError, DpModel, DpNormalizer, DpPolicyConfig};

/// File name of the resume checkpoint.
pub const LAST_CHECKPOINT: &str = "last.safetensors";
/// File name of the best-validation EMA checkpoint.
pub const BEST_CHECKPOINT: &str = "best.safetensors";
/// File name of the loss-curve picture.
pub const LOSS_CURVE: &str = "loss.png";

const STREAM_INIT: u64 = 2;
const STREAM_EPOCH: u64 = 3;
const STREAM_STEP: u64 = 4;
const STREAM_VAL: u64 = 6;

/// One episode as the trainer receives it: per frame the observation (an RGB image, resized
/// here, or a point cloud), states `[T, S]` and actions `[T, A]` row-major.
pub struct DpEpisode {
    /// A stable label (`episode_00000`).
    pub label: String,
    /// Per frame: the image resized to the configuration's `image_size`, or the raw cloud.
    pub(crate) images: Vec<FrameObs>,
    /// Raw states.
    pub states: Vec<f32>,
    /// Raw actions.
    pub actions: Vec<f32>,
}

impl DpEpisode {
    /// An episode of `frames` RGB images with their states and actions; fails naming the episode
    /// when the lengths disagree.
    pub fn new(
        label: impl Into<String>,
        frames: &[skil_core::types::RgbImage],
        states: Vec<f32>,
        actions: Vec<f32>,
        config: &DpPolicyConfig,
    ) -> Result<Self, DpError> {
        let images = frames
            .iter()
            .map(|f| resize(f, config.image_size).map(FrameObs::Image))
            .collect::<Result<_, _>>()?;
        Self::checked(label.into(), images, states, actions, config)
    }

    /// An episode of point clouds (each `[K, 3]` flat in the base frame, as
    /// [`frame_points`](crate::frame_points) makes them) with its states and actions.
    pub fn from_point_clouds(
        label: impl Into<String>,
        clouds: Vec<Vec<f32>>,
        states: Vec<f32>,
        actions: Vec<f32>,
        config: &DpPolicyConfig,
    ) -> Result<Self, DpError> {
        let label = label.into();
        if let Some((t, c)) = clouds
            .iter()
            .enumerate()
            .find(|(_, c)| c.len() != 3 * config.points)
        {
            return Err(DpError::Data {
                episode: label,
                message: format!(
                    "frame {t}: {} point values, expected {} ({} points)",
                    c.len(),
                    3 * config.points,
                    config.points
                ),
            });
        }
        let frames = clouds.into_iter().map(FrameObs::Points).collect();
        Self::checked(label, frames, states, actions, config)
    }

    fn checked(
        label: String,
        images: Vec<FrameObs>,
        states: Vec<f32>,
        actions: Vec<f32>,
        config: &DpPolicyConfig,
    ) -> Result<Self, DpError> {
        let t = images.len();
        let (s, a) = (config.state_dim, config.action_dim);
        if t == 0 || states.len() != t * s || actions.len() != t * a {
            return Err(DpError::Data {
                episode: label,
                message: format!(
                    "{t} frames, {} state values (S = {s}) and {} action values (A = {a}) do not \
                     make one state and one action per frame",
                    states.len(),
                    actions.len()
                ),
            });
        }
        Ok(Self {
            label,
            images,
            states,
            actions,
        })
    }
}

/// Where and how [`train`] runs.
pub struct DpTrainOptions<'a> {
    /// Output folder.
    pub out_dir: PathBuf,
    /// Continue from `out_dir/last.safetensors`.
    pub resume: bool,
    /// Spec hash recorded in the checkpoints.
    pub spec_hash: Option<String>,
    /// Called after every step with (step, total, loss, lr, samples/s, validation loss).
    pub progress: Option<&'a mut dyn FnMut(&skil_trainable::TrainProgress)>,
    /// Stop (after writing the resume checkpoint) once this many steps are done, as if killed.
    pub stop_after: Option<usize>,
    /// Where the network trains (`[policy.params] device`); a run resumes on any device.
    pub device: Device,
    /// Parts each batch's gradient is computed in, one per core (`skil_nn::parallel`); `None`:
    /// `skil_nn::parallel::default_parts` on the CPU, 1 on other devices. Not a training
    /// setting: a run may resume with another number.
    pub parts: Option<usize>,
}

/// What a training run did.
#[derive(Debug, Clone, PartialEq)]
pub struct DpTrainReport {
    /// Steps done.
    pub steps: usize,
    /// Steps of the whole run.
    pub total_steps: usize,
    /// Whether it stopped at `stop_after` before the end (no best checkpoint or loss curve
    /// written then).
    pub stopped_early: bool,
    /// Training loss of the last step.
    pub last_loss: f32,
    /// Lowest validation loss and its step.
    pub best_val: Option<(f32, usize)>,
    /// Loss history.
    pub history: Vec<LossRecord>,
    /// The resume checkpoint.
    pub last_checkpoint: PathBuf,
    /// The checkpoint to evaluate.
    pub best_checkpoint: PathBuf,
    /// Training episodes' labels.
    pub train_episodes: Vec<String>,
    /// Validation episodes' labels.
    pub val_episodes: Vec<String>,
}

/// The windows as (episode label, first frame), for error messages.
fn labelled(episodes: &[ImageEpisode], windows: &[Window]) -> Vec<(String, i64)> {
    windows
        .iter()
        .map(|w| (episodes[w.episode].label.clone(), w.start))
        .collect()
}

// The validation data, the schedule, the step for messages and the device: a struct would only
// name them again.
#[allow(clippy::too_many_arguments)]
fn mean_loss(
    model: &DpModel,
    schedule: &DdpmSchedule,
    episodes: &[ImageEpisode],
    val: &[Window],
    config: &DpPolicyConfig,
    settings: &TrainSettings,
    step: usize,
    device: &Device,
) -> Result<f32, DpError> {
    let mut rng = ChaCha8Rng::seed_from_u64(mix(settings.seed, STREAM_VAL, 0));
    let mut sum = 0.0f64;
    for chunk in val.chunks(settings.batch_size) {
        let host = assemble(episodes, chunk, config, &mut rng, false)?;
        let timesteps = host.timesteps.clone();
        let (obs, actions, noise) = host.upload(config, device);
        let loss = model
            .loss(schedule, obs, actions, noise, &timesteps)?
            .into_scalar::<f32>();
        if !loss.is_finite() {
            return Err(DpError::NonFiniteLoss {
                step,
                what: "validation".into(),
                loss,
                windows: labelled(episodes, chunk),
            });
        }
        sum += f64::from(loss) * chunk.len() as f64;
    }
    Ok((sum / val.len() as f64) as f32)
}

/// Trains the policy on `episodes` into `options.out_dir`: `last.safetensors` (resume, every
/// `checkpoint_every` steps and at the end), `best.safetensors` (EMA weights of the lowest
/// validation loss; the final ones without a validation split) and `loss.png`.
pub fn train(
    config: &DpPolicyConfig,
    settings: &TrainSettings,
    episodes: Vec<DpEpisode>,
    mut options: DpTrainOptions<'_>,
) -> Result<DpTrainReport, DpError> {
    config.validate()?;
    settings.validate()?;
    if episodes.is_empty() {
        return Err(DpError::shape("training episodes", "at least 1", 0));
    }
    let (train_idx, val_idx) = split(episodes.len(), settings.validation_fraction, settings.seed);
    let labels =
        |idx: &[usize]| -> Vec<String> { idx.iter().map(|i| episodes[*i].label.clone()).collect() };
    let out = options.out_dir.clone();
    std::fs::create_dir_all(&out).map_err(|e| DpError::io(&out, e))?;
    skil_dataset::remove_stale_temporaries(&out)?;
    let (last_path, best_path) = (out.join(LAST_CHECKPOINT), out.join(BEST_CHECKPOINT));

    let parts = resolve_parts(options.parts, &options.device, settings.batch_size)?;
    let device = options.device.clone().autodiff();
    let optim_config = OptimizerConfig::new()
        .with_lr(settings.lr)
        .with_weight_decay(settings.weight_decay as f32);
    let mut optim = optim_config.init();
    let (mut model, mut ema, mut state, mut step, normalizer): (
        DpModel,
        Ema<DpModel>,
        TrainState,
        usize,
        DpNormalizer,
    );
    if options.resume {
        let ckpt = DpCheckpoint::read(&last_path)?;
        if let Some((field, ours, theirs)) = config.first_difference_except(&ckpt.meta.config, &[])
        {
            return Err(DpError::checkpoint(
                &last_path,
                format!("`{field}` is {theirs} in the checkpoint but {ours} now"),
            ));
        }
        let train_state = ckpt.meta.train.clone().ok_or_else(|| {
            DpError::checkpoint(&last_path, "not a resume checkpoint (no training state)")
        })?;
        if let Some((field, ours, theirs)) = first_difference(settings, &train_state.settings) {
            return Err(DpError::checkpoint(
                &last_path,
                format!("policy.train.{field} is {theirs} in the checkpoint but {ours} now"),
            ));
        }
        if train_state.train_episodes != labels(&train_idx)
            || train_state.val_episodes != labels(&val_idx)
        {
            return Err(DpError::checkpoint(
                &last_path,
                "it was trained on other episodes",
            ));
        }
        let weights = ckpt
            .model
            .as_ref()
            .ok_or_else(|| DpError::checkpoint(&last_path, "no `model.*` training weights"))?;
        model = ckpt.load(weights, "model.", &device)?;
        ema = Ema::resume(ckpt.ema_model(&device)?, ckpt.meta.ema_step);
        let bytes = ckpt
            .optimizer
            .clone()
            .ok_or_else(|| DpError::checkpoint(&last_path, "no `optimizer` state"))?;
        optim = optim
            .from_bytes(Bytes::from_bytes_vec(bytes))
            .map_err(|e| DpError::checkpoint(&last_path, format!("optimizer state: {e:?}")))?;
        normalizer = ckpt.meta.normalizer.clone();
        step = ckpt.meta.step;
        state = train_state;
    } else {
        let states: Vec<&[f32]> = train_idx
            .iter()
            .map(|i| episodes[*i].states.as_slice())
            .collect();
        let actions: Vec<&[f32]> = train_idx
            .iter()
            .map(|i| episodes[*i].actions.as_slice())
            .collect();
        let frames: Vec<&FrameObs> = train_idx
            .iter()
            .flat_map(|i| &episodes[*i].images)
            .collect();
        normalizer = fit_normalizer(&states, &actions, &frames, config)?;
        model = DpModel::init(config, &device, mix(settings.seed, STREAM_INIT, 0))?;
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
    let mut prepared = Vec::with_capacity(episodes.len());
    for e in episodes {
        let states = normalizer.state.normalize(&e.states)?;
        let actions = normalizer.action.normalize(&e.actions)?;
        let mut images = e.images;
        if let Some(points) = &normalizer.points {
            for frame in &mut images {
                if let FrameObs::Points(p) = frame {
                    points.normalize_in_place(p)?;
                }
            }
        }
        prepared.push(ImageEpisode {
            label: e.label,
            images,
            states,
            actions,
        });
    }
    let train_windows = windows(&prepared, &train_idx, config);
    let val_windows = windows(&prepared, &val_idx, config);
    if train_windows.is_empty() {
        return Err(DpError::shape(
            "training episodes",
            "at least one episode of ≥ T_p − T_a + 1 frames",
            "none",
        ));
    }
    let steps_per_epoch = train_windows.len().div_ceil(settings.batch_size);
    let (warmup, total) = settings.schedule(steps_per_epoch);
    if options.resume && state.total_steps != total {
        return Err(DpError::checkpoint(
            &last_path,
            format!(
                "the run had {} steps, this one has {total}",
                state.total_steps
            ),
        ));
    }
    state.total_steps = total;
    let schedule = config.schedule_config().init()?;
    let lr_schedule = CosineWarmup::new(settings.lr, warmup, total)?;
    let meta = |step: usize, ema_step: usize, train: Option<TrainState>| DpCheckpointMeta {
        format: CHECKPOINT_FORMAT.into(),
        version: CHECKPOINT_VERSION,
        config: config.clone(),
        normalizer: normalizer.clone(),
        spec_hash: options.spec_hash.clone(),
        step,
        ema_step,
        train,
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
        let perm = order
            .as_ref()
            .map(|(_, p)| p.as_slice())
            .unwrap_or_default();
        let pos = (step % steps_per_epoch) * settings.batch_size;
        let batch: Vec<Window> = perm[pos..(pos + settings.batch_size).min(perm.len())]
            .iter()
            .map(|i| train_windows[*i])
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(mix(settings.seed, STREAM_STEP, step as u64));
        let host = assemble(&prepared, &batch, config, &mut rng, true)?;
        let timesteps = host.timesteps.clone();
        let (obs, actions, noise) = host.upload(config, &device);
        // The batch in parts, one per core (`skil_nn::parallel`); nothing in DP's step is drawn
        // on the device, so the update is the whole batch's in any number of parts.
        let (grads, value) = parallel_gradients(
            &model,
            &device,
            batch.len(),
            &batch_parts(batch.len(), parts),
            |m: &DpModel, rows: Range<usize>| {
                m.loss(
                    &schedule,
                    obs.part(rows.clone()),
                    actions.clone().narrow(0, rows.start, rows.len()),
                    noise.clone().narrow(0, rows.start, rows.len()),
                    &timesteps[rows],
                )
            },
        )?;
        if !value.is_finite() {
            return Err(DpError::NonFiniteLoss {
                step,
                what: "training".into(),
                loss: value,
                windows: labelled(&prepared, &batch),
            });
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
                let v = mean_loss(
                    &ema.model().valid(),
                    &schedule,
                    &prepared,
                    &val_windows,
                    config,
                    settings,
                    step,
                    &options.device,
                )?;
                val_loss = Some(v);
                if state.best_val_loss.is_none_or(|b| v < b) {
                    state.best_val_loss = Some(v);
                    state.best_step = Some(step);
                    DpCheckpoint::write(
                        &best_path,
                        &meta(step, ema.step(), None),
                        ema.model(),
                        None,
                    )?;
                }
            }
            metrics.append(&state.record(step, val_loss, lr))?;
        }
        let stop = options.stop_after.is_some_and(|k| step >= k) && step < total;
        if step.is_multiple_of(settings.checkpoint_every) || step == total || stop {
            let bytes = optim
                .into_bytes()
                .map(|b| b.to_vec())
                .map_err(|e| DpError::checkpoint(&last_path, format!("optimizer state: {e:?}")))?;
            DpCheckpoint::write(
                &last_path,
                &meta(step, ema.step(), Some(state.clone())),
                ema.model(),
                Some((&model, &bytes)),
            )?;
            // The picture follows the checkpoints, so a running training can be looked at.
            skil_policy_skil::write_loss_curve(&out.join(LOSS_CURVE), &state.history)?;
        }
        if let Some(cb) = options.progress.as_mut() {
            let secs = started.elapsed().as_secs_f64().max(1e-9);
            cb(&skil_trainable::TrainProgress {
                step,
                total_steps: total,
                loss: f64::from(value),
                lr: Some(lr),
                samples_per_sec: Some(((step - first_step) * settings.batch_size) as f64 / secs),
                val_loss: val_loss.map(f64::from),
            });
        }
        if stop {
            stopped_early = true;
            break;
        }
    }
    if !stopped_early && val_windows.is_empty() {
        DpCheckpoint::write(&best_path, &meta(step, ema.step(), None), ema.model(), None)?;
    }
    Ok(DpTrainReport {
        steps: step,
        total_steps: total,
        stopped_early,
        last_loss,
        best_val: state.best_val_loss.zip(state.best_step),
        history: state.history,
        last_checkpoint: last_path,
        best_checkpoint: best_path,
        train_episodes: state.train_episodes,
        val_episodes: state.val_episodes,
    })
}
