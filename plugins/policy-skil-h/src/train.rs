//! Training in the paper's order: the trajectory prediction module on robot and human episodes,
//! then the trajectory-to-action module on the robot demonstrations, its inputs the first
//! module's predictions.
//!
//! Each module trains by SKIL's rules (`skil_policy_skil::train`): DDPM sample prediction,
//! AdamW with cosine warm-up, EMA, SKIL's token dropout, validation on held-out episodes, the
//! best-validation EMA weights, atomic resume files every `checkpoint_every` steps, and every
//! random draw of step `s` seeded by `(seed, stage, s)`, so that a resumed run computes the
//! steps of an uninterrupted one. The loop below is written once for both modules
//! ([`Stage`]).
//!
//! The action module learns from the trajectories the trained first module predicts for its
//! windows (one seeded sample each, drawn once before it starts), not from the labels: at
//! evaluation it sees predictions, and a policy trained on labels would meet another input
//! distribution there.

use std::collections::HashMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::Module;
use burn::tensor::{Bool, Bytes, Device, Tensor, TensorData};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use skil_nn::parallel::{batch_parts, parallel_gradients, resolve_parts};
use skil_nn::params::export_params;
use skil_nn::{CosineWarmup, DdpmSchedule, DropoutStream, Ema, OptimizerConfig};
use skil_policy_skil::{
    LossRecord, MetricsLog, PolicyError, TrainSettings, TrainState, first_difference, mix, split,
};
use skil_trainable::TrainProgress;

use crate::checkpoint::{
    CHECKPOINT_FORMAT, CHECKPOINT_VERSION, STAGE_FORMAT, SkilHCheckpoint, SkilHCheckpointMeta,
    StageFile, StageMeta, load_into,
};
use crate::data::{
    NormEpisode, Window, action_batch, trajectory_batch, window_descriptors, windows,
};
use crate::{
    SkilHConfig, SkilHEpisode, SkilHNormalizer, TrajectoryActionModel, TrajectoryPredictor,
};

/// The policy file (both modules' best EMA weights), in the output folder.
pub const BEST_CHECKPOINT: &str = "best.safetensors";
/// The trajectory module's resume file.
pub const TRAJECTORY_LAST: &str = "trajectory_last.safetensors";
/// The trajectory module's best-validation EMA weights.
pub const TRAJECTORY_BEST: &str = "trajectory_best.safetensors";
/// The action module's resume file (what `--resume` continues last).
pub const ACTION_LAST: &str = "action_last.safetensors";
/// Every file a run writes into its output folder.
pub const OUTPUT_FILES: [&str; 9] = [
    BEST_CHECKPOINT,
    TRAJECTORY_LAST,
    TRAJECTORY_BEST,
    ACTION_LAST,
    "trajectory_metrics.jsonl",
    "action_metrics.jsonl",
    "trajectory_loss.png",
    "action_loss.png",
    "action_best.safetensors",
];

const STREAM_INIT: u64 = 2;
const STREAM_EPOCH: u64 = 3;
const STREAM_STEP: u64 = 4;
const STREAM_DROPOUT: u64 = 5;
const STREAM_VAL: u64 = 6;
const STREAM_PREDICT: u64 = 7;
const STREAM_VIDEO_SPLIT: u64 = 8;

/// How to run [`train`].
pub struct TrainOptions<'a> {
    /// Folder of the checkpoints, metrics and loss curves.
    pub out_dir: PathBuf,
    /// Continue from the resume files in `out_dir`.
    pub resume: bool,
    /// Stop (after writing the resume file) once this many steps of both modules together
    /// are done, as if killed.
    pub stop_after: Option<usize>,
    /// Hash of the task spec, recorded in the checkpoints.
    pub spec_hash: Option<String>,
    /// Called after every step; steps count over both modules.
    pub progress: Option<&'a mut dyn FnMut(&TrainProgress)>,
    /// Where the networks train.
    pub device: Device,
    /// Parts each batch's gradient is computed in, one per core (`skil_nn::parallel`); `None`:
    /// `skil_nn::parallel::default_parts` on the CPU, 1 on other devices. Not a training
    /// setting: a run may resume with another number.
    pub parts: Option<usize>,
}

