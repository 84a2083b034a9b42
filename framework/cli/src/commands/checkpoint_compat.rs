//! Whether a checkpoint fits the spec it is run with, checked when `eval`, `bench` and `run`
//! load it, before anything slower (the backbone, the simulator) is built.
//!
//! Two checks, in this order:
//!
//! 1. **The network**: the checkpoint's configuration must be the one `skil train` builds from
//!    this spec: keypoint count (`[keypoints] count`), the robot's state and action dimensions,
//!    the `[policy]` horizons and preset, and the model keys of `[policy.params]`. A mismatch is
//!    always an error naming the key and both values: such a checkpoint cannot run on this
//!    task (a robot with another action space faults on the first tick). Compatible by design,
//!    so never compared: `[policy.params]` `ensemble`, `inference_steps` (set over the
//!    checkpoint's), `execute_steps` and `seed`.
//! 2. **The spec's text**: the checkpoint records the hash of the spec files it was trained
//!    with. A spec that hashes otherwise (any edit, e.g. `[policy.eval]`, `[task] max_steps`, a
//!    camera or scene setting) is refused unless `--allow-spec-change` is given; then a warning
//!    names both hashes. A checkpoint that records no hash counts as a changed spec.

use std::path::{Path, PathBuf};

use anyhow::Context;
use skil_core::dataset::spec_hash;
use skil_core::plugin::{Registry, kind};
use skil_core::spec::TaskSpec;
use skil_policy_skil::{Checkpoint, PLUGIN_NAME};

use super::train::policy_config;

/// A checkpoint that passed [`check`], with what the policy plugin re-checks when the runtime
/// creates it.
#[derive(Debug)]
pub struct CheckedCheckpoint {
    /// The file.
    pub path: PathBuf,
    /// Its contents (`None` for a policy plugin other than `skil`, whose files are its own).
    pub checkpoint: Option<Checkpoint>,
    /// `[policy.params]` keys the `skil` plugin compares with the checkpoint when it loads it:
    /// the dimensions and horizons, and `spec_hash` unless the spec may have changed.
    pub plugin_params: toml::Table,
}

/// The spec key a configuration field comes from, for error messages.
fn spec_key(field: &str, robot: &str) -> String {
    match field {
        "num_keypoints" => "the keypoint count ([keypoints] count)".into(),
        "state_dim" => format!("the robot state dimension ([robot] plugin `{robot}`)"),
        "action_dim" => format!("the robot action dimension ([robot] plugin `{robot}`)"),
        "obs_horizon" | "prediction_horizon" | "action_horizon" => format!("[policy] {field}"),
        other => format!("the network setting `{other}` ([policy] preset / [policy.params])"),
    }
}

fn short(hash: &str) -> &str {
    hash.get(..12).unwrap_or(hash)
}

/// Reads the checkpoint at `path` and checks it against `spec` (see the module's doc); with
/// `allow_spec_change`, a spec whose files changed since training only warns.
pub fn check(
    spec: &TaskSpec,
    registry: &Registry,
    path: &Path,
    allow_spec_change: bool,
) -> anyhow::Result<CheckedCheckpoint> {
    let policy = spec
        .policy
        .as_ref()
        .context("the spec has no [policy] section")?;
    if policy.plugin != PLUGIN_NAME {
        return Ok(CheckedCheckpoint {
            path: path.to_path_buf(),
            checkpoint: None,
            plugin_params: toml::Table::new(),
        });
    }
    let ckpt = Checkpoint::read(path)?;
    let keypoints = spec
        .keypoints
        .as_ref()
        .context("the spec has no [keypoints] section (its count fixes the policy's input)")?;
    let robot_name = spec.plugin_name(&spec.robot.plugin);
    let robot = registry
        .create::<kind::RobotKind>(&robot_name, &spec.robot.params)
        .map_err(|e| spec.error_at("robot.plugin", e.to_string()))?
        .info();
    let expected = policy_config(spec, keypoints.count, robot.state_dim, robot.action_dim)
        .with_context(|| format!("the policy configuration of {}", spec.path().display()))?;
    if let Some((field, ours, theirs)) = expected.first_incompatibility(&ckpt.meta.config) {
        let hint = if field == "action_horizon" {
            "; to execute another number of actions per chunk, keep the trained action_horizon \
             and set [policy.params] execute_steps"
        } else {
            ""
        };
        anyhow::bail!(
            "checkpoint {}: {} is {theirs} in the checkpoint but {ours} in {}: it was trained for \
             another task or policy configuration{hint}",
            path.display(),
            spec_key(&field, &robot_name),
            spec.path().display(),
        );
    }
    let now = spec_hash(spec)?;
    let recorded = ckpt.meta.spec_hash.clone();
    let mut plugin_params = toml::Table::new();
    for (key, value) in [
        ("num_keypoints", expected.num_keypoints),
        ("state_dim", expected.state_dim),
        ("action_dim", expected.action_dim),
        ("obs_horizon", expected.obs_horizon),
        ("prediction_horizon", expected.prediction_horizon),
        ("action_horizon", expected.action_horizon),
    ] {
        plugin_params.insert(key.into(), toml::Value::Integer(value as i64));
    }
    if recorded.as_deref() == Some(now.as_str()) {
        plugin_params.insert("spec_hash".into(), toml::Value::String(now));
    } else {
        let was = recorded.as_deref().map_or_else(
            || "records no spec hash".to_string(),
            |h| format!("was trained with spec hash {}…", short(h)),
        );
        if !allow_spec_change {
            anyhow::bail!(
                "checkpoint {} {was}, but {} (with the files it includes) now hashes to {}…: the \
                 spec changed since training (its dimensions and network settings still match). \
                 Retrain, or pass --allow-spec-change to use the checkpoint with this spec anyway",
                path.display(),
                spec.path().display(),
                short(&now)
            );
        }
        eprintln!(
            "warning: checkpoint {} {was}; {} now hashes to {}… (using it anyway: \
             --allow-spec-change)",
            path.display(),
            spec.path().display(),
            short(&now)
        );
    }
    Ok(CheckedCheckpoint {
        path: path.to_path_buf(),
        checkpoint: Some(ckpt),
        plugin_params,
    })
}
