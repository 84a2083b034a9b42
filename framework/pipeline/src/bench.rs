//! Bench: the latency of one control tick, per system set and per stage, with the trained
//! policy in the simulator through the runtime (as eval runs it), and of policy inference
//! alone (the trainable policy's variants, e.g. one sample and the batched test-time ensemble).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;
use skil_core::plugin::{EpisodeSetup, Split};
use skil_core::types::ObsWindow;
use skil_runtime::{LatencyStats, Observations, SkilSet};

use crate::Pipeline;
use crate::checkpoint_compat::CheckedCheckpoint;
use crate::eval::{STAGES, StageLatency, policy_runtime, stage_latency};
use crate::spec::{load_spec, run_dir};
use crate::trainable::{DatasetNeeds, InferenceVariant};

/// What to time (`skil bench`).
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Task spec (TOML) with `[features]`, `[keypoints]` and `[policy]`.
    pub spec: PathBuf,
    /// The trained policy (default: the best checkpoint in `runs/<task>/data/policy/`, where
    /// the main job writes it).
    pub checkpoint: Option<PathBuf>,
    /// The reference keypoints (default: `runs/<task>/data/reference.safetensors`).
    pub reference: Option<PathBuf>,
    /// Control ticks to time (episodes restart when one ends).
    pub ticks: u64,
    /// Timed policy calls per variant (after two untimed warm-up calls).
    pub iters: u64,
    /// Seed of the first episode.
    pub seed: u64,
    /// Also write the figures as JSON to this file.
    pub json: Option<PathBuf>,
    /// Replace the `json` file when it exists.
    pub overwrite: bool,
    /// Time a checkpoint trained with an earlier version of this spec whose dimensions and
    /// network settings still match.
    pub allow_spec_change: bool,
    /// Also run `ticks` real-time ticks at each of these rates (Hz) with asynchronous
    /// inference, and report the tick period's jitter.
    pub async_hz: Vec<f64>,
}

impl BenchOptions {
    /// 40 ticks and 30 policy calls of `spec`'s checkpoint, from seed 10 000.
    pub fn new(spec: impl Into<PathBuf>) -> Self {
        Self {
            spec: spec.into(),
            checkpoint: None,
            reference: None,
            ticks: 40,
            iters: 30,
            seed: 10_000,
            json: None,
            overwrite: false,
            allow_spec_change: false,
            async_hz: Vec::new(),
        }
    }
}

/// Latency of policy inference alone for one ensemble size.
#[derive(Debug, Clone, Serialize)]
pub struct InferenceLatency {
    /// Samples drawn per call (1: one sample, no token dropout).
    pub samples: usize,
    /// DDIM steps.
    pub ddim_steps: usize,
    /// Per-call latency.
    pub latency: StageLatency,
    /// Per-call latency of the policy's own stages (e.g. SKIL-H's two modules), if it has any.
    pub stages: Vec<StageLatency>,
}

/// What `skil bench` measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Task name.
    pub task: String,
    /// The checkpoint.
    pub checkpoint: String,
    /// CPU threads available to the process.
    pub threads: usize,
    /// One whole control tick, wall clock.
    pub tick: StageLatency,
    /// Per system set, in tick order.
    pub sets: Vec<StageLatency>,
    /// Per named stage inside the sets.
    pub stages: Vec<StageLatency>,
    /// Policy inference alone: batch 1, then the checkpoint's ensemble.
    pub inference: Vec<InferenceLatency>,
    /// Real-time runs with asynchronous inference, one per `async_hz` rate.
    pub async_control: Vec<AsyncControl>,
}

/// A real-time run with perception and the policy off the tick
/// (`Runtime::with_async_inference`).
#[derive(Debug, Clone, Serialize)]
pub struct AsyncControl {
    /// The control rate asked for, Hz.
    pub hz: f64,
    /// Time between the starts of consecutive ticks.
    pub period: StageLatency,
    /// How far each period was from `1 / hz`, absolute.
    pub jitter: StageLatency,
    /// The work of one tick (without the wait for its start).
    pub tick: StageLatency,
    /// One chunk on the worker: perception of the window's new frames and the policy.
    pub inference: StageLatency,
    /// Ticks that had no action to execute (waiting for the first chunk, or inference slower
    /// than a chunk lasts).
    pub idle_ticks: u64,
    /// Actions dropped because their tick had passed when their chunk arrived.
    pub stale_actions: u64,
}

