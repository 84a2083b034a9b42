//! Stages on a remote environment (`[task] environment = "remote"`, an `EnvService` server such
//! as `python -m skil_bridge.metaworld`): the runtime with the server's own scripted expert as
//! its policy, and demonstrations collected with it.
//!
//! A demonstration is written only when its episode succeeded: an episode that ends in a fault
//! (the server died, hung past its deadline or sent a malformed message) is counted as a
//! failure with its reason and never reaches the dataset, and the next episode starts on a
//! restarted server.

use std::time::Instant;

use anyhow::Context;
use skil_bridge::{RemoteEnvironment, RemoteExpert, RemoteSettings};
use skil_core::plugin::{EpisodeSetup, Registry};
use skil_core::spec::TaskSpec;
use skil_dataset::{CameraMeta, DatasetHeader, DatasetWriter, dataset_hash};
use skil_runtime::{EpisodeEnd, RecordLayout, RobotPlugin, Runtime, Supplied};

use crate::Pipeline;
use crate::collect::{CollectOptions, CollectReport};
use crate::report::{ProgressEvent, Stage, StageReport};

/// Whether `spec` runs on a remote environment.
pub fn is_remote(spec: &TaskSpec) -> bool {
    spec.task.environment.as_deref() == Some(skil_bridge::PLUGIN_NAME)
}

/// Connects to (or launches) the server of `spec`'s `[task.params]` and checks that it runs at
/// the spec's control rate.
pub fn connect(spec: &TaskSpec) -> anyhow::Result<RemoteEnvironment> {
    let settings = RemoteSettings::from_params(&spec.task.params, "task.params")
        .map_err(|e| anyhow::anyhow!("{}: {e}", spec.path().display()))?;
    let env = RemoteEnvironment::connect(settings)
        .with_context(|| format!("connecting to the env server of {}", spec.path().display()))?;
    let info = env.info();
    let hz = spec.task.control_hz;
    if (info.control_hz - hz).abs() > 1e-6 * hz.max(1.0) {
        anyhow::bail!(
            "{}: task.control_hz is {hz}, but the env server ({}, task {:?}) steps at {} Hz; \
             set task.control_hz = {}",
            spec.path().display(),
            info.server,
            info.task,
            info.control_hz,
            info.control_hz
        );
    }
    Ok(env)
}

/// The runtime of `spec` on its remote environment with the server's scripted expert as the
/// policy.
pub fn expert_runtime(spec: &TaskSpec, registry: &Registry) -> anyhow::Result<Runtime> {
    let env = connect(spec)?;
    let expert = RemoteExpert::new(env.handle())?;
    let supplied = Supplied {
        environment: Some(Box::new(env)),
        policy: Some(Box::new(expert)),
    };
    Runtime::from_spec_with(spec, registry, supplied).map_err(|e| anyhow::anyhow!("{e}"))
}

/// The dataset header and record layout for episodes of `rt`: its environment's camera (or the
/// spec's `[camera]`) and its robot's dimensions.
pub fn recording_header(
    spec: &TaskSpec,
    rt: &mut Runtime,
) -> anyhow::Result<(DatasetHeader, RecordLayout)> {
    let robot = spec.plugin_name(&spec.robot.plugin);
    let info = rt
        .world_mut()
        .get_resource_mut::<RobotPlugin>()
        .context("the runtime has no robot")?
        .get()
        .info();
    let (k, e, segmentation) = match rt.environment_camera() {
        Some(c) => (c.intrinsics, c.extrinsics, c.segmentation),
        None => {
            let (k, e) = spec
                .camera_model()
                .context("neither the environment nor the spec's [camera] gives the camera")?;
            (k, e, true)
        }
    };
    let header = DatasetHeader::new(
        &dataset_hash(spec)?,
        &spec.task.name,
        &robot,
        CameraMeta::new(&k, &e),
        info.state_dim,
        info.action_dim,
    )
    .with_fps(spec.task.control_hz)
    .with_task_text(&spec.task.description);
    let layout = RecordLayout {
        width: k.width,
        height: k.height,
        state_dim: info.state_dim,
        action_dim: Some(info.action_dim),
        segmentation,
    };
    Ok((header, layout))
}