impl TrainOptions<'_> {
    /// No resume, no early stop, no spec hash, no callback, on the CPU.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            out_dir: out_dir.into(),
            resume: false,
            stop_after: None,
            spec_hash: None,
            progress: None,
            device: Device::flex(),
            parts: None,
        }
    }
}

/// What a training run did.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainReport {
    /// Steps done, both modules.
    pub steps: usize,
    /// Steps of the whole run, both modules.
    pub total_steps: usize,
    /// The trajectory module's steps done and total.
    pub trajectory_steps: (usize, usize),
    /// The action module's steps done and total.
    pub action_steps: (usize, usize),
    /// Whether it stopped at `stop_after`.
    pub stopped_early: bool,
    /// Training loss of the last step.
    pub last_loss: f32,
    /// Lowest validation loss of the trajectory module and its step.
    pub best_trajectory_val: Option<(f32, usize)>,
    /// Lowest validation loss of the action module and its (stage) step.
    pub best_action_val: Option<(f32, usize)>,
    /// Loss histories of both modules.
    pub history: (Vec<LossRecord>, Vec<LossRecord>),
    /// The policy file; `None` until the action module wrote one.
    pub best_checkpoint: Option<PathBuf>,
    /// The resume file a continued run reads last.
    pub last_checkpoint: PathBuf,
    /// Labels of the training episodes (demonstrations, then videos).
    pub train_episodes: Vec<String>,
    /// Labels of the validation episodes.
    pub val_episodes: Vec<String>,
}

/// Called with each new best EMA network of a stage and its step.
type OnBest<'a, M> = dyn FnMut(&M, usize) -> Result<(), PolicyError> + 'a;

/// One module's part of the loop: its network, the tensors of a batch of windows and the loss
/// of a range of the batch's samples.
trait Stage: Sync {
    type Model: Module + Sync;
    /// A batch's tensors on the device.
    type Batch: Sync;
    /// `trajectory` or `action`, the prefix of its files.
    const NAME: &'static str;
    /// Its stream index in the seeds, so that the modules draw apart.
    const STREAM: u64;
    fn init(&self, device: &Device, seed: u64) -> Result<Self::Model, PolicyError>;
    /// The tensors of `batch`; with `training`, SKIL's token dropout too.
    fn batch(
        &self,
        batch: &[Window],
        rng: &mut ChaCha8Rng,
        training: bool,
        device: &Device,
    ) -> Result<Self::Batch, PolicyError>;
    /// The mean loss of samples `rows` of `batch`; `dropout` is `Some` while training.
    fn loss(
        &self,
        model: &Self::Model,
        batch: &Self::Batch,
        rows: Range<usize>,
        dropout: Option<&mut DropoutStream>,
    ) -> Result<Tensor<1>, PolicyError>;
}

struct TrajectoryStage<'a> {
    config: &'a SkilHConfig,
    normalizer: &'a SkilHNormalizer,
    schedule: &'a DdpmSchedule,
    episodes: &'a [NormEpisode],
}

/// The trajectory module's batch on the device.
struct TrajectoryTensors {
    descriptors: Tensor<4>,
    keep: Option<Tensor<2, Bool>>,
    targets: Tensor<3>,
    noise: Tensor<3>,
    timesteps: Vec<usize>,
}

