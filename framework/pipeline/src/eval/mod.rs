//! Eval: a trained policy in the simulator, through the runtime (camera → features →
//! keypoints → policy → guard → robot → physics → success), and a report (Markdown + JSON):
//! success per split and situation with a 95 % interval, mean steps, guard interventions,
//! per-stage latency; optionally a GIF per episode and a dataset of the episodes. With
//! [`EvalOptions::expert`] it evaluates the spec's scripted expert, as a policy under the same
//! runtime that `collect` drives.

mod report;

use std::path::{Path, PathBuf};

use anyhow::Context;
use skil_core::plugin::{Environment, EpisodeSetup, PluginContext, Policy, Split, kind};
use skil_core::spec::TaskSpec;
use skil_core::types::RgbImage;
use skil_dataset::DatasetWriter;
use skil_keypoints::{DepthConfig, KeypointPerception};
use skil_runtime::{EpisodeEnd, LatestFrame, PolicyPlugin, Runtime, Supplied};
use skil_sim::SimSpec;

pub use report::{
    Cell, EpisodeResult, EvalReport, InstanceCell, REPORT_JSON, REPORT_MD, STAGES, StageLatency,
    markdown, stage_latency, wilson95, write_report,
};

use crate::Pipeline;
use crate::checkpoint_compat::CheckedCheckpoint;
use crate::overlay::{draw_paths, write_gif};
use crate::report::{ProgressEvent, Stage, StageReport};
use crate::spec::{extractor, load_reference, load_spec, reference_path};
use crate::trainable::DatasetNeeds;
use report::instance_cells;

/// What to evaluate and where to write the report (`skil eval`).
#[derive(Debug, Clone, PartialEq)]
pub struct EvalOptions {
    /// Task spec (TOML).
    pub spec: PathBuf,
    /// The trained policy (the best checkpoint of a training run); `None` with `expert`.
    pub checkpoint: Option<PathBuf>,
    /// Evaluate the spec's scripted expert (its `[[expert.phase]]` program run as the policy)
    /// instead of a checkpoint; needs `out`.
    pub expert: bool,
    /// Also write every evaluated episode (frames, states, actions) as a dataset into this
    /// folder, in the format `collect` writes demonstrations in.
    pub record: Option<PathBuf>,
    /// The reference the policy was trained with (default: beside the checkpoint's dataset,
    /// `CKPT/../../reference.safetensors`).
    pub reference: Option<PathBuf>,
    /// Episodes per split and situation (≥ 1). Episode k uses instance ⌊k / E⌋ of the split's
    /// list (E = `[policy.eval] episodes_per_instance`).
    pub episodes: usize,
    /// Episodes per object instance before the next one (default: `[policy.eval]
    /// episodes_per_instance`).
    pub episodes_per_instance: Option<u64>,
    /// Index of the instance (in the split's list, below its length) the first episode uses.
    pub first_instance: usize,
    /// Only this split (default: both).
    pub split: Option<Split>,
    /// The situation (0–3).
    pub situation: u8,
    /// End an episode as a timeout after this many ticks (default: `[task] max_steps`).
    pub max_steps: Option<u32>,
    /// Seed of the first evaluation episode.
    pub seed: u64,
    /// Report folder (default: beside the checkpoint, `CKPT/../eval`).
    pub out: Option<PathBuf>,
    /// Write a GIF of every episode.
    pub gifs: bool,
    /// Replace an existing report (and GIFs) in the report folder.
    pub overwrite: bool,
    /// Evaluate a checkpoint trained with an earlier version of this spec whose dimensions and
    /// network settings still match (it warns instead of refusing).
    pub allow_spec_change: bool,
}

impl EvalOptions {
    /// 10 episodes per split of `checkpoint` from seed 10 000, situation 0.
    pub fn new(spec: impl Into<PathBuf>, checkpoint: impl Into<PathBuf>) -> Self {
        Self {
            spec: spec.into(),
            checkpoint: Some(checkpoint.into()),
            expert: false,
            record: None,
            reference: None,
            episodes: 10,
            episodes_per_instance: None,
            first_instance: 0,
            split: None,
            situation: 0,
            max_steps: None,
            seed: 10_000,
            out: None,
            gifs: false,
            overwrite: false,
            allow_spec_change: false,
        }
    }

    /// 10 episodes per split of the spec's scripted expert from seed 10 000, situation 0,
    /// reported into `out`.
    pub fn expert(spec: impl Into<PathBuf>, out: impl Into<PathBuf>) -> Self {
        let mut options = Self::new(spec, PathBuf::new());
        options.checkpoint = None;
        options.expert = true;
        options.out = Some(out.into());
        options
    }

