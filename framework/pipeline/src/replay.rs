//! Open-loop replay (`skil replay SPEC --checkpoint C --dataset DIR`): the policy is given each
//! recorded frame of the demonstrations, exactly as training saw it (the dataset's descriptors
//! and states, Diffusion Policy's padding at the start), and its first predicted action is
//! compared with the action the demonstration took there.
//!
//! This separates two ways a closed-loop evaluation can fail. A policy whose open-loop error is
//! large on its own training demonstrations has not learned them (capacity, training, or a
//! representation that hides what matters); one whose open-loop error is small but which fails
//! in closed loop drifts into states the demonstrations never showed (compounding error, which
//! noise-injected demonstrations address). The error is reported over the tenths of the
//! episodes, so a phase that is learned badly (a grasp, a release) stands out.
//!
//! The action is read in the robot's action space; for absolute Franka actions `[x, y, z, q,
//! width]` the report gives the position error (first three values, metres) and the error of
//! the last value (the gripper width).

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use serde::Serialize;
use skil_core::types::{ObsFrame, ObsWindow};
use skil_dataset::Dataset;

use crate::Pipeline;
use crate::describe::descriptors;
use crate::eval::{load_policy, reads_camera, reads_descriptors};
use crate::spec::{dt, extractor, load_reference, load_spec, reference_path};

/// Parts of an episode in [`ReplayReport::by_phase`].
pub const PHASES: usize = 10;

/// What to replay.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    /// Task spec (TOML).
    pub spec: PathBuf,
    /// The trained policy.
    pub checkpoint: PathBuf,
    /// The demonstrations.
    pub dataset: PathBuf,
    /// The reference (default: beside the dataset).
    pub reference: Option<PathBuf>,
    /// Replay only the first this many episodes (default: all).
    pub episodes: Option<usize>,
    /// Replay only the first this many frames of each episode (default: all); 1 measures just
    /// the start, where every episode begins from the same state.
    pub frames: Option<usize>,
}

/// At the first frame of every episode the robot is in the same state; only the scene — seen
/// through the keypoints — tells the episodes apart. How far the demonstrations' chunk ends lie
/// from their mean (their spread) against how far the predicted ones do says whether the policy
/// reacts to the scene at all.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct StartSpread {
    /// Episodes.
    pub episodes: usize,
    /// RMS distance of the demonstrated chunk-end positions from their mean, metres.
    pub demonstrated: f64,
    /// RMS distance of the predicted chunk-end positions from their mean, metres.
    pub predicted: f64,
    /// Mean distance between predicted and demonstrated chunk-end positions, metres.
    pub error: f64,
}

/// A predicted and a demonstrated position.
type Pair = ([f64; 3], [f64; 3]);

impl StartSpread {
    fn of(pairs: &[Pair]) -> Self {
        if pairs.is_empty() {
            return Self::default();
        }
        let n = pairs.len() as f64;
        let spread = |pick: &dyn Fn(&Pair) -> [f64; 3]| {
            let mean: Vec<f64> = (0..3)
                .map(|i| pairs.iter().map(|p| pick(p)[i]).sum::<f64>() / n)
                .collect();
            (pairs
                .iter()
                .map(|p| (0..3).map(|i| (pick(p)[i] - mean[i]).powi(2)).sum::<f64>())
                .sum::<f64>()
                / n)
                .sqrt()
        };
        Self {
            episodes: pairs.len(),
            demonstrated: spread(&|p| p.1),
            predicted: spread(&|p| p.0),
            error: pairs
                .iter()
                .map(|(a, b)| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt())
                .sum::<f64>()
                / n,
        }
    }
}

fn xyz(a: &[f32]) -> [f64; 3] {
    std::array::from_fn(|i| a.get(i).map_or(0.0, |v| f64::from(*v)))
}

/// One frame's errors, metres (positions) and action units (the last value).
#[derive(Debug, Clone, Copy)]
struct Sample {
    phase: usize,
    /// ‖predicted − demonstrated‖ of the position, first action of the chunk.
    first: f64,
    /// The same for the chunk's last executed action against the demonstration that many
    /// frames on.
    last_step: f64,
    /// ‖demonstrated − current state‖ of the position at the chunk's last executed action: the
    /// error of a policy that holds still.
    hold: f64,
    /// |predicted − demonstrated| of the last action value (the gripper), first action.
    grip: f64,
}