impl Stage for TrajectoryStage<'_> {
    type Model = TrajectoryPredictor;
    type Batch = TrajectoryTensors;
    const NAME: &'static str = "trajectory";
    const STREAM: u64 = 10;

    fn init(&self, device: &Device, seed: u64) -> Result<Self::Model, PolicyError> {
        TrajectoryPredictor::init(self.config, device, seed)
    }

    fn batch(
        &self,
        batch: &[Window],
        rng: &mut ChaCha8Rng,
        training: bool,
        device: &Device,
    ) -> Result<TrajectoryTensors, PolicyError> {
        let c = &self.config.skil;
        let (n, w, h) = (
            c.num_keypoints,
            c.token_dim(),
            self.config.trajectory_horizon,
        );
        let b = trajectory_batch(
            self.episodes,
            batch,
            self.normalizer,
            self.config,
            rng,
            training,
        )?;
        let shape = [b.size, h, 3 * n];
        Ok(TrajectoryTensors {
            descriptors: Tensor::<4>::from_data(
                TensorData::new(b.descriptors, [b.size, c.obs_horizon, n, w]),
                device,
            ),
            keep: b.keep.map(|k| {
                Tensor::<2, Bool>::from_data(
                    TensorData::new(k, [b.size * c.obs_horizon, n]),
                    device,
                )
            }),
            targets: Tensor::<3>::from_data(TensorData::new(b.targets, shape), device),
            noise: Tensor::<3>::from_data(TensorData::new(b.noise, shape), device),
            timesteps: b.timesteps,
        })
    }

    fn loss(
        &self,
        model: &Self::Model,
        b: &TrajectoryTensors,
        rows: Range<usize>,
        dropout: Option<&mut DropoutStream>,
    ) -> Result<Tensor<1>, PolicyError> {
        // Slicing the leading dimension is a view: a part copies nothing.
        let (start, len, t_o) = (rows.start, rows.len(), self.config.skil.obs_horizon);
        model.loss(
            self.schedule,
            b.descriptors.clone().narrow(0, start, len),
            (b.keep.clone()).map(|k| k.narrow(0, start * t_o, len * t_o)),
            b.targets.clone().narrow(0, start, len),
            b.noise.clone().narrow(0, start, len),
            &b.timesteps[rows],
            dropout,
        )
    }
}

struct ActionStage<'a> {
    config: &'a SkilHConfig,
    schedule: &'a DdpmSchedule,
    episodes: &'a [NormEpisode],
    /// The first module's predicted displacements `[H_p, N, 3]` (normalised) for each window.
    predicted: &'a HashMap<Window, Vec<f32>>,
}

/// The action module's batch on the device.
struct ActionTensors {
    tokens: Tensor<3>,
    states: Tensor<3>,
    actions: Tensor<3>,
    noise: Tensor<3>,
    timesteps: Vec<usize>,
}

impl Stage for ActionStage<'_> {
    type Model = TrajectoryActionModel;
    type Batch = ActionTensors;
    const NAME: &'static str = "action";
    const STREAM: u64 = 20;

    fn init(&self, device: &Device, seed: u64) -> Result<Self::Model, PolicyError> {
        TrajectoryActionModel::init(self.config, device, seed)
    }

    fn batch(
        &self,
        batch: &[Window],
        rng: &mut ChaCha8Rng,
        _training: bool,
        device: &Device,
    ) -> Result<ActionTensors, PolicyError> {
        let c = &self.config.skil;
        let b = action_batch(self.episodes, batch, self.predicted, self.config, rng);
        let (n, t) = (c.num_keypoints, self.config.trajectory_token_dim());
        let shape = [b.size, c.prediction_horizon, c.action_dim];
        Ok(ActionTensors {
            tokens: Tensor::<3>::from_data(TensorData::new(b.tokens, [b.size, n, t]), device),
            states: Tensor::<3>::from_data(
                TensorData::new(b.states, [b.size, c.obs_horizon, c.state_dim]),
                device,
            ),
            actions: Tensor::<3>::from_data(TensorData::new(b.actions, shape), device),
            noise: Tensor::<3>::from_data(TensorData::new(b.noise, shape), device),
            timesteps: b.timesteps,
        })
    }

    fn loss(
        &self,
        model: &Self::Model,
        b: &ActionTensors,
        rows: Range<usize>,
        dropout: Option<&mut DropoutStream>,
    ) -> Result<Tensor<1>, PolicyError> {
        let (start, len) = (rows.start, rows.len());
        model.loss(
            self.schedule,
            b.tokens.clone().narrow(0, start, len),
            b.states.clone().narrow(0, start, len),
            b.actions.clone().narrow(0, start, len),
            b.noise.clone().narrow(0, start, len),
            &b.timesteps[rows],
            dropout,
        )
    }
}

/// What the loop shares between the stages.
struct Context<'a> {
    config: &'a SkilHConfig,
    settings: &'a TrainSettings,
    normalizer: &'a SkilHNormalizer,
    spec_hash: Option<String>,
    out: &'a Path,
    device: Device,
    /// Parts of each batch, one per core.
    parts: usize,
    episodes: &'a [NormEpisode],
}