    /// The same, also recording every episode as a dataset into `dir`.
    pub fn record(mut self, dir: impl Into<PathBuf>) -> Self {
        self.record = Some(dir.into());
        self
    }

    /// The same with `episodes` episodes per split.
    pub fn episodes(mut self, episodes: usize) -> Self {
        self.episodes = episodes;
        self
    }

    /// The same on `split` only.
    pub fn split(mut self, split: Split) -> Self {
        self.split = Some(split);
        self
    }

    /// The same with episodes of at most `ticks` ticks.
    pub fn max_steps(mut self, ticks: u32) -> Self {
        self.max_steps = Some(ticks);
        self
    }

    /// The same with the report in `out`.
    pub fn out(mut self, out: impl Into<PathBuf>) -> Self {
        self.out = Some(out.into());
        self
    }

    /// The same, replacing an existing report.
    pub fn overwrite(mut self, overwrite: bool) -> Self {
        self.overwrite = overwrite;
        self
    }
}

/// Evaluates the checkpoint and writes the report (`report.md`, `report.json`) into the
/// report folder.
pub fn eval(pipeline: &Pipeline, args: &EvalOptions) -> anyhow::Result<EvalReport> {
    let mut spec = load_spec(pipeline, &args.spec)?;
    if let Some(n) = args.max_steps {
        spec.task.max_steps = n;
    }
    if let Some(e) = args.episodes_per_instance
        && let Some(policy) = spec.policy.as_mut()
    {
        policy
            .eval
            .get_or_insert_with(Default::default)
            .episodes_per_instance = e as usize;
    }
    let splits = match args.split {
        Some(s) => vec![s],
        None => vec![Split::Train, Split::Test],
    };
    if args.expert && args.out.is_none() {
        anyhow::bail!("evaluating the scripted expert needs a report folder (--out)");
    }
    let checkpoint_path = match (&args.checkpoint, args.expert) {
        (Some(path), false) => Some(path.as_path()),
        (_, true) => None,
        (None, false) => anyhow::bail!("nothing to evaluate: give a checkpoint or the expert"),
    };
    let reference = args
        .reference
        .clone()
        .or_else(|| checkpoint_path.and_then(reference_beside));
    let out = args.out.clone().unwrap_or_else(|| {
        checkpoint_path
            .and_then(Path::parent)
            .map_or_else(|| PathBuf::from("."), |d| d.join("eval"))
    });
    check_first_instance(&spec, &splits, args.first_instance)?;
    let mut outputs = vec![out.join(REPORT_JSON), out.join(REPORT_MD)];
    if args.gifs {
        for &split in &splits {
            outputs.extend(
                (0..args.episodes)
                    .map(|k| out.join(gif_name(split, args.situation, args.seed + k as u64))),
            );
        }
    }
    if !args.overwrite {
        crate::outputs::refuse_existing(&outputs, "--overwrite to replace it")?;
    }
    let (mut rt, policy) = match checkpoint_path {
        Some(path) => {
            let checkpoint =
                crate::checkpoint_compat::check(pipeline, &spec, path, args.allow_spec_change)?;
            let rt = policy_runtime(pipeline, &spec, &checkpoint, reference.as_deref())?;
            (rt, checkpoint.path.display().to_string())
        }
        None => (
            expert_runtime(pipeline, &spec)?,
            "the scripted expert".to_string(),
        ),
    };
    pipeline.attach_observers(&mut rt)?;
    let mut report = evaluate(
        pipeline,
        &spec,
        &mut rt,
        &policy,
        &splits,
        args.situation,
        Episodes {
            count: args.episodes,
            seed: args.seed,
            first_instance: args.first_instance,
        },
        Outputs {
            gifs: args.gifs.then_some(out.as_path()),
            record: args.record.as_deref(),
            overwrite: args.overwrite,
        },
    )?;
    let (json, md) = write_report(&report, &out)?;
    report.files = vec![md, json];
    pipeline.reporter().stage_done(StageReport::Eval(&report));
    Ok(report)
}

/// The reference of the dataset a checkpoint was trained on, by the layout `skil train` writes
/// (`DATASET/policy/best.safetensors` beside `DATASET/reference.safetensors`).
pub fn reference_beside(checkpoint: &Path) -> Option<PathBuf> {
    checkpoint
        .parent()
        .and_then(Path::parent)
        .map(|d| d.join("reference.safetensors"))
}

