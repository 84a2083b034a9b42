//! Loading a [`DinoV2`] from Hugging Face `Dinov2Model` safetensors: the model is built by
//! burn's own initialisation ([`DinoV2Config::init`]), then every parameter is replaced through
//! skil-nn's parameter loader, which asks [`hf_name`] for the file's name of each module path.
//!
//! Names and layouts are Hugging Face's: Linear weights `[out, in]` (transposed by the loader to
//! burn's `[in, out]`), LayerNorm `weight` / `bias` (burn's `gamma` / `beta`), Conv2d
//! `[out, in, k, k]`, `embeddings.position_embeddings` `[1, 1 + G², D]`. Tensors are read
//! through skil-tensor-io, so F32, F16 and BF16 files load.
//! Files whose names carry a prefix (`dinov2.embeddings.cls_token` in a classification
//! checkpoint) load too. Tensors the backbone does not use (`embeddings.mask_token`, heads) are
//! ignored, except encoder layers beyond the configuration, which mean the wrong `model` was
//! chosen.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use skil_nn::NnError;
use skil_nn::params::{ParamSlot, load_params_from};
use skil_tensor_io::{TensorFile, TensorIoError};

use crate::config::DinoV2Config;
use crate::model::DinoV2;

/// Why weights could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("cannot read weights {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid safetensors.
    #[error("{} is not a valid safetensors file: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The file's sha256 differs from the `.sha256` beside it.
    #[error(
        "{} has sha256 {actual} but {} records {expected}: the file is corrupt or was replaced; fetch it again",
        path.display(), checksum_path(path).display()
    )]
    Checksum {
        /// The file.
        path: PathBuf,
        /// The recorded hash.
        expected: String,
        /// The file's hash.
        actual: String,
    },
    /// A tensor the model needs is not in the file.
    #[error("tensor `{name}` (shape {expected:?}) is missing from the weights file")]
    Missing {
        /// Hugging Face name.
        name: String,
        /// The shape the model needs.
        expected: Vec<usize>,
    },
    /// A tensor has another shape than the configuration needs.
    #[error(
        "tensor `{name}` has shape {actual:?} but the model needs {expected:?} (is `model` right for this file?)"
    )]
    Shape {
        /// Hugging Face name.
        name: String,
        /// The shape the model needs.
        expected: Vec<usize>,
        /// The file's shape.
        actual: Vec<usize>,
    },
    /// A tensor has an element type that cannot be converted to f32.
    #[error("tensor `{name}` has dtype {dtype} (supported: F32, F16, BF16)")]
    Dtype {
        /// Hugging Face name.
        name: String,
        /// The file's dtype.
        dtype: String,
    },
    /// The file holds parameters the configuration has no place for.
    #[error("tensor `{name}` is in the file but not in the model: {hint}")]
    Unexpected {
        /// Hugging Face name.
        name: String,
        /// What this probably means.
        hint: String,
    },
    /// The configuration itself is invalid.
    #[error("invalid DINOv2 configuration: {0}")]
    Config(String),
    /// The parameter loader refused the values given for a parameter.
    #[error(transparent)]
    Params(#[from] NnError),
}

/// The Hugging Face name of the parameter at `slot` (without the file's prefix): the module path
/// with enum variants left out (`mlp.Mlp.fc1` is `mlp.fc1`) and LayerNorm's `gamma` / `beta`
/// named `weight` / `bias`. Every other path already is its Hugging Face name.
pub fn hf_name(slot: &ParamSlot<'_>) -> String {
    let last = slot.names.len().saturating_sub(1);
    let in_norm = slot
        .containers
        .last()
        .is_some_and(|c| c == "Struct:LayerNorm");
    let parts: Vec<&str> = slot
        .names
        .iter()
        .zip(slot.containers)
        .enumerate()
        .filter(|(_, (_, container))| !container.starts_with("Enum:"))
        .map(|(i, (name, _))| match name.as_str() {
            "gamma" if i == last && in_norm => "weight",
            "beta" if i == last && in_norm => "bias",
            other => other,
        })
        .collect();
    parts.join(".")
}

/// The prefix before `embeddings.cls_token` in a file's names (`dinov2.` or `backbone.` in
/// checkpoints with heads), `""` for a bare `Dinov2Model`.
fn name_prefix(file: &TensorFile<'_>) -> String {
    file.names()
        .into_iter()
        .filter_map(|n| n.strip_suffix("embeddings.cls_token"))
        .min_by_key(|p| p.len())
        .unwrap_or("")
        .to_string()
}

