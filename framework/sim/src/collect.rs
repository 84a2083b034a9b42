//! Expert demonstrations: one episode of the scripted expert, recorded frame by frame, and a
//! whole dataset of them (what `skil collect` runs).

use std::path::Path;

use skil_core::plugin::{EpisodeSetup, PluginError, RobotInfo, Split};
use skil_core::spec::TaskSpec;
use skil_core::types::SegmentLabels;
use skil_dataset::{
    CameraMeta, DatasetError, DatasetHeader, DatasetMeta, DatasetWriter, EpisodeData, EpisodeInfo,
    dataset_hash,
};
use skil_runtime::{EpisodeEnd, RecordLayout, Runtime};

use crate::embodiment::Embodiment;
use crate::expert::ExpertStatus;
use crate::run::SimRun;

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

/// The sizes of the frames `run` records: its camera's image, its robot's state and action
/// (none for a human embodiment, whose episodes are videos).
pub fn record_layout(run: &SimRun) -> RecordLayout {
    let k = *run.env().camera().intrinsics();
    let robot = run.embodiment() == Embodiment::Robot;
    RecordLayout {
        width: k.width,
        height: k.height,
        state_dim: if robot { run.robot_info().state_dim } else { 0 },
        action_dim: robot.then_some(run.robot_info().action_dim),
        segmentation: true,
    }
}

/// Runs the expert for one episode of `setup` (recording camera frames, states and actions when
/// `record`). The episode ends at success, when a task object falls, when the expert fails a
/// phase, or at the spec's `max_steps`.
pub fn run_expert_episode(
    run: &mut SimRun,
    setup: &EpisodeSetup,
    record: bool,
) -> Result<ExpertEpisode, PluginError> {
    run_expert_episode_with(run, setup, record, |_| {})
}

/// [`run_expert_episode`], calling `on_tick` with the runtime after every tick (to read its
/// camera frame, command or metrics).
pub fn run_expert_episode_with(
    run: &mut SimRun,
    setup: &EpisodeSetup,
    record: bool,
    mut on_tick: impl FnMut(&Runtime),
) -> Result<ExpertEpisode, PluginError> {
    let progress = run.expert().cloned().ok_or_else(|| {
        PluginError::failed("sim", "the task spec has no [[expert.phase]] program")
    })?;
    let layout = record.then(|| record_layout(run));
    let rt = run.runtime_mut();
    rt.record_episodes(layout);
    let (clamps, rejections) = guard_counts(rt);
    rt.reset_episode(setup.clone())
        .map_err(|e| PluginError::failed("sim", e))?;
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
    loop {
        let end = run.runtime_mut().tick();
        out.steps += 1;
        on_tick(run.runtime());
        match &end {
            Some(EpisodeEnd::Success) => {
                out.success = true;
                break;
            }
            Some(EpisodeEnd::Failed) => {
                out.failure = Some(
                    run.env()
                        .object_fell()
                        .map(|o| format!("`{o}` fell off the table"))
                        .unwrap_or_else(|| "the task can no longer succeed".into()),
                );
                break;
            }
            // A plugin (robot, simulator, the expert's action mapping) failed: not a failed
            // demonstration but an error of the run.
            Some(EpisodeEnd::Fault(reason)) => return Err(PluginError::failed("sim", reason)),
            Some(EpisodeEnd::Timeout) | None => {}
        }
        match progress.status() {
            ExpertStatus::Failed(reason) => {
                out.failure = Some(reason);
                break;
            }
            ExpertStatus::Done => {
                after_done += 1;
                if after_done > SETTLE_TICKS {
                    let env = run.env();
                    let unmet: Vec<String> = env
                        .success()
                        .explain(env.world())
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
        if end.is_some() {
            break;
        }
    }
    if !out.success && out.failure.is_none() {
        out.failure = Some(format!("no success within {} steps", run.max_steps()));
    }
    let rt = run.runtime_mut();
    let (clamps_now, rejections_now) = guard_counts(rt);
    out.guard_clamps = (clamps_now - clamps) as u32;
    out.guard_rejections = (rejections_now - rejections) as u32;
    out.last_rejection = rt.last_rejection().map(str::to_string);
    out.data = rt.take_recording();
    Ok(out)
}

/// The guard's clamp and rejection counts of the runtime so far.
fn guard_counts(rt: &Runtime) -> (u64, u64) {
    let m = rt.metrics();
    (m.counter("guard_clamp"), m.counter("guard_reject"))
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
    /// Add the episodes after those of the dataset already in the folder (same task, spec,
    /// robot and camera), e.g. human videos after robot demonstrations.
    pub append: bool,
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
            append: false,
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
    task: &mut SimRun,
    out: &Path,
    options: &CollectOptions,
    mut progress: impl FnMut(usize, usize, &ExpertEpisode),
) -> Result<CollectSummary, CollectError> {
    let header = dataset_header(spec, task.robot_plugin(), task.robot_info())?;
    let mut writer = if options.append && out.join(skil_dataset::META_FILE).is_file() {
        DatasetWriter::append(out, header)?
    } else {
        DatasetWriter::create(out, header, options.overwrite)?
    };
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
            let who = task.embodiment().recorded_name(task.robot_plugin());
            let info = episode_info(&who, &setup, ep.success, Some(labels));
            let entry = writer.write_episode(data, info)?;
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

/// The header of a dataset of `spec`'s episodes by the robot plugin `robot` (named as in the
/// spec) with `info`'s dimensions.
pub fn dataset_header(
    spec: &TaskSpec,
    robot: &str,
    info: &RobotInfo,
) -> Result<DatasetHeader, CollectError> {
    let (k, e) = spec.camera_model().ok_or_else(|| {
        CollectError::Plugin(PluginError::failed("collect", "the spec has no [camera]"))
    })?;
    Ok(DatasetHeader::new(
        &dataset_hash(spec)?,
        &spec.task.name,
        robot,
        CameraMeta::new(&k, &e),
        info.state_dim,
        info.action_dim,
    )
    .with_fps(spec.task.control_hz)
    .with_task_text(&spec.task.description))
}

/// What a dataset records about a simulated episode of `setup` by `robot`.
pub fn episode_info(
    robot: &str,
    setup: &EpisodeSetup,
    success: bool,
    labels: Option<SegmentLabels>,
) -> EpisodeInfo {
    EpisodeInfo {
        embodiment: robot.to_string(),
        seed: Some(setup.seed),
        split: Some(split_name(setup.split).into()),
        situation: Some(setup.situation),
        success: Some(success),
        labels,
    }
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
