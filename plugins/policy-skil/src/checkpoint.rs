//! Checkpoints: one safetensors file per checkpoint, written atomically.
//!
//! ```text
//! ema.<module path>     F32   EMA weights (what inference uses), PyTorch layouts
//! model.<module path>   F32   raw training weights            (resume checkpoints only)
//! optimizer             U8    burn's AdamW state (burnpack)   (resume checkpoints only)
//! __metadata__ { "skil_policy": JSON }   format, version, config, normaliser, steps, and for
//!                                        resume checkpoints the training state
//! ```

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use serde::{Deserialize, Serialize};
use skil_dataset::write_atomic;
use skil_nn::NnError;
use skil_nn::params::{NamedTensors, load_params};
use skil_tensor_io::{Dtype, TensorFile, TensorWriter};

use crate::train_state::TrainState;
use crate::{PolicyError, PolicyNormalizer, SkilModel, SkilPolicyConfig};

/// The value of the `format` field.
pub const CHECKPOINT_FORMAT: &str = "skil-policy-checkpoint";
/// The current checkpoint version.
pub const CHECKPOINT_VERSION: u32 = 1;
const META_KEY: &str = "skil_policy";
const OPTIMIZER_TENSOR: &str = "optimizer";

/// The JSON stored in a checkpoint's safetensors metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// Always [`CHECKPOINT_FORMAT`].
    pub format: String,
    /// [`CHECKPOINT_VERSION`] when written.
    pub version: u32,
    /// The network and sampling configuration.
    pub config: SkilPolicyConfig,
    /// The normalisers fitted on the training split.
    pub normalizer: PolicyNormalizer,
    /// Hash of the task spec the policy was trained for, when the caller gave one.
    pub spec_hash: Option<String>,
    /// Optimiser steps done when the checkpoint was written.
    pub step: usize,
    /// EMA updates done.
    pub ema_step: usize,
    /// Everything needed to resume training (resume checkpoints only).
    pub train: Option<TrainState>,
}

/// A checkpoint read from disk.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// The file it was read from.
    pub path: PathBuf,
    /// Its metadata.
    pub meta: CheckpointMeta,
    /// EMA weights by module path.
    pub ema: NamedTensors,
    /// Raw training weights (resume checkpoints).
    pub model: Option<NamedTensors>,
    /// Optimiser state bytes (resume checkpoints).
    pub optimizer: Option<Vec<u8>>,
}

