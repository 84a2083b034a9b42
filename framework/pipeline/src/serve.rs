//! Serve: a trained policy behind `PolicyService` (`skil serve CHECKPOINT --spec SPEC`), built
//! as `eval` builds it — the checked checkpoint loaded by the `[policy]` plugin and, when the
//! policy reads descriptors, keypoint perception with the task's reference.

use std::path::{Path, PathBuf};

use anyhow::Context;
use skil_bridge::{PolicyLoader, ServedPolicy, proto};
use skil_core::plugin::kind;
use skil_keypoints::{DepthConfig, KeypointPerception};

use crate::Pipeline;
use crate::eval::{load_policy, reads_descriptors, reference_beside};
use crate::spec::{extractor, load_reference, load_spec, reference_path};

/// The policy of `checkpoint`, trained on `spec`, ready to serve; `reference` defaults as in
/// `eval`.
pub fn served_policy(
    pipeline: &Pipeline,
    spec: &Path,
    checkpoint: &Path,
    reference: Option<&Path>,
) -> anyhow::Result<ServedPolicy> {
    let registry = pipeline.registry();
    let spec = load_spec(pipeline, spec)?;
    let section = spec
        .policy
        .as_ref()
        .context("the spec has no [policy] section")?;
    let plugin = spec.plugin_name(&section.plugin);
    let checked = crate::checkpoint_compat::check(pipeline, &spec, checkpoint, false)?;
    let policy = load_policy(pipeline, &spec, &checked)?;
    let info = policy.info();
    let robot = registry
        .create::<kind::RobotKind>(&spec.plugin_name(&spec.robot.plugin), &spec.robot.params)
        .map_err(|e| anyhow::anyhow!("{}", spec.error_at("robot.plugin", e.to_string())))?
        .info();
    let (width, height) = spec
        .camera_model()
        .map_or((0, 0), |(k, _)| (k.width, k.height));
    let mut description = proto::PolicyDescription {
        protocol: String::new(),
        policy: plugin.clone(),
        task: spec.task.name.clone(),
        obs_horizon: info.obs_horizon as u32,
        action_horizon: info.action_horizon as u32,
        action_dim: info.action_dim as u32,
        state_dim: robot.state_dim as u32,
        reads_descriptors: false,
        keypoints: 0,
        image_width: width,
        image_height: height,
        control_hz: spec.task.control_hz,
    };
    let perception = if reads_descriptors(pipeline, &plugin) {
        let features = extractor(&spec, registry)?;
        // As `eval` finds it: given, else beside the checkpoint's dataset, else the run folder.
        let beside = reference_beside(checkpoint).filter(|p| p.is_file());
        let path = reference_path(&spec, reference.or(beside.as_deref()), None);
        let reference = load_reference(&spec, &path, features.as_ref())?;
        description.reads_descriptors = true;
        description.keypoints = reference.count() as u32;
        let (w, h) = reference.image_size();
        description.image_width = w;
        description.image_height = h;
        Some(Box::new(KeypointPerception::new(
            features,
            reference,
            DepthConfig::default(),
        )?) as Box<dyn skil_runtime::Perception>)
    } else {
        None
    };
    Ok(ServedPolicy {
        policy,
        perception,
        description,
    })
}

/// A loader for `PolicyService.Load` that builds policies on `pipeline` as [`served_policy`]
/// does.
pub fn loader(pipeline: Pipeline) -> PolicyLoader {
    let pipeline = std::sync::Mutex::new(pipeline);
    Box::new(move |request: &proto::LoadRequest| {
        let pipeline = pipeline.lock().unwrap_or_else(|e| e.into_inner());
        let reference = (!request.reference.is_empty()).then(|| PathBuf::from(&request.reference));
        served_policy(
            &pipeline,
            Path::new(&request.spec),
            Path::new(&request.checkpoint),
            reference.as_deref(),
        )
        .map_err(|e| format!("{e:#}"))
    })
}
