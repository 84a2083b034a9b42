//! Checkpoints: one safetensors file each, written atomically, as SKIL's.
//!
//! ```text
//! best.safetensors                 the policy: both modules' best EMA weights
//!   trajectory.<module path>  F32  trajectory prediction module
//!   action.<module path>      F32  trajectory-to-action module
//!   __metadata__ { "skil_h": JSON }  format skil-h-checkpoint, version, config, normalisers
//! trajectory_last / action_last / trajectory_best.safetensors   one module's stage files
//!   ema.<module path>, model.<module path>, optimizer (resume files only)
//!   __metadata__ { "skil_h": JSON }  format skil-h-stage, the stage, its training state
//! ```

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use serde::{Deserialize, Serialize};
use skil_dataset::write_atomic;
use skil_nn::NnError;
use skil_nn::params::{NamedTensors, load_params};
use skil_policy_skil::{PolicyError, TrainState};
use skil_tensor_io::{Dtype, TensorFile, TensorWriter};

use crate::{SkilHConfig, SkilHNormalizer, TrajectoryActionModel, TrajectoryPredictor};

/// The `format` of the policy file.
pub const CHECKPOINT_FORMAT: &str = "skil-h-checkpoint";
/// The `format` of a stage file.
pub const STAGE_FORMAT: &str = "skil-h-stage";
/// The version of both formats.
pub const CHECKPOINT_VERSION: u32 = 1;
const META_KEY: &str = "skil_h";
const OPTIMIZER_TENSOR: &str = "optimizer";

fn bad(path: &Path, message: impl Into<String>) -> PolicyError {
    PolicyError::Checkpoint {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Writes tensor groups (prefix, tensors), optimiser bytes and the metadata atomically.
fn write_file(
    path: &Path,
    meta: &impl Serialize,
    groups: &[(&str, &NamedTensors)],
    optimizer: Option<&[u8]>,
) -> Result<(), PolicyError> {
    let mut file = TensorWriter::new();
    for (prefix, tensors) in groups {
        file.push_f32_tensors(prefix, tensors)
            .map_err(|e| bad(path, e.to_string()))?;
    }
    if let Some(bytes) = optimizer {
        file.push_bytes(OPTIMIZER_TENSOR, Dtype::U8, &[bytes.len()], bytes.to_vec())
            .map_err(|e| bad(path, e.to_string()))?;
    }
    let json = serde_json::to_string(meta).map_err(|e| bad(path, format!("metadata: {e}")))?;
    file.metadata(META_KEY, json);
    let bytes = file.to_bytes().map_err(|e| bad(path, e.to_string()))?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| PolicyError::io(dir, e))?;
    }
    write_atomic(path, &bytes).map_err(|e| PolicyError::io(path, e))
}

/// Reads a file's bytes and its `skil_h` metadata of `format`.
fn read_file<M: for<'de> Deserialize<'de>>(
    path: &Path,
    format: &str,
) -> Result<(Vec<u8>, M), PolicyError> {
    let bytes = std::fs::read(path).map_err(|e| PolicyError::io(path, e))?;
    let file = TensorFile::parse(&bytes).map_err(|e| bad(path, e.to_string()))?;
    let json = file.metadata(META_KEY).ok_or_else(|| {
        bad(
            path,
            format!("no `{META_KEY}` metadata (not a SKIL-H file)"),
        )
    })?;
    let value: serde_json::Value =
        serde_json::from_str(json).map_err(|e| bad(path, format!("metadata: {e}")))?;
    let (found, version) = (value["format"].as_str(), value["version"].as_u64());
    if found != Some(format) || version != Some(u64::from(CHECKPOINT_VERSION)) {
        return Err(bad(
            path,
            format!(
                "format {} version {} (expected `{format}` version {CHECKPOINT_VERSION})",
                value["format"], value["version"]
            ),
        ));
    }
    let meta = serde_json::from_value(value).map_err(|e| bad(path, format!("metadata: {e}")))?;
    Ok((bytes, meta))
}

/// The tensors of `bytes` under `prefix`.
fn tensors(path: &Path, bytes: &[u8], prefix: &str) -> Result<NamedTensors, PolicyError> {
    TensorFile::parse(bytes)
        .and_then(|f| f.f32_with_prefix(prefix))
        .map_err(|e| bad(path, format!("invalid tensor file: {e}")))
}

/// Loads `tensors` into `fresh` (a network of the right configuration); `prefix` names them
/// in errors.
pub(crate) fn load_into<M: burn::module::Module>(
    fresh: M,
    tensors: &NamedTensors,
    path: &Path,
    prefix: &str,
) -> Result<M, PolicyError> {
    load_params(fresh, tensors)
        .map(skil_nn::params::with_sequential_ids)
        .map_err(|e| match e {
            NnError::MissingParam { name, expected } => PolicyError::MissingTensor {
                path: path.to_path_buf(),
                name: format!("{prefix}{name}"),
                expected,
            },
            other => bad(path, format!("`{prefix}*` tensors: {other}")),
        })
}

