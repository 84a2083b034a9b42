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

use crate::config::ADDED_FIELDS;
use crate::train_state::TrainState;
use crate::{PolicyError, PolicyNormalizer, SkilModel, SkilPolicyConfig};

/// The value of the `format` field.
pub const CHECKPOINT_FORMAT: &str = "skil-policy-checkpoint";
/// The current checkpoint version. Version 2 added the TCP-relative fields of the
/// configuration (`ADDED_FIELDS`); version 1 checkpoints read with their defaults.
pub const CHECKPOINT_VERSION: u32 = 2;
/// The oldest checkpoint version this build reads.
pub const OLDEST_CHECKPOINT_VERSION: u32 = 1;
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
        let mut value: serde_json::Value =
            serde_json::from_str(json).map_err(|e| bad(format!("metadata: {e}")))?;
        // Fields added to the configuration after version 1 read as what older checkpoints were
        // trained with.
        let old = value.get("version").and_then(|v| v.as_u64()) == Some(1);
        if let Some(config) = value
            .get_mut("config")
            .and_then(|c| c.as_object_mut())
            .filter(|_| old)
        {
            for (field, default) in ADDED_FIELDS {
                config
                    .entry(field)
                    .or_insert(serde_json::Value::Bool(default));
            }
        }
        let meta: CheckpointMeta =
            serde_json::from_value(value).map_err(|e| bad(format!("metadata: {e}")))?;
        let versions = OLDEST_CHECKPOINT_VERSION..=CHECKPOINT_VERSION;
        if meta.format != CHECKPOINT_FORMAT || !versions.contains(&meta.version) {
            return Err(bad(format!(
                "format `{}` version {} (this build reads `{CHECKPOINT_FORMAT}` versions {OLDEST_CHECKPOINT_VERSION} to {CHECKPOINT_VERSION})",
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

    /// `fuzz/seeds_checkpoint/tiny.safetensors` is a version-1 resume checkpoint, written before
    /// checkpoints went through skil-tensor-io and before the TCP-relative fields.
    #[test]
    fn a_version_1_checkpoint_reads_with_the_added_defaults_and_rewrites_its_tensors_byte_for_byte()
    {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fuzz/seeds_checkpoint/tiny.safetensors");
        let old = std::fs::read(&path).unwrap();
        let mut ckpt = Checkpoint::read(&path).unwrap();
        assert_eq!(ckpt.meta.version, 1);
        assert!(!ckpt.meta.config.tcp_relative());
        assert!(!ckpt.ema.is_empty());
        let model = ckpt.ema_model(&Device::flex()).unwrap();
        assert_eq!(skil_nn::params::export_params(&model).unwrap(), ckpt.ema);
        let dir = tempfile::tempdir().unwrap();
        let copy = dir.path().join("copy.safetensors");
        ckpt.save(&copy).unwrap();
        let again = Checkpoint::read(&copy).unwrap();
        assert_eq!(again.meta, ckpt.meta);
        assert_eq!(again.model, ckpt.model);
        assert_eq!(again.optimizer, ckpt.optimizer);
        // Everything but the metadata is as the old writer wrote it: the same tensors at the same
        // offsets, so the files end alike.
        let new = std::fs::read(&copy).unwrap();
        let tensor_bytes =
            |b: &[u8]| b.len() - 8 - u64::from_le_bytes(b[..8].try_into().unwrap()) as usize;
        assert_eq!(tensor_bytes(&new), tensor_bytes(&old));
        assert_eq!(
            new[new.len() - tensor_bytes(&new)..],
            old[old.len() - tensor_bytes(&old)..]
        );
        // Version 2 of the same metadata writes the added fields.
        ckpt.meta.version = CHECKPOINT_VERSION;
        ckpt.save(&copy).unwrap();
        let json = TensorFile::parse(&std::fs::read(&copy).unwrap())
            .unwrap()
            .metadata(META_KEY)
            .unwrap()
            .to_string();
        for (field, _) in ADDED_FIELDS {
            assert!(json.contains(&format!("\"{field}\":false")), "{json}");
        }
        assert_eq!(
            Checkpoint::read(&copy).unwrap().meta.config,
            ckpt.meta.config
        );
    }

    #[test]
    fn a_version_2_checkpoint_without_an_added_field_is_refused() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fuzz/seeds_checkpoint/tiny.safetensors");
        let mut ckpt = Checkpoint::read(&path).unwrap();
        ckpt.meta.version = CHECKPOINT_VERSION;
        let dir = tempfile::tempdir().unwrap();
        let copy = dir.path().join("copy.safetensors");
        ckpt.save(&copy).unwrap();
        // A version-1 file never has the added fields; a version-2 file that lacks one is
        // damaged. Rename the field in place (the metadata is a JSON string in the header).
        let bytes = std::fs::read(&copy).unwrap();
        let (from, to) = (
            br#"\"tcp_relative_actions\":false"#.as_slice(),
            br#"\"tcp_relative_action\":false "#.as_slice(),
        );
        let at = bytes
            .windows(from.len())
            .position(|w| w == from)
            .expect("the field in the header");
        let mut damaged = bytes.clone();
        damaged[at..at + to.len()].copy_from_slice(to);
        std::fs::write(&copy, damaged).unwrap();
        let err = Checkpoint::read(&copy).expect_err("missing field");
        assert!(err.to_string().contains("tcp_relative_actions"), "{err}");
    }
}
