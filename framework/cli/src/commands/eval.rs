//! `skil eval SPEC --checkpoint CKPT`: the trained policy in the simulator, through the runtime
//! (camera → features → keypoints → policy → guard → robot → physics → success), and a report
//! (Markdown + JSON): success per split and situation with a 95 % interval, mean steps, guard
//! interventions, per-stage latency; optionally a GIF per episode and a dataset of the episodes.
//! `--expert` evaluates the spec's scripted expert, as a policy under the same runtime.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use serde::Serialize;
use skil_core::dataset::DatasetWriter;
use skil_core::keypoints::{DepthConfig, KeypointPerception};
use skil_core::plugin::{Environment, EpisodeSetup, PluginContext, Registry, Split, kind};
use skil_core::runtime::{
    EpisodeEnd, LatencySummary, LatestFrame, Metrics, RecordLayout, RobotPlugin, Runtime, Supplied,
};
use skil_core::spec::TaskSpec;
use skil_core::types::RgbImage;

use super::checkpoint_compat::CheckedCheckpoint;
use super::reference::{extractor, load_reference, load_spec, reference_path};
use super::render::write_gif;
use super::sim_args::SplitArg;

/// Arguments of `skil eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec (TOML).
    #[arg(value_name = "SPEC")]
    spec: PathBuf,
    /// The trained policy (`best.safetensors` from `skil train`).
    #[arg(long, value_name = "FILE", required_unless_present = "expert")]
    checkpoint: Option<PathBuf>,
    /// Evaluate the spec's scripted expert (its `[[expert.phase]]` program run as the policy)
    /// instead of a trained one; needs `--out`.
    #[arg(long, conflicts_with_all = ["checkpoint", "reference", "allow_spec_change"], requires = "out")]
    expert: bool,
    /// Also write every evaluated episode (frames, states, actions) as a dataset into DIR, in
    /// the format `skil collect` writes demonstrations in.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// The reference the policy was trained with (default: beside the checkpoint's dataset,
    /// `CKPT/../../reference.safetensors`).
    #[arg(long, value_name = "FILE")]
    reference: Option<PathBuf>,
    /// Episodes per split and situation (≥ 1). Episode k uses instance ⌊k / E⌋ of the split's
    /// list (E = `[policy.eval] episodes_per_instance`), so 50 episodes over 10 test cups with
    /// E = 5 run each cup 5 times.
    #[arg(long, default_value_t = 10, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    episodes: usize,
    /// Episodes per object instance before the next one (default: `[policy.eval]
    /// episodes_per_instance`); 1 runs every instance once in turn.
    #[arg(long, value_name = "E", value_parser = clap::value_parser!(u64).range(1..))]
    episodes_per_instance: Option<u64>,
    /// Index of the instance (in the split's list, below its length) the first episode uses;
    /// with `--seed` it reruns one episode of a report: `--seed 10011 --episodes 1
    /// --first-instance 2`.
    #[arg(long, value_name = "INDEX", default_value_t = 0)]
    first_instance: usize,
    /// Only this split (default: both).
    #[arg(long, value_enum)]
    split: Option<SplitArg>,
    /// Only this situation (default: 0).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=3))]
    situation: u8,
    /// End an episode as a timeout after this many ticks (default: `[task] max_steps`).
    #[arg(long, value_name = "TICKS", value_parser = clap::value_parser!(u32).range(1..))]
    max_steps: Option<u32>,
    /// Seed of the first evaluation episode (collect uses seeds from 0: evaluate elsewhere).
    #[arg(long, default_value_t = 10_000)]
    seed: u64,
    /// Report folder (default: beside the checkpoint).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write a GIF of every episode.
    #[arg(long)]
    gifs: bool,
    /// Replace an existing report (and GIFs) in the report folder.
    #[arg(long)]
    overwrite: bool,
    /// Evaluate a checkpoint trained with an earlier version of this spec (its spec hash
    /// differs) whose dimensions and network settings still match; it warns instead of
    /// refusing. A checkpoint of other dimensions is always refused.
    #[arg(long)]
    allow_spec_change: bool,
}

