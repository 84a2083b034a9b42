//! Eval: a trained policy in the simulator, through the runtime (camera → features →
//! keypoints → policy → guard → robot → physics → success), and a report (Markdown + JSON):
//! success per split and situation with a 95 % interval, mean steps, guard interventions,
//! per-stage latency; optionally a GIF per episode and a dataset of the episodes. With
//! [`EvalOptions::expert`] it evaluates the spec's scripted expert, as a policy under the same
//! runtime that `collect` drives.

mod report;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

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
    /// Episodes run at a time, each by its own runtime on its own thread (default:
    /// [`default_workers`]). More than one needs the built-in simulator on the CPU and neither
    /// `record` nor an observer (see [`eval_workers`]). The results do not depend on it.
    pub workers: Option<usize>,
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
            workers: None,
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
    let workers = eval_workers(pipeline, &spec, args)?;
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
    let (mut runtimes, policy) = match checkpoint_path {
        Some(path) => {
            let checkpoint =
                crate::checkpoint_compat::check(pipeline, &spec, path, args.allow_spec_change)?;
            let runtimes = (0..workers)
                .map(|_| policy_runtime(pipeline, &spec, &checkpoint, reference.as_deref()))
                .collect::<anyhow::Result<Vec<_>>>()?;
            (runtimes, checkpoint.path.display().to_string())
        }
        None => (
            (0..workers)
                .map(|_| expert_runtime(pipeline, &spec))
                .collect::<anyhow::Result<Vec<_>>>()?,
            "the scripted expert".to_string(),
        ),
    };
    for rt in &mut runtimes {
        pipeline.attach_observers(rt)?;
    }
    let mut report = evaluate(
        pipeline,
        &spec,
        &mut runtimes,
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

/// The environment variable that sets the default number of evaluation workers.
pub const WORKERS_VAR: &str = "SKIL_EVAL_WORKERS";

/// The default number of episodes an evaluation runs at a time: `SKIL_EVAL_WORKERS` when set,
/// else the cores available to the process, at most 2 (the case measured: on 2 cores two
/// workers of one thread each evaluate 1.4–1.6× as fast as one worker on both, since a second
/// core speeds one DINOv2 forward by only 1.3×). An unreadable `SKIL_EVAL_WORKERS` is an error
/// naming it.
pub fn default_workers() -> anyhow::Result<usize> {
    match std::env::var(WORKERS_VAR) {
        Ok(v) => match v.trim().parse::<usize>() {
            Ok(n) if n >= 1 => Ok(n),
            _ => anyhow::bail!("{WORKERS_VAR}={v:?}: expected a positive integer"),
        },
        Err(std::env::VarError::NotPresent) => Ok(std::thread::available_parallelism()
            .map_or(1, std::num::NonZeroUsize::get)
            .min(2)),
        Err(e) => anyhow::bail!("{WORKERS_VAR}: {e}"),
    }
}

/// Why an evaluation of `spec` must run its episodes one at a time, if it must: recording a
/// dataset (its episodes are written in order), an observer (a recording stream shows one
/// episode at a time), an environment plugin (a remote or user environment is one connection,
/// not a scene the evaluation can open twice), or networks on an accelerator (one runtime's
/// kernels already have it to themselves).
fn sequential_reason(pipeline: &Pipeline, spec: &TaskSpec, args: &EvalOptions) -> Option<String> {
    if args.record.is_some() {
        return Some("recording a dataset (--record) writes the episodes in order".into());
    }
    if !pipeline.observers().is_empty() {
        return Some("an observer (--rerun) follows one episode at a time".into());
    }
    if let Some(env) = &spec.task.environment {
        return Some(format!(
            "the environment plugin `{env}` ([task] environment) is one environment"
        ));
    }
    let device = |params: &toml::Table| {
        params
            .get("device")
            .and_then(toml::Value::as_str)
            .filter(|d| *d != "cpu")
            .map(str::to_string)
    };
    let on_device = spec
        .policy
        .as_ref()
        .and_then(|p| device(&p.params))
        .or_else(|| spec.features.as_ref().and_then(|f| device(&f.params)));
    on_device.map(|d| format!("the networks run on `{d}`"))
}

/// The episodes `args` runs at a time: [`EvalOptions::workers`] (or [`default_workers`]), no
/// more than the episodes of one split, and 1 where [`sequential_reason`] gives a reason — an
/// error when more were asked for explicitly.
pub fn eval_workers(
    pipeline: &Pipeline,
    spec: &TaskSpec,
    args: &EvalOptions,
) -> anyhow::Result<usize> {
    let requested = match args.workers {
        Some(n) => n.max(1),
        None => default_workers()?,
    };
    if let Some(reason) = sequential_reason(pipeline, spec, args) {
        if args.workers.is_some_and(|n| n > 1) {
            anyhow::bail!("--workers {requested}: the episodes run one at a time because {reason}");
        }
        return Ok(1);
    }
    Ok(requested.min(args.episodes).max(1))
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

/// Evaluates the policy of `runtimes` (named `policy` in the report: a checkpoint, or the
/// expert) on `episodes` of each split at `situation`; writes GIFs and a dataset when `outputs`
/// asks, but no report.
///
/// With one runtime the episodes run in turn on the calling thread. With several, each runtime
/// runs on a thread of its own and takes the next episode when it finishes one. An episode
/// depends only on its setup (the simulator resets from its seed, and policies reseed at every
/// reset), so its result does not depend on which runtime ran it or in what order. Results come
/// in episode order, and the latency statistics are over the ticks of all runtimes. Recording
/// a dataset needs exactly one runtime.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    pipeline: &Pipeline,
    spec: &TaskSpec,
    runtimes: &mut [Runtime],
    policy: &str,
    splits: &[Split],
    situation: u8,
    episodes: Episodes,
    outputs: Outputs<'_>,
) -> anyhow::Result<EvalReport> {
    let workers = runtimes.len();
    if workers == 0 {
        anyhow::bail!("an evaluation needs a runtime");
    }
    if outputs.record.is_some() && workers > 1 {
        anyhow::bail!(
            "recording a dataset writes the episodes in order: evaluate with one runtime, not {workers}"
        );
    }
    let mut recorder = match outputs.record {
        Some(dir) => Some(EpisodeRecording::create(
            spec,
            &mut runtimes[0],
            dir,
            outputs.overwrite,
        )?),
        None => None,
    };
    if let Some(dir) = outputs.gifs {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let gifs = outputs.gifs.map(|dir| (dir, 1.0 / spec.task.control_hz));
    let per_instance = spec
        .policy
        .as_ref()
        .and_then(|p| p.eval.as_ref())
        .map_or(1, |e| e.episodes_per_instance.max(1));
    let jobs: Vec<EpisodeSetup> = splits
        .iter()
        .flat_map(|&split| {
            (0..episodes.count).map(move |k| EpisodeSetup {
                seed: episodes.seed + k as u64,
                split,
                situation,
                instance: Some(episodes.first_instance + k / per_instance),
            })
        })
        .collect();
    let mut tally = Tally::new(pipeline, spec, jobs.len());
    if let [rt] = runtimes {
        for (i, setup) in jobs.iter().enumerate() {
            let run = run_episode(rt, setup, gifs)?;
            if let Some(r) = recorder.as_mut() {
                r.write(rt, setup, run.end == EpisodeEnd::Success)?;
            }
            tally.done(i, setup, run);
        }
    } else {
        run_in_parallel(runtimes, &jobs, gifs, &mut tally)?;
    }
    pipeline.reporter().progress_done(Stage::Eval);
    if let Some(r) = recorder {
        r.writer.finish();
    }
    let results = tally.into_results();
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
    let mut m = runtimes[0].metrics().clone();
    for rt in &runtimes[1..] {
        m.merge(rt.metrics());
    }
    let latency = stage_latency(&m, &STAGES);
    Ok(EvalReport {
        task: spec.task.name.clone(),
        checkpoint: policy.to_string(),
        overrides: spec.overrides().map(str::to_string).collect(),
        cells,
        per_instance: instance_cells(&results),
        episodes: results,
        guard_clamps: m.counter("guard_clamp"),
        guard_rejections: m.counter("guard_reject"),
        guard_rejections_by_reason: rejections_by_reason(&m),
        guard_gripper_applied: m.counter(skil_runtime::GUARD_GRIPPER_APPLIED),
        latency,
        workers,
        files: Vec::new(),
    })
}

/// How one episode ended.
#[derive(Debug)]
struct EpisodeRun {
    end: EpisodeEnd,
    steps: u64,
}

/// Runs the episode of `setup` in `rt` to its end; with `gif` (folder, seconds per tick),
/// writes its frames, with what the policy predicted drawn in, as a GIF.
fn run_episode(
    rt: &mut Runtime,
    setup: &EpisodeSetup,
    gif: Option<(&Path, f64)>,
) -> anyhow::Result<EpisodeRun> {
    let mut frames: Vec<RgbImage> = Vec::new();
    let run = match rt.reset_episode(setup.clone()) {
        Err(e) => EpisodeRun {
            end: EpisodeEnd::Fault(e.to_string()),
            steps: 0,
        },
        Ok(()) => loop {
            let end = rt.tick();
            if gif.is_some() {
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
                break EpisodeRun {
                    end,
                    steps: rt.world().resource::<skil_runtime::Clock>().tick,
                };
            }
        },
    };
    if let Some((dir, dt)) = gif {
        write_gif(
            &frames,
            dt,
            &dir.join(gif_name(setup.split, setup.situation, setup.seed)),
        )?;
    }
    Ok(run)
}

/// Runs `jobs` on all `runtimes` at once, one thread each, every runtime taking the next
/// episode when it finishes one; the calling thread reports each episode as it ends. The first
/// error stops the runtimes from taking more episodes and is returned.
fn run_in_parallel(
    runtimes: &mut [Runtime],
    jobs: &[EpisodeSetup],
    gif: Option<(&Path, f64)>,
    tally: &mut Tally<'_>,
) -> anyhow::Result<()> {
    let pools = worker_pools(runtimes.len())?;
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let (sender, ended) = mpsc::channel::<(usize, anyhow::Result<EpisodeRun>)>();
    std::thread::scope(|scope| {
        for (rt, pool) in runtimes.iter_mut().zip(&pools) {
            let (sender, next, failed) = (sender.clone(), &next, &failed);
            scope.spawn(move || {
                pool.install(|| {
                    while !failed.load(Ordering::Relaxed) {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(setup) = jobs.get(i) else { break };
                        let run = run_episode(rt, setup, gif);
                        failed.fetch_or(run.is_err(), Ordering::Relaxed);
                        if sender.send((i, run)).is_err() {
                            break;
                        }
                    }
                });
            });
        }
        // The workers hold the only senders left: the loop ends when the last one finishes.
        drop(sender);
        let mut first_error = None;
        for (i, run) in ended {
            match run {
                Ok(run) => tally.done(i, &jobs[i], run),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        first_error.map_or(Ok(()), Err)
    })
}

/// One thread pool per worker, sharing the cores available between them (at least one thread
/// each), for the networks' ops to run in. Measured on 2 cores (`docs/results/performance.md`):
/// two workers on one thread each evaluate 1.42–1.55× as fast as one worker on two, but only
/// 1.16× as fast when they share the global pool, where the small ops of each forward wait on
/// the other's.
fn worker_pools(workers: usize) -> anyhow::Result<Vec<rayon::ThreadPool>> {
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    let threads = (cores / workers.max(1)).max(1);
    (0..workers)
        .map(|w| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .thread_name(move |t| format!("skil-eval-{w}-{t}"))
                .build()
                .with_context(|| format!("starting the thread pool of evaluation worker {w}"))
        })
        .collect()
}

/// The episodes' results as they end, in any order, and the progress they make.
struct Tally<'a> {
    reporter: &'a dyn crate::report::Reporter,
    /// Parsed once: `name instance` labels of each episode (none for a spec the simulator
    /// does not read).
    sim: Option<SimSpec>,
    /// One per episode, in episode order; `None` until it ends.
    results: Vec<Option<EpisodeResult>>,
}

impl<'a> Tally<'a> {
    fn new(pipeline: &'a Pipeline, spec: &TaskSpec, jobs: usize) -> Self {
        Self {
            reporter: pipeline.reporter(),
            sim: SimSpec::from_task(spec).ok(),
            results: (0..jobs).map(|_| None).collect(),
        }
    }

    /// Episode `i` (of `setup`) ended with `run`.
    fn done(&mut self, i: usize, setup: &EpisodeSetup, run: EpisodeRun) {
        let split = setup.split;
        let instance = setup.instance.unwrap_or(0);
        let split_name = skil_sim::collect::split_name(split);
        self.results[i] = Some(EpisodeResult {
            split: split_name.to_string(),
            situation: setup.situation,
            seed: setup.seed,
            instances: self
                .sim
                .as_ref()
                .map_or_else(String::new, |s| s.instance_names(split, instance)),
            instance_index: instance,
            success: run.end == EpisodeEnd::Success,
            end: match &run.end {
                EpisodeEnd::Success => "success".into(),
                EpisodeEnd::Timeout => "timeout".into(),
                EpisodeEnd::Failed => "failed".into(),
                EpisodeEnd::Fault(r) => format!("fault: {r}"),
            },
            steps: run.steps,
        });
        let ended = self.results.iter().flatten();
        let of_split: Vec<&EpisodeResult> =
            ended.clone().filter(|r| r.split == split_name).collect();
        let succeeded = of_split.iter().filter(|r| r.success).count();
        self.reporter.progress(&ProgressEvent {
            stage: Stage::Eval,
            done: ended.count() as u64,
            total: self.results.len() as u64,
            message: &format!("{split_name}: {succeeded}/{} succeeded", of_split.len()),
        });
    }

    /// The results in episode order; every episode has ended.
    fn into_results(self) -> Vec<EpisodeResult> {
        self.results.into_iter().flatten().collect()
    }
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
