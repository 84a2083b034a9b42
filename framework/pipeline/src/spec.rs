//! From a spec to what the stages share: the checked spec, the task's run folder, the
//! `[keypoints]` section, the feature extractor of `[features]`, and the reference keypoints.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use skil_core::plugin::{FeatureExtractor, Registry, kind};
use skil_core::spec::{KeypointsSection, SpecOverride, TaskSpec};
use skil_keypoints::{REFERENCE_FILE, Reference};

use crate::Pipeline;

/// `runs/<task name>`: where outputs of a task go when no dataset folder is involved.
pub fn run_dir(spec: &TaskSpec) -> PathBuf {
    Path::new("runs").join(&spec.task.name)
}

/// The spec at `path` with the pipeline's `--set` overrides, fully checked against its
/// registry.
pub fn load_spec(pipeline: &Pipeline, path: &Path) -> anyhow::Result<TaskSpec> {
    let load = |overrides: &[SpecOverride]| {
        TaskSpec::validate_with(path, overrides, pipeline.registry())
            .map_err(|e| anyhow::anyhow!("invalid spec {}:\n{e}", path.display()))
    };
    let spec = load(pipeline.overrides())?;
    let Some(device) = pipeline.device() else {
        return Ok(spec);
    };
    // `--device` is the device key of the networks the spec has, after the user's overrides.
    let mut overrides = pipeline.overrides().to_vec();
    for (section, present) in [
        ("policy", spec.policy.is_some()),
        ("features", spec.features.is_some()),
    ] {
        if present {
            overrides.push(SpecOverride::parse(&format!(
                "{section}.params.device=\"{device}\""
            ))?);
        }
    }
    load(&overrides)
}

/// The spec's `[keypoints]` section.
pub fn keypoints_section(spec: &TaskSpec) -> anyhow::Result<&KeypointsSection> {
    spec.keypoints.as_ref().with_context(|| {
        format!(
            "{} has no [keypoints] section (proposer, count, mask): add one, e.g.\n\
             [keypoints]\nproposer = \"kmeans\"\ncount = 20\n\
             mask = {{ source = \"sim-segmentation\", objects = [\"cup\"] }}",
            spec.path().display()
        )
    })
}

/// The feature extractor of the spec's `[features]`.
pub fn extractor(
    spec: &TaskSpec,
    registry: &Registry,
) -> anyhow::Result<Box<dyn FeatureExtractor>> {
    let features = spec.features.as_ref().with_context(|| {
        format!(
            "{} has no [features] section: add one, e.g.\n[features]\nplugin = \"dinov2\"\n\
             params = {{ weights = \"dinov2-small\", resolution = 224 }}",
            spec.path().display()
        )
    })?;
    let name = spec.plugin_name(&features.plugin);
    registry
        .create::<kind::Features>(&name, &features.params)
        .with_context(|| format!("cannot create the feature extractor `{name}` ([features])"))
}

/// The reference file given, else `DIR/reference.safetensors` of the dataset, else
/// `runs/<task>/reference.safetensors`.
pub fn reference_path(spec: &TaskSpec, given: Option<&Path>, dataset: Option<&Path>) -> PathBuf {
    if let Some(p) = given {
        return p.to_path_buf();
    }
    if let Some(d) = dataset {
        let beside = d.join(REFERENCE_FILE);
        if beside.exists() {
            return beside;
        }
    }
    run_dir(spec).join(REFERENCE_FILE)
}

/// Loads the reference at `path`, checks it was made with `extractor`'s backbone and weights, and
/// sets how its keypoints are found from the spec's `[keypoints] source`.
pub fn load_reference(
    spec: &TaskSpec,
    path: &Path,
    extractor: &dyn FeatureExtractor,
) -> anyhow::Result<Reference> {
    let source = spec
        .keypoints
        .as_ref()
        .map(|k| k.source)
        .unwrap_or_default();
    let reference = Reference::load(path)?
        .with_source(source)
        .with_context(|| {
            format!(
                "[keypoints] source = \"{}\" cannot use the reference {}",
                source.as_str(),
                path.display()
            )
        })?;
    reference
        .check_backbone(&extractor.backbone_id())
        .with_context(|| format!("reference {} does not fit [features]", path.display()))?;
    if extractor.feature_dim() != reference.dim() {
        bail!(
            "reference {} has features of dimension {}, the backbone gives {}",
            path.display(),
            reference.dim(),
            extractor.feature_dim()
        );
    }
    Ok(reference)
}

/// Seconds per frame from `[task] control_hz`.
pub fn dt(spec: &TaskSpec) -> f64 {
    1.0 / spec.task.control_hz
}