/// One stage's windows, episodes and place in the whole run.
struct StagePlan {
    train: Vec<Window>,
    val: Vec<Window>,
    train_labels: Vec<String>,
    val_labels: Vec<String>,
    steps_per_epoch: usize,
    warmup: usize,
    total: usize,
}

impl StagePlan {
    fn new(
        ctx: &Context<'_>,
        train_idx: &[usize],
        val_idx: &[usize],
        what: &str,
    ) -> Result<Self, PolicyError> {
        let train = windows(ctx.episodes, train_idx, ctx.config);
        if train.is_empty() {
            return Err(PolicyError::shape(
                format!("{what} training episodes"),
                "at least one episode of ≥ T_p − T_a + 1 frames",
                "none",
            ));
        }
        let labels = |idx: &[usize]| idx.iter().map(|&i| ctx.episodes[i].label.clone()).collect();
        let steps_per_epoch = train.len().div_ceil(ctx.settings.batch_size);
        let (warmup, total) = ctx.settings.schedule(steps_per_epoch);
        Ok(Self {
            val: windows(ctx.episodes, val_idx, ctx.config),
            train,
            train_labels: labels(train_idx),
            val_labels: labels(val_idx),
            steps_per_epoch,
            warmup,
            total,
        })
    }
}

/// What one stage's loop ended with.
struct StageOutcome<M> {
    /// The best-validation EMA weights (final ones without validation), inner device.
    best: Option<(M, usize)>,
    steps: usize,
    stopped_early: bool,
    last_loss: f32,
    state: TrainState,
}

fn labelled(episodes: &[NormEpisode], windows: &[Window]) -> Vec<(String, i64)> {
    windows
        .iter()
        .map(|w| (episodes[w.episode].label.clone(), w.start))
        .collect()
}