/// The values of the parameter at `slot` from `file`, checked against the shape it needs.
fn read_param(
    file: &TensorFile<'_>,
    prefix: &str,
    slot: &ParamSlot<'_>,
    used: &mut BTreeSet<String>,
) -> Result<Vec<f32>, LoadError> {
    let name = hf_name(slot);
    let full = format!("{prefix}{name}");
    let view = file.view(&full).map_err(|_| LoadError::Missing {
        name: full.clone(),
        expected: slot.shape.to_vec(),
    })?;
    if view.shape() != slot.shape {
        return Err(LoadError::Shape {
            name: full,
            expected: slot.shape.to_vec(),
            actual: view.shape().to_vec(),
        });
    }
    let values = file.f32(&full).map_err(|e| match e {
        TensorIoError::Dtype { dtype, .. } => LoadError::Dtype {
            name: full.clone(),
            dtype: format!("{dtype:?}"),
        },
        _ => LoadError::Missing {
            name: full.clone(),
            expected: slot.shape.to_vec(),
        },
    })?;
    used.insert(name);
    Ok(values.values)
}

/// Refuses names under the prefix that were not loaded but look like backbone parameters of
/// another configuration (more layers, another feed-forward block, register tokens). Tensors the
/// backbone does not use (`embeddings.mask_token`, heads) are ignored.
fn check_unused(
    file: &TensorFile<'_>,
    prefix: &str,
    used: &BTreeSet<String>,
    config: &DinoV2Config,
) -> Result<(), LoadError> {
    for full in file.names() {
        let Some(name) = full.strip_prefix(prefix) else {
            continue;
        };
        if used.contains(name) {
            continue;
        }
        if let Some(rest) = name.strip_prefix("encoder.layer.") {
            let layers = config.num_layers;
            let hint = match rest.split('.').next().and_then(|i| i.parse::<usize>().ok()) {
                Some(i) if i >= layers => format!(
                    "the file has more than the configuration's {layers} layers; choose the matching `model`"
                ),
                _ => {
                    "its layer has another structure (MLP vs SwiGLU?); choose the matching `model`"
                        .into()
                }
            };
            return Err(LoadError::Unexpected {
                name: full.to_string(),
                hint,
            });
        }
        if name == "embeddings.register_tokens" {
            return Err(LoadError::Unexpected {
                name: full.to_string(),
                hint: "the file has register tokens; choose a `-reg` model".into(),
            });
        }
    }
    Ok(())
}

/// The `.sha256` file recorded beside a weights file: `<path>.sha256`.
pub fn checksum_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".sha256");
    PathBuf::from(name)
}

/// Hex sha256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A model loaded from a file, with the file's sha256.
#[derive(Debug)]
pub struct Loaded {
    /// The model.
    pub model: DinoV2,
    /// Hex sha256 of the safetensors file.
    pub sha256: String,
}

/// Loads Hugging Face `Dinov2Model` weights from the safetensors buffer `bytes` (named `path` in
/// errors) into a model of shape `config`.
pub fn load_safetensors_bytes(
    config: &DinoV2Config,
    bytes: &[u8],
    path: &Path,
    device: &Device,
) -> Result<DinoV2, LoadError> {
    config.validate().map_err(LoadError::Config)?;
    let file = TensorFile::parse(bytes).map_err(|e| LoadError::Format {
        path: path.to_path_buf(),
        message: match e {
            TensorIoError::Format(message) => message,
            other => other.to_string(),
        },
    })?;
    let prefix = name_prefix(&file);
    let mut used = BTreeSet::new();
    let model = load_params_from(config.init(device), |slot: &ParamSlot<'_>| {
        read_param(&file, &prefix, slot, &mut used)
    })?;
    check_unused(&file, &prefix, &used, config)?;
    Ok(model)
}

/// Loads a safetensors file into a model of shape `config`. When `<file>.sha256` exists beside
/// it (as `skil weights fetch` writes), the file's hash must match it.
pub fn load_safetensors(
    config: &DinoV2Config,
    path: &Path,
    device: &Device,
) -> Result<Loaded, LoadError> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let sha256 = sha256_hex(&bytes);
    let recorded = checksum_path(path);
    if let Ok(text) = std::fs::read_to_string(&recorded) {
        let expected = text.split_whitespace().next().unwrap_or("").to_lowercase();
        if expected != sha256 {
            return Err(LoadError::Checksum {
                path: path.to_path_buf(),
                expected,
                actual: sha256,
            });
        }
    }
    let model = load_safetensors_bytes(config, &bytes, path, device)?;
    Ok(Loaded { model, sha256 })
}