/// The metadata of a stage file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageMeta {
    /// Always [`STAGE_FORMAT`].
    pub format: String,
    /// [`CHECKPOINT_VERSION`].
    pub version: u32,
    /// `trajectory` or `action`.
    pub stage: String,
    /// Both modules' configuration.
    pub config: SkilHConfig,
    /// The normalisers of the run.
    pub normalizer: SkilHNormalizer,
    /// Hash of the task spec, when given.
    pub spec_hash: Option<String>,
    /// Optimiser steps of this stage done.
    pub step: usize,
    /// EMA updates done.
    pub ema_step: usize,
    /// The training state (resume files only).
    pub train: Option<TrainState>,
}

/// A stage file read from disk.
#[derive(Debug, Clone)]
pub(crate) struct StageFile {
    pub meta: StageMeta,
    pub ema: NamedTensors,
    pub model: Option<NamedTensors>,
    pub optimizer: Option<Vec<u8>>,
}

impl StageFile {
    pub fn write(
        path: &Path,
        meta: &StageMeta,
        ema: &NamedTensors,
        model: Option<(&NamedTensors, &[u8])>,
    ) -> Result<(), PolicyError> {
        let mut groups = vec![("ema.", ema)];
        if let Some((m, _)) = model {
            groups.push(("model.", m));
        }
        write_file(path, meta, &groups, model.map(|(_, o)| o))
    }

    pub fn read(path: &Path, stage: &str) -> Result<Self, PolicyError> {
        let (bytes, meta): (_, StageMeta) = read_file(path, STAGE_FORMAT)?;
        if meta.stage != stage {
            return Err(bad(
                path,
                format!("a `{}` stage file, expected `{stage}`", meta.stage),
            ));
        }
        meta.config
            .validate()
            .map_err(|e| bad(path, format!("stored configuration: {e}")))?;
        let model = tensors(path, &bytes, "model.")?;
        let optimizer = TensorFile::parse(&bytes)
            .ok()
            .and_then(|f| f.view(OPTIMIZER_TENSOR).ok().map(|t| t.data().to_vec()));
        Ok(Self {
            ema: tensors(path, &bytes, "ema.")?,
            model: (!model.is_empty()).then_some(model),
            optimizer,
            meta,
        })
    }
}

/// The metadata of the policy file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkilHCheckpointMeta {
    /// Always [`CHECKPOINT_FORMAT`].
    pub format: String,
    /// [`CHECKPOINT_VERSION`].
    pub version: u32,
    /// Both modules' configuration.
    pub config: SkilHConfig,
    /// The normalisers fitted on the training split.
    pub normalizer: SkilHNormalizer,
    /// Hash of the task spec, when given.
    pub spec_hash: Option<String>,
    /// The trajectory module's step of its weights.
    pub trajectory_step: usize,
    /// The action module's step of its weights.
    pub action_step: usize,
}

/// A SKIL-H policy file: both modules' EMA weights.
#[derive(Debug, Clone)]
pub struct SkilHCheckpoint {
    /// The file it was read from.
    pub path: PathBuf,
    /// Its metadata.
    pub meta: SkilHCheckpointMeta,
    /// The trajectory prediction module's weights.
    pub trajectory: NamedTensors,
    /// The trajectory-to-action module's weights.
    pub action: NamedTensors,
}

impl SkilHCheckpoint {
    /// Writes it to `path` atomically.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), PolicyError> {
        write_file(
            path.as_ref(),
            &self.meta,
            &[("trajectory.", &self.trajectory), ("action.", &self.action)],
            None,
        )
    }

    /// Reads a policy file; fails naming the file when it is not one.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, PolicyError> {
        let path = path.as_ref();
        let (bytes, meta): (_, SkilHCheckpointMeta) = read_file(path, CHECKPOINT_FORMAT)?;
        meta.config
            .validate()
            .map_err(|e| bad(path, format!("stored configuration: {e}")))?;
        Ok(Self {
            path: path.to_path_buf(),
            trajectory: tensors(path, &bytes, "trajectory.")?,
            action: tensors(path, &bytes, "action.")?,
            meta,
        })
    }

    /// Both networks on `device`.
    pub fn models(
        &self,
        device: &Device,
    ) -> Result<(TrajectoryPredictor, TrajectoryActionModel), PolicyError> {
        let c = &self.meta.config;
        Ok((
            load_into(
                TrajectoryPredictor::init(c, device, 0)?,
                &self.trajectory,
                &self.path,
                "trajectory.",
            )?,
            load_into(
                TrajectoryActionModel::init(c, device, 0)?,
                &self.action,
                &self.path,
                "action.",
            )?,
        ))
    }
}