/// Errors of a set of frames.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct ActionErrors {
    /// Frames counted.
    pub frames: usize,
    /// Mean distance between the first predicted and the demonstrated position (the first three
    /// action values), metres.
    pub position_mean: f64,
    /// 90th percentile of that distance, metres.
    pub position_p90: f64,
    /// Mean distance at the chunk's last executed action (`T_a − 1` frames on), metres: where
    /// the policy means to go.
    pub chunk_end_mean: f64,
    /// The same distance for a policy that holds its current position: the yardstick the chunk
    /// end should beat by far.
    pub hold_mean: f64,
    /// Mean absolute error of the last action value (the gripper command).
    pub last_mean: f64,
}

impl ActionErrors {
    fn of(samples: &[Sample]) -> Self {
        if samples.is_empty() {
            return Self::default();
        }
        let mut pos: Vec<f64> = samples.iter().map(|s| s.first).collect();
        pos.sort_by(f64::total_cmp);
        let n = samples.len() as f64;
        let mean = |f: &dyn Fn(&Sample) -> f64| samples.iter().map(f).sum::<f64>() / n;
        Self {
            frames: samples.len(),
            position_mean: pos.iter().sum::<f64>() / n,
            position_p90: pos[((pos.len() - 1) as f64 * 0.9).round() as usize],
            chunk_end_mean: mean(&|s| s.last_step),
            hold_mean: mean(&|s| s.hold),
            last_mean: mean(&|s| s.grip),
        }
    }
}