/// Times the checkpoint; writes the JSON file when `json` is given.
pub fn bench(pipeline: &Pipeline, args: &BenchOptions) -> anyhow::Result<BenchReport> {
    let spec = load_spec(pipeline, &args.spec)?;
    let data = run_dir(&spec).join("data");
    let checkpoint = match &args.checkpoint {
        Some(c) => c.clone(),
        None => data
            .join("policy")
            .join(pipeline.trainables().for_spec(&spec)?.best_checkpoint()),
    };
    if !checkpoint.exists() {
        anyhow::bail!(
            "no checkpoint at {}: train one with `skil run {}` or pass --checkpoint FILE",
            checkpoint.display(),
            args.spec.display()
        );
    }
    if let Some(path) = args.json.as_ref().filter(|_| !args.overwrite) {
        crate::outputs::refuse_existing(std::slice::from_ref(path), "--overwrite to replace it")?;
    }
    let checkpoint =
        crate::checkpoint_compat::check(pipeline, &spec, &checkpoint, args.allow_spec_change)?;
    let reference = args
        .reference
        .clone()
        .unwrap_or_else(|| data.join(skil_keypoints::REFERENCE_FILE));
    let report = measure(pipeline, &spec, &checkpoint, &reference, args)?;
    if let Some(path) = &args.json {
        skil_dataset::write_atomic(path, serde_json::to_string_pretty(&report)?.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(report)
}

fn measure(
    pipeline: &Pipeline,
    spec: &skil_core::spec::TaskSpec,
    checkpoint: &CheckedCheckpoint,
    reference: &Path,
    args: &BenchOptions,
) -> anyhow::Result<BenchReport> {
    let trainable = pipeline.trainables().for_spec(spec)?;
    // What an observation must hold for the policy to act on it.
    let descriptors = trainable.needs().contains(DatasetNeeds::DESCRIPTORS);
    let mut rt = policy_runtime(pipeline, spec, checkpoint, Some(reference))?;
    let mut episode = 0;
    next_test_episode(&mut rt, args.seed, &mut episode)?;
    let mut tick = LatencyStats::default();
    // The window of the last tick with a full observation, for timing the policy alone.
    let mut window: Option<ObsWindow> = None;
    for _ in 0..args.ticks {
        let t0 = Instant::now();
        let end = rt.tick();
        tick.record(t0.elapsed().as_secs_f64());
        let obs = &rt.world().resource::<Observations>().0;
        if obs
            .latest()
            .is_some_and(|f| !descriptors || f.descriptors.is_some())
        {
            window = Some(obs.clone());
        }
        if end.is_some() {
            next_test_episode(&mut rt, args.seed, &mut episode)?;
        }
    }
    let window = window.with_context(|| {
        if descriptors {
            "no tick produced an observation with descriptors"
        } else {
            "no tick produced an observation"
        }
    })?;
    let m = rt.metrics();
    let sets = SkilSet::ORDER
        .iter()
        .map(|s| StageLatency::new(s.name(), m.set(*s)))
        .collect();
    let mut stages = stage_latency(m, &STAGES);
    // The policy's own stages (`Policy::stage_seconds`), after its total.
    let own: Vec<&str> = m.stages().filter(|s| s.starts_with("policy/")).collect();
    stages.extend(stage_latency(m, &own));

    // Each variant (e.g. one sample, the ensemble) is its own policy (and generator).
    let variants = trainable.inference_variants(&checkpoint.path)?;
    let mut inference = Vec::new();
    for InferenceVariant {
        samples,
        ddim_steps,
        mut policy,
    } in variants
    {
        let mut stats = LatencyStats::default();
        let mut own: Vec<(&str, LatencyStats)> = Vec::new();
        for i in 0..args.iters + 2 {
            policy.reset();
            let t0 = Instant::now();
            policy
                .act(&window)
                .map_err(|e| anyhow::anyhow!("policy inference: {e}"))?;
            if i >= 2 {
                stats.record(t0.elapsed().as_secs_f64());
                for (stage, seconds) in policy.stage_seconds() {
                    match own.iter_mut().find(|(s, _)| *s == stage) {
                        Some((_, st)) => st.record(seconds),
                        None => {
                            let mut st = LatencyStats::default();
                            st.record(seconds);
                            own.push((stage, st));
                        }
                    }
                }
            }
        }
        let name = format!("policy ×{samples}");
        inference.push(InferenceLatency {
            samples,
            ddim_steps,
            latency: StageLatency::new(&name, stats.summary()),
            stages: own
                .iter()
                .map(|(stage, st)| StageLatency::new(&format!("{name}: {stage}"), st.summary()))
                .collect(),
        });
    }
    let mut async_control = Vec::new();
    for &hz in &args.async_hz {
        async_control.push(async_run(pipeline, spec, checkpoint, reference, args, hz)?);
    }
    Ok(BenchReport {
        task: spec.task.name.clone(),
        checkpoint: checkpoint.path.display().to_string(),
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        tick: StageLatency::new("tick", tick.summary()),
        sets,
        stages,
        inference,
        async_control,
    })
}

/// Starts the next timed episode: test split, seed `seed + episode`, and counts it.
fn next_test_episode(
    rt: &mut skil_runtime::Runtime,
    seed: u64,
    episode: &mut u64,
) -> anyhow::Result<()> {
    let setup = EpisodeSetup {
        seed: seed + *episode,
        split: Split::Test,
        situation: 0,
        instance: None,
    };
    *episode += 1;
    rt.reset_episode(setup)
        .map_err(|e| anyhow::anyhow!("episode reset: {e}"))
}

/// `args.ticks` real-time ticks at `hz` with asynchronous inference.
fn async_run(
    pipeline: &Pipeline,
    spec: &skil_core::spec::TaskSpec,
    checkpoint: &CheckedCheckpoint,
    reference: &Path,
    args: &BenchOptions,
    hz: f64,
) -> anyhow::Result<AsyncControl> {
    if !(hz.is_finite() && hz > 0.0) {
        anyhow::bail!("--async-hz {hz}: a control rate must be > 0 Hz");
    }
    let mut rt = policy_runtime(pipeline, spec, checkpoint, Some(reference))?
        .with_pacing(skil_runtime::Pacing::RealTime, hz)
        .with_async_inference();
    let mut episode = 0;
    next_test_episode(&mut rt, args.seed, &mut episode)?;
    for _ in 0..args.ticks {
        if rt.tick().is_some() {
            next_test_episode(&mut rt, args.seed, &mut episode)?;
        }
    }
    let m = rt.metrics();
    Ok(AsyncControl {
        hz,
        period: StageLatency::new("tick period", m.stage(skil_runtime::TICK_PERIOD)),
        jitter: StageLatency::new("|period − 1/hz|", m.stage(skil_runtime::TICK_JITTER)),
        tick: StageLatency::new("tick work", m.stage(skil_runtime::TICK_WORK)),
        inference: StageLatency::new("inference (worker)", m.stage("inference")),
        idle_ticks: m.counter("async_idle_ticks"),
        stale_actions: m.counter(skil_runtime::ASYNC_STALE_ACTIONS),
    })
}

fn rows(s: &mut String, rows: &[&StageLatency]) {
    for l in rows {
        s.push_str(&format!(
            "| {} | {:.2} | {:.2} | {:.2} | {} |\n",
            l.stage, l.mean_ms, l.p50_ms, l.p99_ms, l.count
        ));
    }
}

/// The report as Markdown.
pub fn markdown(r: &BenchReport) -> String {
    const HEAD: &str = "| | mean ms | p50 ms | p99 ms | samples |\n|---|---|---|---|---|\n";
    let mut s = format!(
        "# {} — skil bench ({}, {} threads)\n\n## Control tick\n\n{HEAD}",
        r.task, r.checkpoint, r.threads
    );
    rows(&mut s, &[&r.tick]);
    s.push_str("\n## Per system set\n\n");
    s.push_str(HEAD);
    rows(&mut s, &r.sets.iter().collect::<Vec<_>>());
    s.push_str("\n## Per stage\n\n");
    s.push_str(HEAD);
    rows(&mut s, &r.stages.iter().collect::<Vec<_>>());
    match r.inference.first() {
        Some(i) if i.ddim_steps > 0 => s.push_str(&format!(
            "\n## Policy inference alone (DDIM {} steps, one chunk)\n\n{HEAD}",
            i.ddim_steps
        )),
        Some(_) => s.push_str(&format!(
            "\n## Policy inference alone (one chunk)\n\n{HEAD}"
        )),
        None => {}
    }
    rows(
        &mut s,
        &r.inference
            .iter()
            .flat_map(|i| std::iter::once(&i.latency).chain(&i.stages))
            .collect::<Vec<_>>(),
    );
    for a in &r.async_control {
        s.push_str(&format!(
            "\n## Real time at {} Hz, asynchronous inference\n\n{HEAD}",
            a.hz
        ));
        rows(&mut s, &[&a.period, &a.jitter, &a.tick, &a.inference]);
        s.push_str(&format!(
            "\n{} ticks without an action; {} stale actions dropped.\n",
            a.idle_ticks, a.stale_actions
        ));
    }
    s
}
