//! Whether a checkpoint fits the spec it is run with, checked when `eval`, `bench` and `run`
//! load it, before anything slower (the backbone, the simulator) is built.
//!
//! Two checks, in this order:
//!
//! 1. **The network**: the trainable policy of `[policy] plugin` checks that the checkpoint's
//!    dimensions, horizons and network settings are those it would train from this spec
//!    ([`TrainablePolicy::check_checkpoint`](crate::TrainablePolicy::check_checkpoint)). A
//!    mismatch is always an error naming the key and both values: such a checkpoint cannot run
//!    on this task (a robot with another action space faults on the first tick).
//! 2. **The spec's content**: the checkpoint records the spec hash it was trained with
//!    (`skil_dataset::spec_hash`: the parsed spec with its `--set` overrides, without
//!    `[policy.eval]`). A spec that hashes otherwise (any other changed value, e.g. `[task]
//!    max_steps`, a camera or scene setting) is refused unless `allow_spec_change`; then a
//!    warning names both hashes. Comments and formatting are not changes. A checkpoint that
//!    records no hash counts as a changed spec.
//!
//! A policy plugin that is not trainable reads its own files: its checkpoint is passed on
//! unchecked.

use std::path::{Path, PathBuf};

use anyhow::Context;
use skil_core::spec::TaskSpec;
use skil_dataset::spec_hash;

use crate::Pipeline;

/// A checkpoint that passed [`check`], with what the policy factory receives beside its path.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedCheckpoint {
    /// The file.
    pub path: PathBuf,
    /// `[policy.params]` keys the policy factory compares with the checkpoint when it loads
    /// it: the trainable policy's own (dimensions, horizons), and `spec_hash` unless the spec
    /// may have changed.
    pub plugin_params: toml::Table,
}

fn short(hash: &str) -> &str {
    hash.get(..12).unwrap_or(hash)
}

/// Reads the checkpoint at `path` and checks it against `spec` (see the module's doc); with
/// `allow_spec_change`, a spec whose files changed since training only warns.
pub fn check(
    pipeline: &Pipeline,
    spec: &TaskSpec,
    path: &Path,
    allow_spec_change: bool,
) -> anyhow::Result<CheckedCheckpoint> {
    let policy = spec
        .policy
        .as_ref()
        .context("the spec has no [policy] section")?;
    let Some(trainable) = pipeline.trainables().get(&spec.plugin_name(&policy.plugin)) else {
        return Ok(CheckedCheckpoint {
            path: path.to_path_buf(),
            plugin_params: toml::Table::new(),
        });
    };
    let fit = trainable.check_checkpoint(spec, pipeline.registry(), path)?;
    let now = spec_hash(spec)?;
    let mut plugin_params = fit.factory_params;
    if fit.spec_hash.as_deref() == Some(now.as_str()) {
        plugin_params.insert("spec_hash".into(), toml::Value::String(now));
    } else {
        let was = fit.spec_hash.as_deref().map_or_else(
            || "records no spec hash".to_string(),
            |h| format!("was trained with spec hash {}…", short(h)),
        );
        if !allow_spec_change {
            anyhow::bail!(
                "checkpoint {} {was}, but {} (with the files it includes and its --set \
                 overrides) now hashes to {}…: the spec changed since training (its dimensions and network settings still match). \
                 Retrain, or pass --allow-spec-change to use the checkpoint with this spec anyway",
                path.display(),
                spec.path().display(),
                short(&now)
            );
        }
        pipeline.reporter().warn(&format!(
            "warning: checkpoint {} {was}; {} now hashes to {}… (using it anyway: \
             --allow-spec-change)",
            path.display(),
            spec.path().display(),
            short(&now)
        ));
    }
    Ok(CheckedCheckpoint {
        path: path.to_path_buf(),
        plugin_params,
    })
}
