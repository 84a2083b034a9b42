//! Expert demonstrations: one episode of the scripted expert, recorded frame by frame, and a
//! whole dataset of them (what `skil collect` runs).

use std::path::Path;

use skil_core::dataset::{
    CameraMeta, DatasetError, DatasetHeader, DatasetMeta, DatasetWriter, EpisodeData, EpisodeInfo,
    spec_hash,
};
use skil_core::plugin::{EpisodeSetup, PluginError, Split};
use skil_core::spec::TaskSpec;

use crate::expert::ExpertStatus;
use crate::task::{GuardOutcome, SimTask};

/// Ticks an expert that finished its program may wait for the success predicate (objects
/// settling after a release).
const SETTLE_TICKS: u32 = 15;

/// How an expert episode went.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpertEpisode {
    /// The recorded frames (empty when not recording).
    pub data: Option<EpisodeData>,
    /// Whether the success predicate held.
    pub success: bool,
    /// Control ticks run.
    pub steps: u32,
    /// Why it failed, when it did.
    pub failure: Option<String>,
    /// Commands the guard refused.
    pub guard_rejections: u32,
    /// Commands the guard changed.
    pub guard_clamps: u32,
    /// Why the guard last refused a command.
    pub last_rejection: Option<String>,
}

/// Runs the expert for one episode of `setup` (recording camera frames, states and actions when
/// `record`). The episode ends at success, when a task object falls, when the expert fails a
/// phase, or at the spec's `max_steps`.
pub fn run_expert_episode(
    task: &mut SimTask,
    setup: &EpisodeSetup,
    record: bool,
) -> Result<ExpertEpisode, PluginError> {
    let mut state = task.reset(setup)?;
    let info = task.robot_info();
    let mut data = None;
    if record {
        let k = task.env().camera().intrinsics();
        let (w, h) = (k.width, k.height);
        data = Some(EpisodeData::new(
            w,
            h,
            info.state_dim,
            Some(info.action_dim),
            true,
        ));
    }
    let mut out = ExpertEpisode {
        data: None,
        success: false,
        steps: 0,
        failure: None,
        guard_rejections: 0,
        guard_clamps: 0,
        last_rejection: None,
    };
    let mut after_done = 0;
    for _ in 0..task.max_steps() {
        let frame = record.then(|| task.render());
        let (tick, status) = task.expert_tick(&state)?;
        out.steps += 1;
        match &tick.guard {
            GuardOutcome::Accepted => {}
            GuardOutcome::Clamped(_) => out.guard_clamps += 1,
            GuardOutcome::Rejected(reason) => {
                out.guard_rejections += 1;
                out.last_rejection = Some(reason.clone());
            }
        }
        if let (Some(d), Some(f)) = (data.as_mut(), frame.as_ref()) {
            d.push_frame(f, &tick.state.vector(), Some(&tick.action))
                .map_err(|e| PluginError::failed("collect", e.to_string()))?;
        }
        let st = task.status()?;
        if st.success {
            out.success = true;
            break;
        }
        if st.failed {
            out.failure = Some(
                task.env()
                    .object_fell()
                    .map(|o| format!("`{o}` fell off the table"))
                    .unwrap_or_else(|| "the task can no longer succeed".into()),
            );
            break;
        }
        match status {
            ExpertStatus::Failed(reason) => {
                out.failure = Some(reason);
                break;
            }
            ExpertStatus::Done => {
                after_done += 1;
                if after_done > SETTLE_TICKS {
                    let unmet: Vec<String> = task
                        .env()
                        .success()
                        .explain(task.env().world())
                        .into_iter()
                        .filter(|(_, ok)| !ok)
                        .map(|(d, _)| d)
                        .collect();
                    out.failure = Some(format!(
                        "the expert finished its phases but the task did not succeed (unmet: {})",
                        unmet.join("; ")
                    ));
                    break;
                }
            }
            ExpertStatus::Running { .. } => {}
        }
        state = task.state()?;
    }
    if !out.success && out.failure.is_none() {
        out.failure = Some(format!("no success within {} steps", task.max_steps()));
    }
    out.data = data;
    Ok(out)
}

/// What `collect` is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectOptions {
    /// Episodes to write (successful ones unless `keep_failures`).
    pub episodes: usize,
    /// Which instances.
    pub split: Split,
    /// The paper's situation.
    pub situation: u8,
    /// Seed of the first episode; episode k tries seeds `seed + k, seed + k + 1, …`.
    pub seed: u64,
    /// Keep failed episodes too (marked `success = false`).
    pub keep_failures: bool,
    /// Replace the dataset files in a non-empty folder.
    pub overwrite: bool,
    /// Give up after this many attempts in total.
    pub max_attempts: usize,
}