/// Distance between the first three values of `a` and `b`.
fn position_distance(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .take(3)
        .map(|(p, d)| f64::from(p - d).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// What [`replay`] measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    /// The task.
    pub task: String,
    /// The checkpoint.
    pub checkpoint: PathBuf,
    /// The dataset.
    pub dataset: PathBuf,
    /// All frames.
    pub all: ActionErrors,
    /// Per tenth of the episodes.
    pub by_phase: Vec<ActionErrors>,
    /// Per episode, with its label.
    pub per_episode: Vec<(String, ActionErrors)>,
    /// The chunk ends predicted at the first frame of every episode.
    pub start: StartSpread,
}

/// Replays the dataset's demonstrations through the policy, open loop.
pub fn replay(pipeline: &Pipeline, args: &ReplayOptions) -> anyhow::Result<ReplayReport> {
    let registry = pipeline.registry();
    let spec = load_spec(pipeline, &args.spec)?;
    let section = spec
        .policy
        .as_ref()
        .context("the spec has no [policy] section")?;
    let data = Dataset::open(&args.dataset)?;
    let plugin = spec.plugin_name(&section.plugin);
    let cache = if reads_descriptors(pipeline, &plugin) {
        let mut features = extractor(&spec, registry)?;
        let ref_path = reference_path(&spec, args.reference.as_deref(), Some(&args.dataset));
        let reference = load_reference(&spec, &ref_path, features.as_ref())?;
        Some(
            descriptors(
                &spec,
                &data,
                features.as_mut(),
                &reference,
                pipeline.reporter(),
            )?
            .0,
        )
    } else {
        None
    };
    let checkpoint = crate::checkpoint_compat::check(pipeline, &spec, &args.checkpoint, false)?;
    let mut policy = load_policy(pipeline, &spec, &checkpoint)?;
    let horizon = policy.info().obs_horizon;
    let camera = reads_camera(pipeline, &plugin);
    let step = dt(&spec);
    // Demonstrations only: a video of another embodiment has no actions to compare with.
    let demonstrations: Vec<usize> = (0..data.len())
        .filter(|&i| data.meta().episodes[i].is_demonstration())
        .collect();
    let count = args
        .episodes
        .unwrap_or(demonstrations.len())
        .min(demonstrations.len());
    let mut samples: Vec<Sample> = Vec::new();
    let mut per_episode = Vec::with_capacity(count);
    let mut starts = Vec::with_capacity(count);
    for &index in &demonstrations[..count] {
        let episode = data.load_episode(index)?;
        let frames = episode.frames();
        let replayed = args.frames.unwrap_or(frames).min(frames);
        policy.reset();
        let mut window = ObsWindow::new(horizon);
        let mut of_episode = Vec::with_capacity(frames);
        for t in 0..replayed {
            let camera = if camera {
                Some(Arc::new(data.camera_frame(index, &episode, t, step)?))
            } else {
                None
            };
            window.push(ObsFrame {
                descriptors: cache.as_ref().map(|c| c.episodes()[index].frame(t)),
                robot_state: episode.state_at(t).to_vec(),
                stamp: t as f64 * step,
                camera,
            });
            let chunk = policy
                .act(&window)
                .with_context(|| format!("episode {index}, frame {t}"))?;
            let predicted = chunk.step(0);
            let action = |k: usize| {
                episode
                    .action_at(k.min(frames - 1))
                    .with_context(|| format!("episode {index} has no actions"))
            };
            let demonstrated = action(t)?;
            let k = chunk.steps() - 1;
            let ahead = action(t + k)?;
            let sample = Sample {
                phase: (t * PHASES / frames).min(PHASES - 1),
                first: position_distance(predicted, demonstrated),
                last_step: position_distance(chunk.step(k), ahead),
                hold: position_distance(episode.state_at(t), ahead),
                grip: f64::from(
                    (predicted.last().copied().unwrap_or(0.0)
                        - demonstrated.last().copied().unwrap_or(0.0))
                    .abs(),
                ),
            };
            if t == 0 {
                starts.push((xyz(chunk.step(k)), xyz(ahead)));
            }
            samples.push(sample);
            of_episode.push(sample);
        }
        per_episode.push((format!("episode_{index:05}"), ActionErrors::of(&of_episode)));
    }
    let pick = |keep: &dyn Fn(usize) -> bool| -> Vec<Sample> {
        samples.iter().filter(|s| keep(s.phase)).copied().collect()
    };
    Ok(ReplayReport {
        task: spec.task.name.clone(),
        checkpoint: args.checkpoint.clone(),
        dataset: args.dataset.clone(),
        all: ActionErrors::of(&pick(&|_| true)),
        by_phase: (0..PHASES)
            .map(|k| ActionErrors::of(&pick(&|p| p == k)))
            .collect(),
        per_episode,
        start: StartSpread::of(&starts),
    })
}

impl ReplayReport {
    /// The report as pretty-printed JSON.
    pub fn json(&self) -> anyhow::Result<String> {
        Ok(serde_json::to_string_pretty(self)?)
    }

    /// The report as Markdown.
    pub fn markdown(&self) -> String {
        let row = |name: &str, e: &ActionErrors| {
            format!(
                "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.4} |\n",
                e.frames,
                1000.0 * e.position_mean,
                1000.0 * e.position_p90,
                1000.0 * e.chunk_end_mean,
                1000.0 * e.hold_mean,
                e.last_mean
            )
        };
        let head = "| frames | n | first action: mean (mm) | p90 (mm) | chunk end: mean (mm) | \
                    holding still (mm) | last value mean abs |\n|---|---|---|---|---|---|---|\n";
        let mut out = format!(
            "# Open-loop replay: {}\n\nCheckpoint `{}` on the demonstrations of `{}`: the \
             predicted position against the demonstrated one at every frame, for the first action \
             of the chunk and for its last executed one; *holding still* is the error of a policy \
             that stays where the robot is, at the chunk's end.\n\n{head}",
            self.task,
            self.checkpoint.display(),
            self.dataset.display()
        );
        out += &row("all", &self.all);
        out += &format!(
            "\nAt the first frame ({} episodes, all from the same robot state): the demonstrated \
             chunk ends lie {:.1} mm (RMS) from their mean, the predicted ones {:.1} mm; \
             predicted against demonstrated {:.1} mm.\n",
            self.start.episodes,
            1000.0 * self.start.demonstrated,
            1000.0 * self.start.predicted,
            1000.0 * self.start.error
        );
        out += &format!("\n## Over the episode\n\n{head}");
        for (k, e) in self.by_phase.iter().enumerate() {
            out += &row(
                &format!("{}–{} %", k * 100 / PHASES, (k + 1) * 100 / PHASES),
                e,
            );
        }
        out += &format!("\n## Per episode\n\n{head}");
        for (label, e) in &self.per_episode {
            out += &row(label, e);
        }
        out
    }
}