impl Context<'_> {
    fn path(&self, stage: &str, kind: &str) -> PathBuf {
        self.out.join(format!("{stage}_{kind}.safetensors"))
    }

    fn meta(
        &self,
        stage: &str,
        step: usize,
        ema_step: usize,
        train: Option<TrainState>,
    ) -> StageMeta {
        StageMeta {
            format: STAGE_FORMAT.into(),
            version: CHECKPOINT_VERSION,
            stage: stage.into(),
            config: self.config.clone(),
            normalizer: self.normalizer.clone(),
            spec_hash: self.spec_hash.clone(),
            step,
            ema_step,
            train,
        }
    }

    fn validation_loss<S: Stage>(
        &self,
        stage: &S,
        model: &S::Model,
        val: &[Window],
        step: usize,
    ) -> Result<f32, PolicyError> {
        let mut rng = ChaCha8Rng::seed_from_u64(mix(self.settings.seed, STREAM_VAL, S::STREAM));
        let mut sum = 0.0f64;
        for chunk in val.chunks(self.settings.batch_size) {
            let batch = stage.batch(chunk, &mut rng, false, &self.device)?;
            let loss = stage
                .loss(model, &batch, 0..chunk.len(), None)?
                .into_scalar::<f32>();
            if !loss.is_finite() {
                return Err(PolicyError::NonFiniteLoss {
                    step,
                    what: format!("{} validation", S::NAME),
                    loss,
                    windows: labelled(self.episodes, chunk),
                });
            }
            sum += f64::from(loss) * chunk.len() as f64;
        }
        Ok((sum / val.len() as f64) as f32)
    }

    /// Trains one stage (fresh or from its resume file); `global` is the run's step before
    /// this stage and its total, for progress; `stop_at` a stage-local step to stop after;
    /// `on_best` sees each new best EMA network.
    #[allow(clippy::too_many_arguments)]
    fn run<S: Stage>(
        &self,
        stage: &S,
        plan: &StagePlan,
        resume: bool,
        stop_at: Option<usize>,
        global: (usize, usize),
        progress: &mut Option<&mut dyn FnMut(&TrainProgress)>,
        on_best: &mut OnBest<'_, S::Model>,
    ) -> Result<StageOutcome<S::Model>, PolicyError> {
        let settings = self.settings;
        let (last_path, best_path) = (self.path(S::NAME, "last"), self.path(S::NAME, "best"));
        let device = self.device.clone().autodiff();
        let optim_config = OptimizerConfig::new()
            .with_lr(settings.lr)
            .with_weight_decay(settings.weight_decay as f32);
        let mut optim = optim_config.init();
        let (mut model, mut ema, mut state, mut step, mut best);
        if resume {
            let file = StageFile::read(&last_path, S::NAME)?;
            let mismatch = |field: String, expected: String, found: String| PolicyError::Mismatch {
                path: last_path.clone(),
                field,
                expected,
                found,
            };
            if let Some((field, ours, theirs)) = self.config.first_difference(&file.meta.config) {
                return Err(mismatch(field, ours, theirs));
            }
            let train_state = file
                .meta
                .train
                .clone()
                .ok_or_else(|| PolicyError::Checkpoint {
                    path: last_path.clone(),
                    message: "not a resume file (no training state)".into(),
                })?;
            if let Some((field, ours, theirs)) = first_difference(settings, &train_state.settings) {
                return Err(mismatch(format!("policy.train.{field}"), ours, theirs));
            }
            if train_state.train_episodes != plan.train_labels
                || train_state.val_episodes != plan.val_labels
            {
                return Err(mismatch(
                    "episodes".into(),
                    format!("train {:?}, val {:?}", plan.train_labels, plan.val_labels),
                    format!(
                        "train {:?}, val {:?}",
                        train_state.train_episodes, train_state.val_episodes
                    ),
                ));
            }
            if train_state.total_steps != plan.total {
                return Err(mismatch(
                    "total_steps".into(),
                    plan.total.to_string(),
                    train_state.total_steps.to_string(),
                ));
            }
            let weights = file.model.as_ref().ok_or_else(|| PolicyError::Checkpoint {
                path: last_path.clone(),
                message: "no `model.*` training weights".into(),
            })?;
            model = load_into(stage.init(&device, 0)?, weights, &last_path, "model.")?;
            let ema_model = load_into(stage.init(&device, 0)?, &file.ema, &last_path, "ema.")?;
            ema = Ema::resume(ema_model, file.meta.ema_step);
            let bytes = file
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
            step = file.meta.step;
            best = match train_state.best_step {
                Some(at) => {
                    let f = StageFile::read(&best_path, S::NAME)?;
                    let m = load_into(stage.init(&self.device, 0)?, &f.ema, &best_path, "ema.")?;
                    Some((m, at))
                }
                None => None,
            };
            state = train_state;
        } else {
            let seed = mix(settings.seed, STREAM_INIT, S::STREAM);
            model = stage.init(&device, seed)?;
            ema = Ema::new(model.clone());
            step = 0;
            best = None;
            state = TrainState {
                settings: settings.clone(),
                total_steps: plan.total,
                best_val_loss: None,
                best_step: None,
                history: Vec::new(),
                pending_losses: Vec::new(),
                train_episodes: plan.train_labels.clone(),
                val_episodes: plan.val_labels.clone(),
            };
        }
        let lr_schedule = CosineWarmup::new(settings.lr, plan.warmup, plan.total)?;
        let metrics_path = self.out.join(format!("{}_metrics.jsonl", S::NAME));
        let mut metrics = MetricsLog::start(&metrics_path, &state.history)?;
        let curve = self.out.join(format!("{}_loss.png", S::NAME));
        let started = Instant::now();
        let first_step = step;
        let mut order: Option<(usize, Vec<usize>)> = None;
        let mut last_loss = f32::NAN;
        let mut stopped_early = false;
        let seed =
            |stream: u64, index: usize| mix(settings.seed, stream ^ (S::STREAM << 8), index as u64);
        while step < plan.total {
            let epoch = step / plan.steps_per_epoch;
            if order.as_ref().is_none_or(|(e, _)| *e != epoch) {
                let mut perm: Vec<usize> = (0..plan.train.len()).collect();
                perm.shuffle(&mut ChaCha8Rng::seed_from_u64(seed(STREAM_EPOCH, epoch)));
                order = Some((epoch, perm));
            }
            let perm = order
                .as_ref()
                .map(|(_, p)| p.as_slice())
                .unwrap_or_default();
            let pos = (step % plan.steps_per_epoch) * settings.batch_size;
            let batch: Vec<Window> = perm[pos..(pos + settings.batch_size).min(perm.len())]
                .iter()
                .map(|i| plan.train[*i])
                .collect();
            let mut rng = ChaCha8Rng::seed_from_u64(seed(STREAM_STEP, step));
            let tensors = stage.batch(&batch, &mut rng, true, &device)?;
            // Each part of the batch (one per core) draws its rows of the whole batch's dropout
            // masks, so the update does not depend on the number of parts.
            let dropout_seed = seed(STREAM_DROPOUT, step);
            let (grads, value) = parallel_gradients(
                &model,
                &device,
                batch.len(),
                &batch_parts(batch.len(), self.parts),
                |m: &S::Model, rows: Range<usize>| {
                    let mut dropout =
                        DropoutStream::rows(dropout_seed, rows.start, rows.len(), batch.len())?;
                    stage.loss(m, &tensors, rows, Some(&mut dropout))
                },
            )?;
            if !value.is_finite() {
                return Err(PolicyError::NonFiniteLoss {
                    step,
                    what: format!("{} training", S::NAME),
                    loss: value,
                    windows: labelled(self.episodes, &batch),
                });
            }
            let lr = lr_schedule.lr_at(step);
            model = optim.step(lr, model, grads);
            ema.update(&model)?;
            step += 1;
            last_loss = value;
            state.pending_losses.push(value);

            let mut val_loss = None;
            if step.is_multiple_of(settings.validate_every) || step == plan.total {
                if !plan.val.is_empty() {
                    let valid = ema.model().valid();
                    let v = self.validation_loss(stage, &valid, &plan.val, step)?;
                    val_loss = Some(v);
                    if state.best_val_loss.is_none_or(|b| v < b) {
                        state.best_val_loss = Some(v);
                        state.best_step = Some(step);
                        let meta = self.meta(S::NAME, step, ema.step(), None);
                        StageFile::write(&best_path, &meta, &export_params(&valid)?, None)?;
                        on_best(&valid, step)?;
                        best = Some((valid, step));
                    }
                }
                metrics.append(&state.record(step, val_loss, lr))?;
            }
            let stop = stop_at.is_some_and(|k| step >= k) && step < plan.total;
            if step.is_multiple_of(settings.checkpoint_every) || step == plan.total || stop {
                let bytes = optim.into_bytes().map(|b| b.to_vec()).map_err(|e| {
                    PolicyError::Checkpoint {
                        path: last_path.clone(),
                        message: format!("optimizer state: {e:?}"),
                    }
                })?;
                let meta = self.meta(S::NAME, step, ema.step(), Some(state.clone()));
                let weights = export_params(&model)?;
                StageFile::write(
                    &last_path,
                    &meta,
                    &export_params(ema.model())?,
                    Some((&weights, &bytes)),
                )?;
                skil_policy_skil::write_loss_curve(&curve, &state.history)?;
            }
            if let Some(cb) = progress.as_mut() {
                let secs = started.elapsed().as_secs_f64().max(1e-9);
                cb(&TrainProgress {
                    step: global.0 + step,
                    total_steps: global.1,
                    loss: f64::from(value),
                    lr: Some(lr),
                    samples_per_sec: Some(
                        ((step - first_step) * settings.batch_size) as f64 / secs,
                    ),
                    val_loss: val_loss.map(f64::from),
                });
            }
            if stop {
                stopped_early = true;
                break;
            }
        }
        if !stopped_early && plan.val.is_empty() && best.is_none() {
            let valid = ema.model().valid();
            let meta = self.meta(S::NAME, step, ema.step(), None);
            StageFile::write(&best_path, &meta, &export_params(&valid)?, None)?;
            on_best(&valid, step)?;
            best = Some((valid, step));
        }
        Ok(StageOutcome {
            best,
            steps: step,
            stopped_early,
            last_loss,
            state,
        })
    }
}