/// The GIF of one episode in the report folder.
fn gif_name(split: Split, situation: u8, seed: u64) -> String {
    let split = skil_sim::collect::split_name(split);
    format!("{split}_s{situation}_seed{seed}.gif")
}

/// The number of object instances `split` cycles through (see
/// [`SimSpec::split_instance_count`]; 1 for a spec the simulator does not read).
pub fn split_instance_count(spec: &TaskSpec, split: Split) -> usize {
    SimSpec::from_task(spec).map_or(1, |s| s.split_instance_count(split))
}

/// Fails when `first` is no instance index of every split in `splits`: later episodes wrap
/// around the list, but a first index past its end names an instance that does not exist.
fn check_first_instance(spec: &TaskSpec, splits: &[Split], first: usize) -> anyhow::Result<()> {
    // Only the simulator's instance lists are known here; a remote env takes the index modulo
    // its own instance count (`EnvDescription.test_instances`).
    if crate::remote::is_remote(spec) {
        return Ok(());
    }
    let Ok(sim) = SimSpec::from_task(spec) else {
        return Ok(());
    };
    for &split in splits {
        let count = sim.split_instance_count(split);
        if first >= count {
            anyhow::bail!(
                "--first-instance {first}: the {} split of {} has {count} object instance{} \
                 (indices 0..={})",
                skil_sim::collect::split_name(split),
                spec.path().display(),
                if count == 1 { "" } else { "s" },
                count - 1
            );
        }
    }
    Ok(())
}

/// Which episodes an evaluation runs on each split.
#[derive(Debug, Clone, Copy)]
pub struct Episodes {
    /// Episodes per split.
    pub count: usize,
    /// Seed of the first; episode k has seed `seed + k`.
    pub seed: u64,
    /// Instance index of the first; episode k uses `first_instance + ⌊k / E⌋` (E =
    /// `[policy.eval] episodes_per_instance`), modulo the split's instance count.
    pub first_instance: usize,
}

/// What an evaluation writes besides its report.
#[derive(Debug, Clone, Copy)]
pub struct Outputs<'a> {
    /// A GIF per episode into this folder.
    pub gifs: Option<&'a Path>,
    /// Every episode as a dataset into this folder.
    pub record: Option<&'a Path>,
    /// Replace a dataset already in `record`.
    pub overwrite: bool,
}