/// One evaluated episode.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeResult {
    /// `train` or `test`.
    pub split: String,
    /// The situation.
    pub situation: u8,
    /// The episode seed.
    pub seed: u64,
    /// The instance seed of each task object that has several, `name instance` joined by `, `.
    pub instances: String,
    /// The instance index the setup named (`--first-instance` reruns the episode).
    pub instance_index: usize,
    /// Whether the success predicate held.
    pub success: bool,
    /// `success`, `timeout`, `failed` or `fault: reason`.
    pub end: String,
    /// Ticks run.
    pub steps: u64,
}

/// Success of one split × situation.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// `train` or `test`.
    pub split: String,
    /// The situation.
    pub situation: u8,
    /// Episodes run.
    pub episodes: usize,
    /// Of them, successful.
    pub successes: usize,
    /// Success rate.
    pub rate: f64,
    /// Wilson 95 % interval of the rate.
    pub ci95: [f64; 2],
    /// Mean ticks per episode.
    pub mean_steps: f64,
}

/// Success on one object instance of a split (only reported when a split has several).
#[derive(Debug, Clone, Serialize)]
pub struct InstanceCell {
    /// `train` or `test`.
    pub split: String,
    /// The instance seed of each task object (as in [`EpisodeResult::instances`]).
    pub instances: String,
    /// Episodes run.
    pub episodes: usize,
    /// Of them, successful.
    pub successes: usize,
}

/// Latency of one stage, milliseconds.
#[derive(Debug, Clone, Serialize)]
pub struct StageLatency {
    /// Stage name.
    pub stage: String,
    /// Samples.
    pub count: usize,
    /// Mean.
    pub mean_ms: f64,
    /// Median.
    pub p50_ms: f64,
    /// 99th percentile.
    pub p99_ms: f64,
}

/// The evaluation report.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// Task name.
    pub task: String,
    /// The checkpoint.
    pub checkpoint: String,
    /// Per split × situation.
    pub cells: Vec<Cell>,
    /// Per object instance, for splits with more than one.
    pub per_instance: Vec<InstanceCell>,
    /// Every episode.
    pub episodes: Vec<EpisodeResult>,
    /// Commands the guard changed.
    pub guard_clamps: u64,
    /// Commands the guard refused.
    pub guard_rejections: u64,
    /// Per-stage latency.
    pub latency: Vec<StageLatency>,
}