/// The first module's predicted displacements `[H_p, N, 3]` (normalised) for every window:
/// DDIM from noise seeded by the window, no token dropout.
fn predict_windows(
    model: &TrajectoryPredictor,
    episodes: &[NormEpisode],
    all: &[Window],
    config: &SkilHConfig,
    settings: &TrainSettings,
    device: &Device,
) -> Result<HashMap<Window, Vec<f32>>, PolicyError> {
    let c = &config.skil;
    let (n, w, h) = (c.num_keypoints, c.token_dim(), config.trajectory_horizon);
    let sampler = c.schedule_config().init()?.ddim(c.inference_steps)?;
    let mut out = HashMap::with_capacity(all.len());
    for chunk in all.chunks(settings.batch_size.max(1)) {
        let mut desc = Vec::new();
        let mut noise = Vec::new();
        for win in chunk {
            desc.extend(window_descriptors(
                &episodes[win.episode],
                win.start,
                config,
            ));
            let seed = mix(
                settings.seed,
                STREAM_PREDICT,
                (win.episode as u64) << 32 ^ win.start as u64,
            );
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            noise
                .extend((0..config.trajectory_len()).map(|_| skil_policy_skil::gaussian(&mut rng)));
        }
        let b = chunk.len();
        let desc = Tensor::<4>::from_data(TensorData::new(desc, [b, c.obs_horizon, n, w]), device);
        let noise = Tensor::<3>::from_data(TensorData::new(noise, [b, h, 3 * n]), device);
        let cond = model.condition(desc, None, None)?;
        let values = model
            .sample(&sampler, cond, noise)?
            .try_into_vec_as::<f32>()
            .map_err(|e| PolicyError::Nn(skil_nn::NnError::Data(format!("{e:?}"))))?;
        for (i, win) in chunk.iter().enumerate() {
            let len = config.trajectory_len();
            out.insert(*win, values[i * len..(i + 1) * len].to_vec());
        }
    }
    Ok(out)
}