/// Evaluates the policy of `rt` (named `policy` in the report: a checkpoint, or the expert) on
/// `episodes` of each split at `situation`; writes GIFs and a dataset when `outputs` asks, but
/// no report.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    pipeline: &Pipeline,
    spec: &TaskSpec,
    rt: &mut Runtime,
    policy: &str,
    splits: &[Split],
    situation: u8,
    episodes: Episodes,
    outputs: Outputs<'_>,
) -> anyhow::Result<EvalReport> {
    let gifs = outputs.gifs;
    let mut recorder = match outputs.record {
        Some(dir) => Some(EpisodeRecording::create(spec, rt, dir, outputs.overwrite)?),
        None => None,
    };
    if let Some(dir) = gifs {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let dt = 1.0 / spec.task.control_hz;
    let per_instance = spec
        .policy
        .as_ref()
        .and_then(|p| p.eval.as_ref())
        .map_or(1, |e| e.episodes_per_instance.max(1));
    // Parsed once: `name instance` labels of each episode (none for a spec the simulator does
    // not read).
    let sim = SimSpec::from_task(spec).ok();
    let mut results = Vec::new();
    let reporter = pipeline.reporter();
    let total = (splits.len() * episodes.count) as u64;
    for &split in splits {
        let mut succeeded = 0;
        for k in 0..episodes.count {
            let instance = episodes.first_instance + k / per_instance;
            let setup = EpisodeSetup {
                seed: episodes.seed + k as u64,
                split,
                situation,
                instance: Some(instance),
            };
            let mut frames: Vec<RgbImage> = Vec::new();
            let (end, steps) = match rt.reset_episode(setup.clone()) {
                Err(e) => (EpisodeEnd::Fault(e.to_string()), 0),
                Ok(()) => loop {
                    let end = rt.tick();
                    if gifs.is_some() {
                        // What the policy predicted (SKIL-H: keypoint trajectories), drawn in.
                        let paths = rt
                            .world_mut()
                            .get_resource_mut::<PolicyPlugin>()
                            .map(|mut p| p.get().predicted_paths())
                            .unwrap_or_default();
                        if let Some(f) = rt
                            .world()
                            .get::<LatestFrame>(rt.camera_entity())
                            .and_then(|f| f.0.as_ref())
                        {
                            frames.push(if paths.is_empty() {
                                f.rgb.clone()
                            } else {
                                draw_paths(f, &paths)
                            });
                        }
                    }
                    if let Some(end) = end {
                        break (end, rt.world().resource::<skil_runtime::Clock>().tick);
                    }
                },
            };
            let split_name = skil_sim::collect::split_name(split).to_string();
            let success = end == EpisodeEnd::Success;
            if let Some(r) = recorder.as_mut() {
                r.write(rt, &setup, success)?;
            }
            if let Some(dir) = gifs {
                let gif = dir.join(gif_name(split, situation, setup.seed));
                write_gif(&frames, dt, &gif)?;
            }
            succeeded += usize::from(success);
            reporter.progress(&ProgressEvent {
                stage: Stage::Eval,
                done: results.len() as u64 + 1,
                total,
                message: &format!("{split_name}: {succeeded}/{} succeeded", k + 1),
            });
            results.push(EpisodeResult {
                split: split_name,
                situation,
                seed: setup.seed,
                instances: sim
                    .as_ref()
                    .map_or_else(String::new, |s| s.instance_names(split, instance)),
                instance_index: instance,
                success,
                end: match &end {
                    EpisodeEnd::Success => "success".into(),
                    EpisodeEnd::Timeout => "timeout".into(),
                    EpisodeEnd::Failed => "failed".into(),
                    EpisodeEnd::Fault(r) => format!("fault: {r}"),
                },
                steps,
            });
        }
    }
    reporter.progress_done(Stage::Eval);
    if let Some(r) = recorder {
        r.writer.finish();
    }
    let mut cells = Vec::new();
    for &split in splits {
        let name = skil_sim::collect::split_name(split);
        let of: Vec<&EpisodeResult> = results.iter().filter(|r| r.split == name).collect();
        let k = of.iter().filter(|r| r.success).count();
        cells.push(Cell {
            split: name.into(),
            situation,
            episodes: of.len(),
            successes: k,
            rate: k as f64 / of.len().max(1) as f64,
            ci95: wilson95(k, of.len()),
            mean_steps: of.iter().map(|r| r.steps as f64).sum::<f64>() / of.len().max(1) as f64,
        });
    }
    let m = rt.metrics();
    let latency = stage_latency(m, &STAGES);
    Ok(EvalReport {
        task: spec.task.name.clone(),
        checkpoint: policy.to_string(),
        overrides: spec.overrides().map(str::to_string).collect(),
        cells,
        per_instance: instance_cells(&results),
        episodes: results,
        guard_clamps: m.counter("guard_clamp"),
        guard_rejections: m.counter("guard_reject"),
        guard_rejections_by_reason: rejections_by_reason(m),
        guard_gripper_applied: m.counter(skil_runtime::GUARD_GRIPPER_APPLIED),
        latency,
        files: Vec::new(),
    })
}

/// The guard's rejections per kind of reason, most first (ties by name).
fn rejections_by_reason(m: &skil_runtime::Metrics) -> Vec<(String, u64)> {
    let mut out: Vec<(String, u64)> = m
        .counters()
        .iter()
        .filter_map(|(k, n)| {
            k.strip_prefix(skil_runtime::GUARD_REJECT_PREFIX)
                .map(|kind| (kind.to_string(), *n))
        })
        .collect();
    out.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    out
}

/// The spec's `[policy]` plugin loading `checkpoint`, which it is given in its context (with the
/// dimensions the check found, to compare with those it loads).
pub fn load_policy(
    pipeline: &Pipeline,
    spec: &TaskSpec,
    checkpoint: &CheckedCheckpoint,
) -> anyhow::Result<Box<dyn Policy>> {
    let section = spec
        .policy
        .as_ref()
        .context("the spec has no [policy] section")?;
    let mut params = section.params.clone();
    for (key, value) in &checkpoint.plugin_params {
        params.entry(key.clone()).or_insert_with(|| value.clone());
    }
    let context = PluginContext::new(&params)
        .with_spec(spec)
        .with_checkpoint(&checkpoint.path);
    pipeline
        .registry()
        .create_in::<kind::PolicyKind>(&spec.plugin_name(&section.plugin), &context)
        .map_err(|e| anyhow::anyhow!("{}", spec.error_at("policy.plugin", e.to_string())))
}

/// Whether the policy plugin `plugin` reads keypoint descriptors. A policy that is not trainable
/// declares nothing: it gets the keypoints, as `skil`'s did.
pub fn reads_descriptors(pipeline: &Pipeline, plugin: &str) -> bool {
    pipeline
        .trainables()
        .get(plugin)
        .is_none_or(|t| t.needs().contains(DatasetNeeds::DESCRIPTORS))
}

/// Whether the policy plugin reads camera frames (images or point clouds) in its observation
/// window; a plugin that is not a trainable policy is given none.
pub fn reads_camera(pipeline: &Pipeline, plugin: &str) -> bool {
    pipeline.trainables().get(plugin).is_some_and(|t| {
        let needs = t.needs();
        needs.contains(DatasetNeeds::IMAGES) || needs.contains(DatasetNeeds::POINT_CLOUDS)
    })
}

/// The runtime that evaluates a checkpoint: the spec's robot and guard, the simulator (when
/// `[task] environment` names none), keypoint perception with `reference` (default: the
/// task's run folder) when the policy reads descriptors, and the `[policy]` plugin loading
/// `checkpoint`, which it is given in its context (with the dimensions the check found, to
/// compare with those it loads).
pub fn policy_runtime(
    pipeline: &Pipeline,
    spec: &TaskSpec,
    checkpoint: &CheckedCheckpoint,
    reference: Option<&Path>,
) -> anyhow::Result<Runtime> {
    let section = spec
        .policy
        .as_ref()
        .context("the spec has no [policy] section")?;
    let registry = pipeline.registry();
    let plugin = spec.plugin_name(&section.plugin);
    let policy = load_policy(pipeline, spec, checkpoint)?;
    let environment = match &spec.task.environment {
        Some(_) => None,
        None => Some(Box::new(
            skil_sim::SimEnvironment::from_spec(spec).map_err(|e| anyhow::anyhow!("{e}"))?,
        ) as Box<dyn Environment>),
    };
    let supplied = Supplied {
        environment,
        policy: Some(policy),
    };
    let rt =
        Runtime::from_spec_with(spec, registry, supplied).map_err(|e| anyhow::anyhow!("{e}"))?;
    if !reads_descriptors(pipeline, &plugin) {
        return Ok(rt);
    }
    let features = extractor(spec, registry)?;
    let ref_path = reference_path(spec, reference, None);
    let reference = load_reference(spec, &ref_path, features.as_ref())?;
    let perception = KeypointPerception::new(features, reference, DepthConfig::default())?;
    Ok(rt.with_perception(Box::new(perception)))
}

/// The runtime that evaluates the spec's scripted expert: the simulator, the robot and guard,
/// and the expert as the policy, as `collect` runs it.
pub fn expert_runtime(pipeline: &Pipeline, spec: &TaskSpec) -> anyhow::Result<Runtime> {
    if crate::remote::is_remote(spec) {
        return crate::remote::expert_runtime(spec, pipeline.registry());
    }
    let run = skil_sim::SimRun::from_spec(spec, pipeline.registry())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    if !run.has_expert() {
        anyhow::bail!(
            "{}: the spec has no [[expert.phase]] program to evaluate",
            spec.path().display()
        );
    }
    Ok(run.into_runtime())
}

/// The dataset an evaluation records: each evaluated episode as the runtime's recorder saw it.
struct EpisodeRecording {
    writer: DatasetWriter,
    robot: String,
}

impl EpisodeRecording {
    /// Switches recording on in `rt` and creates the dataset in `dir`.
    fn create(
        spec: &TaskSpec,
        rt: &mut Runtime,
        dir: &Path,
        overwrite: bool,
    ) -> anyhow::Result<Self> {
        let robot = spec.plugin_name(&spec.robot.plugin);
        let (header, layout) = crate::remote::recording_header(spec, rt)?;
        rt.record_episodes(Some(layout));
        let writer = DatasetWriter::create(dir, header, overwrite)
            .with_context(|| format!("recording into {}", dir.display()))?;
        Ok(Self { writer, robot })
    }

    /// Writes the episode `rt` just ran.
    fn write(
        &mut self,
        rt: &mut Runtime,
        setup: &EpisodeSetup,
        success: bool,
    ) -> anyhow::Result<()> {
        let labels = rt.latest_frame().and_then(|f| f.labels.as_deref().cloned());
        let Some(data) = rt.take_recording() else {
            return Ok(());
        };
        let info = skil_sim::collect::episode_info(&self.robot, setup, success, labels);
        self.writer.write_episode(&data, info)?;
        Ok(())
    }
}
