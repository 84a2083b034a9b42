//! The checks of a task spec that need the plugin registry: every plugin it names must be
//! registered or be a loadable shared library of the right kind. They live here, beside the
//! registry, so that the spec does not depend on the plugin module.

use std::path::Path;

use super::{PluginKind, Registry};
use crate::spec::{SpecError, SpecErrors, SpecOverride, TaskSpec, is_library_path};

impl TaskSpec {
    /// Reads the spec and checks it completely, including that every plugin it names is
    /// registered in `registry` or is a loadable shared library.
    pub fn validate(path: &Path, registry: &Registry) -> Result<Self, SpecErrors> {
        Self::validate_with(path, &[], registry)
    }

    /// [`TaskSpec::validate`] with `--set` overrides ([`TaskSpec::load_with`]).
    pub fn validate_with(
        path: &Path,
        overrides: &[SpecOverride],
        registry: &Registry,
    ) -> Result<Self, SpecErrors> {
        let spec = Self::load_with(path, overrides)?;
        spec.check_plugins(registry)?;
        Ok(spec)
    }

    /// Checks that every plugin the spec names exists (loading shared libraries it names).
    pub fn check_plugins(&self, registry: &Registry) -> Result<(), SpecErrors> {
        let errors = plugin_errors(self, registry);
        if errors.is_empty() {
            Ok(())
        } else {
            Err(SpecErrors(errors))
        }
    }
}

/// Checks every plugin name against the registry; library paths are loaded and their ABI checked.
fn plugin_errors(spec: &TaskSpec, registry: &Registry) -> Vec<SpecError> {
    let mut named: Vec<(PluginKind, &str, &str)> = vec![(
        PluginKind::Robot,
        spec.robot.plugin.as_str(),
        "robot.plugin",
    )];
    if let Some(env) = &spec.task.environment {
        named.push((PluginKind::Environment, env, "task.environment"));
    }
    if let Some(f) = &spec.features {
        named.push((PluginKind::FeatureExtractor, &f.plugin, "features.plugin"));
    }
    if let Some(k) = &spec.keypoints {
        named.push((
            PluginKind::KeypointProposer,
            &k.proposer,
            "keypoints.proposer",
        ));
        if let Some(m) = &k.mask {
            named.push((PluginKind::MaskSource, &m.source, "keypoints.mask.source"));
        }
    }
    if let Some(p) = &spec.policy {
        named.push((PluginKind::Policy, &p.plugin, "policy.plugin"));
    }
    if let Some(t) = &spec.tracker {
        named.push((PluginKind::Tracker, &t.plugin, "tracker.plugin"));
    }
    let mut errors = Vec::new();
    for (kind, name, key) in named {
        let resolved = spec.plugin_name(name);
        if is_library_path(name) && !Path::new(&resolved).is_file() {
            errors.push(spec.error_at(key, format!("plugin library not found: {resolved}")));
            continue;
        }
        if let Err(err) = registry.resolve(kind, &resolved) {
            errors.push(spec.error_at(key, err.to_string()));
        }
    }
    errors
}