impl Default for CollectOptions {
    fn default() -> Self {
        Self {
            episodes: 10,
            split: Split::Train,
            situation: 0,
            seed: 0,
            keep_failures: false,
            overwrite: false,
            max_attempts: 0,
        }
    }
}

/// What `collect` did.
#[derive(Debug, Clone, PartialEq)]
pub struct CollectSummary {
    /// Episodes tried.
    pub attempts: usize,
    /// Of them, successful.
    pub successes: usize,
    /// Episodes written.
    pub written: usize,
    /// Frames written.
    pub frames: usize,
    /// Bytes of the episode files.
    pub bytes: u64,
    /// The metadata.
    pub meta: DatasetMeta,
    /// The failures: seed and reason.
    pub failures: Vec<(u64, String)>,
}

/// Runs the expert until `options.episodes` episodes are written to `out`, calling `progress`
/// after each attempt with (written, attempts). Seeds are tried in order from `options.seed`, so
/// the same spec and options give byte-identical datasets.
pub fn collect(
    spec: &TaskSpec,
    task: &mut SimTask,
    out: &Path,
    options: &CollectOptions,
    mut progress: impl FnMut(usize, usize, &ExpertEpisode),
) -> Result<CollectSummary, CollectError> {
    let info = task.robot_info();
    let (k, e) = spec.camera_model().ok_or_else(|| {
        CollectError::Plugin(PluginError::failed("collect", "the spec has no [camera]"))
    })?;
    let header = DatasetHeader::new(
        &spec_hash(spec)?,
        &spec.task.name,
        task.robot_plugin(),
        CameraMeta::new(&k, &e),
        info.state_dim,
        info.action_dim,
    );
    let mut writer = DatasetWriter::create(out, header, options.overwrite)?;
    let max_attempts = if options.max_attempts == 0 {
        options.episodes * 3 + 10
    } else {
        options.max_attempts
    };
    let mut summary = CollectSummary {
        attempts: 0,
        successes: 0,
        written: 0,
        frames: 0,
        bytes: 0,
        meta: writer.meta().clone(),
        failures: Vec::new(),
    };
    let mut seed = options.seed;
    while summary.written < options.episodes && summary.attempts < max_attempts {
        let setup = EpisodeSetup {
            seed,
            split: options.split,
            situation: options.situation,
            instance: None,
        };
        let ep = run_expert_episode(task, &setup, true)?;
        summary.attempts += 1;
        if ep.success {
            summary.successes += 1;
        } else if let Some(f) = &ep.failure {
            summary.failures.push((seed, f.clone()));
        }
        if (ep.success || options.keep_failures)
            && let Some(data) = &ep.data
        {
            let labels = task.env().segments().labels();
            let entry = writer.write_episode(
                data,
                EpisodeInfo {
                    embodiment: task.robot_plugin().to_string(),
                    seed: Some(seed),
                    split: Some(split_name(options.split).into()),
                    situation: Some(options.situation),
                    success: Some(ep.success),
                    labels: Some(labels),
                },
            )?;
            summary.frames += entry.frames;
            summary.bytes += std::fs::metadata(out.join(&entry.file))
                .map(|m| m.len())
                .unwrap_or(0);
            summary.written += 1;
        }
        progress(summary.written, summary.attempts, &ep);
        seed += 1;
    }
    summary.meta = writer.finish();
    if summary.written < options.episodes {
        return Err(CollectError::TooManyFailures {
            written: summary.written,
            wanted: options.episodes,
            attempts: summary.attempts,
            last: summary
                .failures
                .last()
                .map(|(s, f)| format!("seed {s}: {f}"))
                .unwrap_or_default(),
        });
    }
    Ok(summary)
}

/// `train` or `test`.
pub fn split_name(split: Split) -> &'static str {
    match split {
        Split::Train => "train",
        Split::Test => "test",
    }
}

/// Why collecting stopped.
#[derive(Debug, thiserror::Error)]
pub enum CollectError {
    /// Writing the dataset failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A plugin (robot, simulator) failed.
    #[error(transparent)]
    Plugin(#[from] PluginError),
    /// The expert failed too often.
    #[error(
        "only {written} of {wanted} successful episodes after {attempts} attempts (last failure: {last})"
    )]
    TooManyFailures {
        /// Episodes written.
        written: usize,
        /// Episodes asked for.
        wanted: usize,
        /// Attempts made.
        attempts: usize,
        /// The last failure.
        last: String,
    },
}
