//! Checkpoints: one safetensors file each, written atomically, laid out as SKIL's:
//!
//! ```text
//! ema.<module path>     F32   EMA weights (what inference uses), PyTorch layouts
//! model.<module path>   F32   raw training weights            (resume checkpoints only)
//! optimizer             U8    burn's AdamW state (burnpack)   (resume checkpoints only)
//! __metadata__ { "skil_dp_policy": JSON }   format, version, config, normalisers, steps, and
//!                                           for resume checkpoints the training state
//! ```

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use serde::{Deserialize, Serialize};
use skil_dataset::write_atomic;
use skil_nn::MinMaxNormalizer;
use skil_nn::params::{NamedTensors, export_params, load_params};
use skil_policy_skil::TrainState;
use skil_tensor_io::{Dtype, TensorFile, TensorWriter};

use crate::{DpError, DpModel, DpPolicyConfig};

/// The value of the `format` field.
pub const CHECKPOINT_FORMAT: &str = "skil-dp-checkpoint";
/// The current checkpoint version.
pub const CHECKPOINT_VERSION: u32 = 1;
const META_KEY: &str = "skil_dp_policy";
const OPTIMIZER_TENSOR: &str = "optimizer";

/// The min–max normalisers of the robot state, the action and (point-cloud policies) the
/// points' x, y, z, fitted on the training split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DpNormalizer {
    /// Robot state, S values.
    pub state: MinMaxNormalizer,
    /// Action, A values.
    pub action: MinMaxNormalizer,
    /// Point coordinates, 3 values (point-cloud policies only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<MinMaxNormalizer>,
}

/// The JSON stored in a checkpoint's safetensors metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DpCheckpointMeta {
    /// Always [`CHECKPOINT_FORMAT`].
    pub format: String,
    /// [`CHECKPOINT_VERSION`] when written.
    pub version: u32,
    /// The network and sampling configuration.
    pub config: DpPolicyConfig,
    /// The normalisers.
    pub normalizer: DpNormalizer,
    /// Hash of the task spec the policy was trained for.
    pub spec_hash: Option<String>,
    /// Optimiser steps done.
    pub step: usize,
    /// EMA updates done.
    pub ema_step: usize,
    /// Everything needed to resume training (resume checkpoints only).
    pub train: Option<TrainState>,
}

/// A checkpoint read from disk.
#[derive(Debug, Clone)]
pub struct DpCheckpoint {
    /// The file it was read from.
    pub path: PathBuf,
    /// Its metadata.
    pub meta: DpCheckpointMeta,
    /// EMA weights by module path.
    pub ema: NamedTensors,
    /// Raw training weights (resume checkpoints).
    pub model: Option<NamedTensors>,
    /// Optimiser state bytes (resume checkpoints).
    pub optimizer: Option<Vec<u8>>,
}

impl DpCheckpoint {
    /// Writes a checkpoint of `ema` (and, for resume checkpoints, the training weights and the
    /// optimiser state) atomically.
    pub(crate) fn write(
        path: &Path,
        meta: &DpCheckpointMeta,
        ema: &DpModel,
        training: Option<(&DpModel, &[u8])>,
    ) -> Result<(), DpError> {
        let bad = |e: String| DpError::checkpoint(path, e);
        let mut file = TensorWriter::new();
        file.push_f32_tensors("ema.", &export_params(ema)?)
            .map_err(|e| bad(e.to_string()))?;
        if let Some((model, optimizer)) = training {
            file.push_f32_tensors("model.", &export_params(model)?)
                .map_err(|e| bad(e.to_string()))?;
            file.push_bytes(
                OPTIMIZER_TENSOR,
                Dtype::U8,
                &[optimizer.len()],
                optimizer.to_vec(),
            )
            .map_err(|e| bad(e.to_string()))?;
        }
        let json = serde_json::to_string(meta).map_err(|e| bad(format!("metadata: {e}")))?;
        file.metadata(META_KEY, json);
        let bytes = file.to_bytes().map_err(|e| bad(e.to_string()))?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| DpError::io(dir, e))?;
        }
        write_atomic(path, &bytes).map_err(|e| bad(e.to_string()))
    }

    /// Reads a checkpoint; fails naming the file when it is not a dp policy checkpoint.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, DpError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| DpError::io(path, e))?;
        let bad = |e: String| DpError::checkpoint(path, e);
        let file = TensorFile::parse(&bytes).map_err(|e| bad(e.to_string()))?;
        let json = file.metadata(META_KEY).ok_or_else(|| {
            bad(format!(
                "no `{META_KEY}` metadata (not a dp policy checkpoint)"
            ))
        })?;
        let meta: DpCheckpointMeta =
            serde_json::from_str(json).map_err(|e| bad(format!("metadata: {e}")))?;
        if meta.format != CHECKPOINT_FORMAT || meta.version != CHECKPOINT_VERSION {
            return Err(bad(format!(
                "format `{}` version {} (this build reads `{CHECKPOINT_FORMAT}` version {CHECKPOINT_VERSION})",
                meta.format, meta.version
            )));
        }
        meta.config
            .validate()
            .map_err(|e| bad(format!("stored configuration: {e}")))?;
        let (s, a) = (meta.normalizer.state.dim(), meta.normalizer.action.dim());
        if (s, a) != (meta.config.state_dim, meta.config.action_dim) {
            return Err(bad(format!(
                "stored normalisers are for S = {s}, A = {a}, the configuration for S = {}, A = {}",
                meta.config.state_dim, meta.config.action_dim
            )));
        }
        let read = |prefix: &str| {
            file.f32_with_prefix(prefix)
                .map_err(|e| bad(format!("invalid tensor file: {e}")))
        };
        let (ema, model) = (read("ema.")?, read("model.")?);
        Ok(Self {
            path: path.to_path_buf(),
            meta,
            ema,
            model: (!model.is_empty()).then_some(model),
            optimizer: file.view(OPTIMIZER_TENSOR).ok().map(|t| t.data().to_vec()),
        })
    }

    /// A fresh network of the checkpoint's configuration on `device` with `tensors` (`ema.` or
    /// `model.` weights; `prefix` is for messages).
    pub(crate) fn load(
        &self,
        tensors: &NamedTensors,
        prefix: &str,
        device: &Device,
    ) -> Result<DpModel, DpError> {
        let model = DpModel::init(&self.meta.config, device, 0)?;
        load_params(model, tensors)
            .map(DpModel::with_sequential_ids)
            .map_err(|e| DpError::checkpoint(&self.path, format!("`{prefix}*` tensors: {e}")))
    }

    /// The EMA network (for inference) on `device`.
    pub fn ema_model(&self, device: &Device) -> Result<DpModel, DpError> {
        self.load(&self.ema, "ema.", device)
    }
}