/// Wilson score interval (95 %) of `k` successes in `n` trials.
pub fn wilson95(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (z, n_f) = (1.959_963_985, n as f64);
    let p = k as f64 / n_f;
    let denom = 1.0 + z * z / n_f;
    let centre = (p + z * z / (2.0 * n_f)) / denom;
    let half = z * (p * (1.0 - p) / n_f + z * z / (4.0 * n_f * n_f)).sqrt() / denom;
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// Runs `skil eval`.
pub fn run(args: &Args, registry: &Registry) -> anyhow::Result<ExitCode> {
    let mut spec = load_spec(&args.spec, registry)?;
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
        Some(s) => vec![Split::from(s)],
        None => vec![Split::Train, Split::Test],
    };
    let reference = args.reference.clone().or_else(|| {
        args.checkpoint
            .as_deref()
            .and_then(Path::parent)
            .and_then(Path::parent)
            .map(|d| d.join("reference.safetensors"))
    });
    let out = args.out.clone().unwrap_or_else(|| {
        args.checkpoint
            .as_deref()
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
        super::outputs::refuse_existing(&outputs, "--overwrite to replace it")?;
    }
    let (mut rt, policy) = match &args.checkpoint {
        Some(path) if !args.expert => {
            let checkpoint =
                super::checkpoint_compat::check(&spec, registry, path, args.allow_spec_change)?;
            let rt = policy_runtime(&spec, registry, &checkpoint, reference.as_deref())?;
            (rt, checkpoint.path.display().to_string())
        }
        _ => (
            expert_runtime(&spec, registry)?,
            "the scripted expert".to_string(),
        ),
    };
    let report = evaluate(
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
    print!("{}", markdown(&report));
    println!("wrote {}\nwrote {}", md.display(), json.display());
    Ok(ExitCode::SUCCESS)
}

/// File names of the report in its folder.
const REPORT_JSON: &str = "report.json";
const REPORT_MD: &str = "report.md";

/// The GIF of one episode in the report folder.
fn gif_name(split: Split, situation: u8, seed: u64) -> String {
    let split = skil_sim::collect::split_name(split);
    format!("{split}_s{situation}_seed{seed}.gif")
}

/// The number of object instances `split` cycles through: the longest instance list of the
/// spec's objects (1 when none has several).
pub fn split_instance_count(spec: &TaskSpec, split: Split) -> usize {
    spec.scene
        .iter()
        .flat_map(|s| &s.objects)
        .map(|o| o.instances(split).len())
        .max()
        .unwrap_or(1)
        .max(1)
}

/// Fails when `first` is no instance index of every split in `splits`: later episodes wrap
/// around the list, but a first index past its end names an instance that does not exist.
fn check_first_instance(spec: &TaskSpec, splits: &[Split], first: usize) -> anyhow::Result<()> {
    for &split in splits {
        let count = split_instance_count(spec, split);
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
/// `episodes` of each split at `situation`.
pub fn evaluate(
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
    let mut results = Vec::new();
    let bar = crate::progress::bar(
        (splits.len() * episodes.count) as u64,
        "eval [{bar:30}] {pos}/{len} episodes {msg} ({elapsed}, ETA {eta})",
    );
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
                    if gifs.is_some()
                        && let Some(f) = rt
                            .world()
                            .get::<LatestFrame>(rt.camera_entity())
                            .and_then(|f| f.0.as_ref())
                    {
                        frames.push(f.rgb.clone());
                    }
                    if let Some(end) = end {
                        break (end, rt.world().resource::<skil_core::runtime::Clock>().tick);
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
            bar.set_message(format!("{split_name}: {succeeded}/{} succeeded", k + 1));
            bar.inc(1);
            results.push(EpisodeResult {
                split: split_name,
                situation,
                seed: setup.seed,
                instances: instance_names(spec, split, instance),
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
    bar.finish_and_clear();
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
        cells,
        per_instance: instance_cells(&results),
        episodes: results,
        guard_clamps: m.counter("guard_clamp"),
        guard_rejections: m.counter("guard_reject"),
        latency,
    })
}

/// `name instance` of every task object with several instances in `split`, in episode setups
/// with `instance: Some(index)` (empty when no object has a choice).
fn instance_names(spec: &TaskSpec, split: Split, index: usize) -> String {
    spec.scene
        .iter()
        .flat_map(|s| &s.objects)
        .filter_map(|o| {
            let list = o.instances(split);
            (list.len() > 1)
                .then(|| format!("{} {}", o.name, skil_core::spec::instance_at(list, index)))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Success per split × instance, in the order the episodes ran; splits that ran one instance
/// only are left out (their cell says it all).
fn instance_cells(results: &[EpisodeResult]) -> Vec<InstanceCell> {
    let mut cells: Vec<InstanceCell> = Vec::new();
    for r in results {
        match cells
            .iter_mut()
            .find(|c| c.split == r.split && c.instances == r.instances)
        {
            Some(c) => {
                c.episodes += 1;
                c.successes += usize::from(r.success);
            }
            None => cells.push(InstanceCell {
                split: r.split.clone(),
                instances: r.instances.clone(),
                episodes: 1,
                successes: usize::from(r.success),
            }),
        }
    }
    let several = |split: &str| cells.iter().filter(|c| c.split == split).count() > 1;
    let keep: Vec<bool> = cells.iter().map(|c| several(&c.split)).collect();
    cells
        .into_iter()
        .zip(keep)
        .filter_map(|(c, k)| k.then_some(c))
        .collect()
}

/// The stages a report lists, in tick order.
pub const STAGES: [&str; 6] = [
    "render", "backbone", "matching", "policy", "guard", "physics",
];

impl StageLatency {
    /// A named summary in milliseconds.
    pub fn new(stage: &str, l: LatencySummary) -> Self {
        Self {
            stage: stage.to_string(),
            count: l.count,
            mean_ms: l.mean * 1e3,
            p50_ms: l.p50 * 1e3,
            p99_ms: l.p99 * 1e3,
        }
    }
}

/// The latency of each of `stages` recorded in `metrics`.
pub fn stage_latency(metrics: &Metrics, stages: &[&str]) -> Vec<StageLatency> {
    stages
        .iter()
        .map(|s| StageLatency::new(s, metrics.stage(s)))
        .collect()
}

/// The runtime that evaluates a checkpoint: the spec's robot and guard, the simulator (when
/// `[task] environment` names none), keypoint perception with `reference` (default: the
/// task's run folder) and the spec's policy plugin loading `checkpoint`, which it is given in
/// its context (with the dimensions the check found, to compare with those it loads).
pub fn policy_runtime(
    spec: &TaskSpec,
    registry: &Registry,
    checkpoint: &CheckedCheckpoint,
    reference: Option<&Path>,
) -> anyhow::Result<Runtime> {
    let section = spec
        .policy
        .as_ref()
        .context("the spec has no [policy] section")?;
    let features = extractor(spec, registry)?;
    let ref_path = reference_path(spec, reference, None);
    let reference = load_reference(&ref_path, features.as_ref())?;
    let perception = KeypointPerception::new(features, reference, DepthConfig::default())?;
    let mut params = section.params.clone();
    for (key, value) in &checkpoint.plugin_params {
        params.entry(key.clone()).or_insert_with(|| value.clone());
    }
    let context = PluginContext::new(&params)
        .with_spec(spec)
        .with_checkpoint(&checkpoint.path);
    let policy = registry
        .create_in::<kind::PolicyKind>(&spec.plugin_name(&section.plugin), &context)
        .map_err(|e| anyhow::anyhow!("{}", spec.error_at("policy.plugin", e.to_string())))?;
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
    Ok(Runtime::from_spec_with(spec, registry, supplied)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .with_perception(Box::new(perception)))
}

/// The runtime that evaluates the spec's scripted expert: the simulator, the robot and guard,
/// and the expert as the policy, as `skil collect` runs it.
pub fn expert_runtime(spec: &TaskSpec, registry: &Registry) -> anyhow::Result<Runtime> {
    let run = skil_sim::SimRun::from_spec(spec, registry).map_err(|e| anyhow::anyhow!("{e}"))?;
    if !run.has_expert() {
        anyhow::bail!(
            "{}: the spec has no [[expert.phase]] program to evaluate",
            spec.path().display()
        );
    }
    Ok(run.into_runtime())
}

/// The dataset `--record` writes: each evaluated episode as the runtime's recorder saw it.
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
        let info = rt
            .world_mut()
            .get_resource_mut::<RobotPlugin>()
            .context("the runtime has no robot")?
            .get()
            .info();
        let header = skil_sim::collect::dataset_header(spec, &robot, &info)?;
        let (k, _) = spec.camera_model().context("the spec has no [camera]")?;
        rt.record_episodes(Some(RecordLayout {
            width: k.width,
            height: k.height,
            state_dim: info.state_dim,
            action_dim: info.action_dim,
            segmentation: true,
        }));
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

/// The report as Markdown.
pub fn markdown(r: &EvalReport) -> String {
    let mut s = format!(
        "# {} — evaluation of {}\n\n| split | situation | success | 95 % CI | mean steps |\n|---|---|---|---|---|\n",
        r.task, r.checkpoint
    );
    for c in &r.cells {
        s += &format!(
            "| {} | {} | {}/{} = {:.0} % | {:.0}–{:.0} % | {:.1} |\n",
            c.split,
            c.situation,
            c.successes,
            c.episodes,
            100.0 * c.rate,
            100.0 * c.ci95[0],
            100.0 * c.ci95[1],
            c.mean_steps
        );
    }
    if !r.per_instance.is_empty() {
        s += "\n| split | instance | success |\n|---|---|---|\n";
        for c in &r.per_instance {
            s += &format!(
                "| {} | {} | {}/{} |\n",
                c.split, c.instances, c.successes, c.episodes
            );
        }
    }
    s += &format!(
        "\nGuard: {} clamped, {} rejected commands.\n\n| stage | mean ms | p50 ms | p99 ms | samples |\n|---|---|---|---|---|\n",
        r.guard_clamps, r.guard_rejections
    );
    for l in &r.latency {
        s += &format!(
            "| {} | {:.2} | {:.2} | {:.2} | {} |\n",
            l.stage, l.mean_ms, l.p50_ms, l.p99_ms, l.count
        );
    }
    let missed: Vec<&EpisodeResult> = r.episodes.iter().filter(|e| !e.success).collect();
    if !missed.is_empty() {
        // Faults (the policy or the simulator errored) count as failures and say why.
        s += "\nEpisodes that did not succeed (rerun one with `--split S --seed N --episodes 1 --first-instance I --gifs`):\n";
        for e in missed {
            let what = if e.instances.is_empty() {
                String::new()
            } else {
                format!(" ({}, instance index {})", e.instances, e.instance_index)
            };
            s += &format!(
                "- {} seed {}{what}: {} after {} ticks\n",
                e.split, e.seed, e.end, e.steps
            );
        }
    }
    s
}

/// Writes `report.json` and `report.md` into `dir` (atomically).
pub fn write_report(r: &EvalReport, dir: &Path) -> anyhow::Result<(PathBuf, PathBuf)> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let json = dir.join(REPORT_JSON);
    let md = dir.join(REPORT_MD);
    skil_core::dataset::write_atomic(&json, serde_json::to_string_pretty(r)?.as_bytes())?;
    skil_core::dataset::write_atomic(&md, markdown(r).as_bytes())?;
    Ok((json, md))
}

#[cfg(test)]
mod tests {
    use super::{EpisodeResult, instance_cells, wilson95};

    fn episode(split: &str, instances: &str, success: bool) -> EpisodeResult {
        EpisodeResult {
            split: split.into(),
            situation: 0,
            seed: 0,
            instances: instances.into(),
            instance_index: 0,
            success,
            end: if success { "success" } else { "timeout" }.into(),
            steps: 1,
        }
    }

    #[test]
    fn instance_cells_count_per_instance_and_skip_single_instance_splits() {
        let r = [
            episode("train", "cup 0", true),
            episode("test", "cup 100", true),
            episode("test", "cup 100", false),
            episode("test", "cup 101", true),
            episode("train", "cup 0", false),
        ];
        let cells = instance_cells(&r);
        let got: Vec<(&str, &str, usize, usize)> = cells
            .iter()
            .map(|c| {
                (
                    c.split.as_str(),
                    c.instances.as_str(),
                    c.successes,
                    c.episodes,
                )
            })
            .collect();
        assert_eq!(
            got,
            vec![("test", "cup 100", 1, 2), ("test", "cup 101", 1, 1)]
        );
    }

    #[test]
    fn wilson_interval_matches_known_values() {
        // 45/50: the textbook Wilson interval is 0.786–0.957.
        let [lo, hi] = wilson95(45, 50);
        assert!(
            (lo - 0.786).abs() < 1e-3 && (hi - 0.957).abs() < 1e-3,
            "{lo} {hi}"
        );
        let [lo, hi] = wilson95(0, 10);
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 1e-3, "{hi}");
        assert_eq!(wilson95(0, 0), [0.0, 1.0]);
    }
}