/// Trains SKIL-H on robot `demonstrations` and action-free `videos` and writes
/// `best.safetensors` (the policy: both modules' best EMA weights, rewritten whenever the
/// action module's validation loss improves), the stage files, metrics and loss curves into
/// `options.out_dir`.
///
/// Fails before training when an episode does not fit the configuration, when one of
/// `demonstrations` has no states and actions (the trajectory-to-action module trains on robot
/// demonstrations only: the error names it and its embodiment), and on a non-finite loss
/// (naming the module, step and windows).
pub fn train(
    config: &SkilHConfig,
    settings: &TrainSettings,
    demonstrations: &[SkilHEpisode],
    videos: &[SkilHEpisode],
    mut options: TrainOptions<'_>,
) -> Result<TrainReport, PolicyError> {
    config.validate()?;
    settings.validate()?;
    if demonstrations.is_empty() {
        return Err(PolicyError::shape("robot demonstrations", "at least 1", 0));
    }
    if let Some(e) = demonstrations.iter().find(|e| !e.is_demonstration()) {
        return Err(PolicyError::Config {
            field: format!("episode {}", e.label),
            message: format!(
                "a {} video without robot state or actions was given to the \
                 trajectory-to-action module, which trains on robot demonstrations only (pass \
                 it among the videos: it trains the trajectory prediction module)",
                e.embodiment
            ),
        });
    }
    let (robot_train, robot_val) = split(
        demonstrations.len(),
        settings.validation_fraction,
        settings.seed,
    );
    let video_seed = mix(settings.seed, STREAM_VIDEO_SPLIT, 0);
    let (video_train, video_val) = split(videos.len(), settings.validation_fraction, video_seed);
    let shift = |idx: Vec<usize>| idx.into_iter().map(|i| i + demonstrations.len()).collect();
    let (video_train, video_val): (Vec<usize>, Vec<usize>) = (shift(video_train), shift(video_val));
    let all: Vec<&SkilHEpisode> = demonstrations.iter().chain(videos).collect();

    let out = options.out_dir.clone();
    std::fs::create_dir_all(&out).map_err(|e| PolicyError::io(&out, e))?;
    skil_dataset::remove_stale_temporaries(&out).map_err(|e| PolicyError::io(&out, e))?;
    let normalizer = if options.resume {
        StageFile::read(&out.join(TRAJECTORY_LAST), "trajectory")?
            .meta
            .normalizer
    } else {
        let demos: Vec<&SkilHEpisode> = robot_train.iter().map(|&i| all[i]).collect();
        let fit: Vec<&SkilHEpisode> = robot_train
            .iter()
            .chain(&video_train)
            .map(|&i| all[i])
            .collect();
        SkilHNormalizer::fit(&demos, &fit, config)?
    };
    let episodes: Vec<NormEpisode> = all
        .iter()
        .map(|e| NormEpisode::new(e, &normalizer, config))
        .collect::<Result<_, _>>()?;
    let schedule = config.skil.schedule_config().init()?;
    let ctx = Context {
        config,
        settings,
        normalizer: &normalizer,
        spec_hash: options.spec_hash.clone(),
        out: &out,
        device: options.device.clone(),
        parts: resolve_parts(options.parts, &options.device, settings.batch_size)?,
        episodes: &episodes,
    };
    let join = |a: &[usize], b: &[usize]| -> Vec<usize> { a.iter().chain(b).copied().collect() };
    let trajectory_plan = StagePlan::new(
        &ctx,
        &join(&robot_train, &video_train),
        &join(&robot_val, &video_val),
        "trajectory module",
    )?;
    let action_plan = StagePlan::new(&ctx, &robot_train, &robot_val, "action module")?;
    let total = trajectory_plan.total + action_plan.total;

    let trajectory_stage = TrajectoryStage {
        config,
        normalizer: &normalizer,
        schedule: &schedule,
        episodes: &episodes,
    };
    let traj = ctx.run(
        &trajectory_stage,
        &trajectory_plan,
        options.resume,
        options.stop_after,
        (0, total),
        &mut options.progress,
        &mut |_, _| Ok(()),
    )?;
    let mut report = TrainReport {
        steps: traj.steps,
        total_steps: total,
        trajectory_steps: (traj.steps, trajectory_plan.total),
        action_steps: (0, action_plan.total),
        stopped_early: traj.stopped_early,
        last_loss: traj.last_loss,
        best_trajectory_val: traj.state.best_val_loss.zip(traj.state.best_step),
        best_action_val: None,
        history: (traj.state.history.clone(), Vec::new()),
        best_checkpoint: None,
        last_checkpoint: out.join(TRAJECTORY_LAST),
        train_episodes: trajectory_plan.train_labels.clone(),
        val_episodes: trajectory_plan.val_labels.clone(),
    };
    let Some((predictor, predictor_step)) = traj.best.filter(|_| !traj.stopped_early) else {
        return Ok(report);
    };

    let robot_windows: Vec<Window> = action_plan
        .train
        .iter()
        .chain(&action_plan.val)
        .copied()
        .collect();
    let predicted = predict_windows(
        &predictor,
        &episodes,
        &robot_windows,
        config,
        settings,
        &options.device,
    )?;
    let trajectory_weights = export_params(&predictor)?;
    let action_stage = ActionStage {
        config,
        schedule: &schedule,
        episodes: &episodes,
        predicted: &predicted,
    };
    let best_path = out.join(BEST_CHECKPOINT);
    let mut write_policy = |model: &TrajectoryActionModel, step: usize| {
        SkilHCheckpoint {
            path: best_path.clone(),
            meta: SkilHCheckpointMeta {
                format: CHECKPOINT_FORMAT.into(),
                version: CHECKPOINT_VERSION,
                config: config.clone(),
                normalizer: normalizer.clone(),
                spec_hash: options.spec_hash.clone(),
                trajectory_step: predictor_step,
                action_step: step,
            },
            trajectory: trajectory_weights.clone(),
            action: export_params(model)?,
        }
        .save(&best_path)
    };
    let action_resume = options.resume && out.join(ACTION_LAST).is_file();
    let action_stop = options
        .stop_after
        .map(|k| k.saturating_sub(trajectory_plan.total).max(1));
    let act = ctx.run(
        &action_stage,
        &action_plan,
        action_resume,
        action_stop,
        (trajectory_plan.total, total),
        &mut options.progress,
        &mut write_policy,
    )?;
    report.steps = trajectory_plan.total + act.steps;
    report.action_steps = (act.steps, action_plan.total);
    report.stopped_early = act.stopped_early;
    report.last_loss = act.last_loss;
    report.best_action_val = act.state.best_val_loss.zip(act.state.best_step);
    report.history.1 = act.state.history;
    report.last_checkpoint = out.join(ACTION_LAST);
    report.best_checkpoint = best_path.is_file().then_some(best_path);
    Ok(report)
}