impl Checkpoint {
    /// Writes a checkpoint atomically (temporary file, then rename).
    pub(crate) fn write(
        path: &Path,
        meta: &CheckpointMeta,
        ema: &NamedTensors,
        model: Option<&NamedTensors>,
        optimizer: Option<&[u8]>,
    ) -> Result<(), PolicyError> {
        let bad = |message: String| PolicyError::Checkpoint {
            path: path.to_path_buf(),
            message,
        };
        let mut file = TensorWriter::new();
        file.push_f32_tensors("ema.", ema)
            .map_err(|e| bad(e.to_string()))?;
        if let Some(model) = model {
            file.push_f32_tensors("model.", model)
                .map_err(|e| bad(e.to_string()))?;
        }
        if let Some(bytes) = optimizer {
            file.push_bytes(OPTIMIZER_TENSOR, Dtype::U8, &[bytes.len()], bytes.to_vec())
                .map_err(|e| bad(e.to_string()))?;
        }
        let json = serde_json::to_string(meta).map_err(|e| bad(format!("metadata: {e}")))?;
        file.metadata(META_KEY, json);
        let bytes = file.to_bytes().map_err(|e| bad(e.to_string()))?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| PolicyError::io(dir, e))?;
        }
        write_atomic(path, &bytes).map_err(|e| PolicyError::io(path, e))
    }

    /// Writes this checkpoint (its metadata and every tensor it holds) to `path` atomically.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), PolicyError> {
        Self::write(
            path.as_ref(),
            &self.meta,
            &self.ema,
            self.model.as_ref(),
            self.optimizer.as_deref(),
        )
    }

    /// An inference checkpoint (EMA weights, no training state) of `model`.
    pub fn from_model(
        model: &SkilModel,
        config: &SkilPolicyConfig,
        normalizer: &PolicyNormalizer,
        spec_hash: Option<String>,
    ) -> Result<Self, PolicyError> {
        Ok(Self {
            path: PathBuf::new(),
            meta: CheckpointMeta {
                format: CHECKPOINT_FORMAT.into(),
                version: CHECKPOINT_VERSION,
                config: config.clone(),
                normalizer: normalizer.clone(),
                spec_hash,
                step: 0,
                ema_step: 0,
                train: None,
            },
            ema: skil_nn::params::export_params(model)?,
            model: None,
            optimizer: None,
        })
    }

    /// Reads a checkpoint; fails naming the file when it is not a SKIL policy checkpoint.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, PolicyError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| PolicyError::io(path, e))?;
        let bad = |message: String| PolicyError::Checkpoint {
            path: path.to_path_buf(),
            message,
        };
        let file = TensorFile::parse(&bytes).map_err(|e| bad(e.to_string()))?;
        let json = file.metadata(META_KEY).ok_or_else(|| {
            bad(format!(
                "no `{META_KEY}` metadata (not a SKIL policy checkpoint)"
            ))
        })?;
        let meta: CheckpointMeta =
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
        meta.normalizer
            .check(&meta.config)
            .map_err(|e| bad(format!("stored normaliser: {e}")))?;
        let optimizer = file.view(OPTIMIZER_TENSOR).ok().map(|t| t.data().to_vec());
        let read = |prefix: &str| {
            file.f32_with_prefix(prefix)
                .map_err(|e| bad(format!("invalid tensor file: {e}")))
        };
        let ema = read("ema.")?;
        let model = read("model.")?;
        Ok(Self {
            path: path.to_path_buf(),
            meta,
            ema,
            model: (!model.is_empty()).then_some(model),
            optimizer,
        })
    }

    /// Loads weights into a fresh network of the checkpoint's configuration on `device`;
    /// `prefix` (`ema.` or `model.`) is only used in error messages.
    pub(crate) fn load_weights(
        &self,
        tensors: &NamedTensors,
        prefix: &str,
        device: &Device,
    ) -> Result<SkilModel, PolicyError> {
        let model = SkilModel::init(&self.meta.config, device, 0)?;
        load_params(model, tensors)
            .map(SkilModel::with_sequential_ids)
            .map_err(|e| match e {
                NnError::MissingParam { name, expected } => PolicyError::MissingTensor {
                    path: self.path.clone(),
                    name: format!("{prefix}{name}"),
                    expected,
                },
                other => PolicyError::Checkpoint {
                    path: self.path.clone(),
                    message: format!("`{prefix}*` tensors: {other}"),
                },
            })
    }

    /// The EMA network (for inference) on `device`.
    pub fn ema_model(&self, device: &Device) -> Result<SkilModel, PolicyError> {
        self.load_weights(&self.ema, "ema.", device)
    }

    /// Fails naming the first field in which the checkpoint's configuration differs from
    /// `expected`.
    pub fn expect_config(&self, expected: &SkilPolicyConfig) -> Result<(), PolicyError> {
        self.refuse_difference(expected.first_difference(&self.meta.config))
    }

    /// Fails naming the first field in which the checkpoint's configuration differs from the
    /// one a spec describes (`expected`, as `skil train` would build it for that spec), the
    /// dimensions and horizons first. The [`EVAL_OVERRIDES`](crate::EVAL_OVERRIDES) are left
    /// out: evaluation sets them over the checkpoint's.
    pub fn expect_compatible(&self, expected: &SkilPolicyConfig) -> Result<(), PolicyError> {
        self.refuse_difference(expected.first_incompatibility(&self.meta.config))
    }

    /// A configuration difference `(field, expected, found)`, if any, as this file's mismatch.
    fn refuse_difference(
        &self,
        difference: Option<(String, String, String)>,
    ) -> Result<(), PolicyError> {
        match difference {
            None => Ok(()),
            Some((field, expected, found)) => Err(PolicyError::Mismatch {
                path: self.path.clone(),
                field,
                expected,
                found,
            }),
        }
    }

    /// Fails when the checkpoint records another spec hash than `expected` (or none).
    pub fn expect_spec_hash(&self, expected: &str) -> Result<(), PolicyError> {
        match &self.meta.spec_hash {
            Some(h) if h == expected => Ok(()),
            other => Err(PolicyError::Mismatch {
                path: self.path.clone(),
                field: "spec_hash".into(),
                expected: expected.into(),
                found: other.clone().unwrap_or_else(|| "none".into()),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `fuzz/seeds_checkpoint/tiny.safetensors` is a resume checkpoint written before
    /// checkpoints went through skil-tensor-io.
    #[test]
    fn a_checkpoint_of_the_previous_writer_reads_and_rewrites_byte_for_byte() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fuzz/seeds_checkpoint/tiny.safetensors");
        let old = std::fs::read(&path).unwrap();
        let ckpt = Checkpoint::read(&path).unwrap();
        assert!(!ckpt.ema.is_empty());
        let model = ckpt.ema_model(&Device::flex()).unwrap();
        assert_eq!(skil_nn::params::export_params(&model).unwrap(), ckpt.ema);
        let dir = tempfile::tempdir().unwrap();
        let copy = dir.path().join("copy.safetensors");
        ckpt.save(&copy).unwrap();
        assert_eq!(std::fs::read(&copy).unwrap(), old);
        let again = Checkpoint::read(&copy).unwrap();
        assert_eq!(again.meta, ckpt.meta);
        assert_eq!(again.model, ckpt.model);
        assert_eq!(again.optimizer, ckpt.optimizer);
    }
}