/// Collects `args.episodes` successful demonstrations of the server's expert.
pub fn collect(
    pipeline: &Pipeline,
    spec: &TaskSpec,
    args: &CollectOptions,
) -> anyhow::Result<CollectReport> {
    let t0 = Instant::now();
    let mut rt = expert_runtime(spec, pipeline.registry())?;
    pipeline.attach_observers(&mut rt)?;
    let (header, layout) = recording_header(spec, &mut rt)?;
    rt.record_episodes(Some(layout));
    let mut writer = DatasetWriter::create(&args.out, header, args.overwrite)
        .with_context(|| format!("collecting into {}", args.out.display()))?;
    let robot = spec.plugin_name(&spec.robot.plugin);
    let max_attempts = args.episodes * 3 + 10;
    let reporter = pipeline.reporter();
    let mut report = CollectReport {
        task: spec.task.name.clone(),
        out: args.out.clone(),
        written: 0,
        attempts: 0,
        successes: 0,
        frames: 0,
        bytes: 0,
        seconds: 0.0,
        failures: Vec::new(),
    };
    let mut seed = args.seed;
    while report.written < args.episodes && report.attempts < max_attempts {
        let setup = EpisodeSetup {
            seed,
            split: args.split,
            situation: args.situation,
            instance: None,
        };
        seed += 1;
        report.attempts += 1;
        let end = match rt.reset_episode(setup.clone()) {
            Ok(()) => loop {
                if let Some(end) = rt.tick() {
                    break end;
                }
            },
            Err(e) => EpisodeEnd::Fault(e.to_string()),
        };
        let data = rt.take_recording();
        let labels = rt.latest_frame().and_then(|f| f.labels.as_deref().cloned());
        match (&end, data) {
            (EpisodeEnd::Success, Some(data)) => {
                report.successes += 1;
                let info = skil_sim::collect::episode_info(&robot, &setup, true, labels);
                let entry = writer.write_episode(&data, info)?;
                report.frames += entry.frames;
                report.bytes +=
                    std::fs::metadata(args.out.join(&entry.file)).map_or(0, |m| m.len());
                report.written += 1;
            }
            (EpisodeEnd::Fault(reason), _) => {
                report
                    .failures
                    .push((setup.seed, format!("fault: {reason}")));
            }
            (other, _) => {
                let message = rt
                    .last_rejection()
                    .map(|r| format!("; the guard last refused: {r}"))
                    .unwrap_or_default();
                report
                    .failures
                    .push((setup.seed, format!("{}{message}", end_name(other))));
            }
        }
        reporter.progress(&ProgressEvent {
            stage: Stage::Collect,
            done: report.written as u64,
            total: args.episodes as u64,
            message: &format!("({} tried)", report.attempts),
        });
    }
    reporter.progress_done(Stage::Collect);
    writer.finish();
    report.seconds = t0.elapsed().as_secs_f64();
    if report.written < args.episodes {
        anyhow::bail!(
            "only {} of {} successful episodes after {} attempts (last failure: {})",
            report.written,
            args.episodes,
            report.attempts,
            report
                .failures
                .last()
                .map(|(s, f)| format!("seed {s}: {f}"))
                .unwrap_or_default()
        );
    }
    reporter.stage_done(StageReport::Collect(&report));
    Ok(report)
}

fn end_name(end: &EpisodeEnd) -> &'static str {
    match end {
        EpisodeEnd::Success => "success",
        EpisodeEnd::Timeout => "no success within the episode's steps",
        EpisodeEnd::Failed => "the env ended the episode",
        EpisodeEnd::Fault(_) => "fault",
    }
}
