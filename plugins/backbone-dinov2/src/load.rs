//! Building a [`DinoV2`] from Hugging Face `Dinov2Model` safetensors (or random values).
//!
//! Names and layouts are Hugging Face's: Linear weights `[out, in]` (transposed here to burn's
//! `[in, out]`), Conv2d `[out, in, k, k]`, `embeddings.position_embeddings` `[1, 1 + G², D]`.
//! Files whose names carry a prefix (`dinov2.embeddings.cls_token` in a classification
//! checkpoint) load too. Tensors the backbone does not use (`embeddings.mask_token`, heads) are
//! ignored, except encoder layers beyond the configuration, which mean the wrong `model` was
//! chosen.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use burn::module::Param;
use burn::nn::conv::Conv2dConfig;
use burn::nn::{LayerNorm, LayerNormConfig, Linear};
use burn::tensor::{Device, Tensor, TensorData};
use safetensors::{Dtype, SafeTensors};
use skil_core::rng::SplitMix64;

use crate::config::{DinoV2Config, FfnKind};
use crate::model::{
    Attention, DinoV2, Embeddings, Encoder, Ffn, Layer, LayerScale, Mlp, PatchEmbeddings,
    SelfAttention, SelfOutput, SwiGlu,
};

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
}

/// Where the builder gets each parameter: `get(name, shape)` returns the values in Hugging Face
/// layout, row-major.
pub(crate) trait Source {
    fn get(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f32>, LoadError>;
}

/// Random parameters: weights N(0, 0.02), biases 0, LayerNorm weights and layer scales 1.
pub(crate) struct RandomSource(SplitMix64);

impl RandomSource {
    pub(crate) fn new(seed: u64) -> Self {
        Self(SplitMix64::new(seed ^ skil_core::rng::GOLDEN_GAMMA))
    }

    fn uniform(&mut self) -> f64 {
        self.0.open_unit()
    }
}

impl Source for RandomSource {
    fn get(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f32>, LoadError> {
        let n = shape.iter().product();
        let is_norm = name.contains("norm") && name.ends_with(".weight");
        Ok(if name.ends_with(".bias") {
            vec![0.0; n]
        } else if is_norm || name.ends_with("lambda1") {
            vec![1.0; n]
        } else {
            (0..n)
                .map(|_| {
                    // Box–Muller.
                    let (u1, u2) = (self.uniform(), self.uniform());
                    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos() * 0.02) as f32
                })
                .collect()
        })
    }
}

fn f16_to_f32(bits: u16) -> f32 {
    let sign = u32::from(bits >> 15) << 31;
    let exp = u32::from((bits >> 10) & 0x1f);
    let frac = u32::from(bits & 0x3ff);
    let out = match (exp, frac) {
        (0, 0) => sign,
        (0, _) => {
            // Subnormal: normalise.
            let mut e = 127 - 15 + 1;
            let mut f = frac;
            while f & 0x400 == 0 {
                f <<= 1;
                e -= 1;
            }
            sign | (e << 23) | ((f & 0x3ff) << 13)
        }
        (0x1f, _) => sign | 0x7f80_0000 | (frac << 13),
        _ => sign | ((exp + 127 - 15) << 23) | (frac << 13),
    };
    f32::from_bits(out)
}

/// Parameters from a parsed safetensors file, with its name prefix.
pub(crate) struct SafetensorsSource<'a> {
    file: SafeTensors<'a>,
    prefix: String,
    used: BTreeSet<String>,
}

impl<'a> SafetensorsSource<'a> {
    pub(crate) fn new(file: SafeTensors<'a>) -> Self {
        // The prefix before `embeddings.cls_token`, e.g. `dinov2.` or `backbone.`.
        let prefix = file
            .names()
            .into_iter()
            .filter_map(|n| n.strip_suffix("embeddings.cls_token"))
            .min_by_key(|p| p.len())
            .unwrap_or("")
            .to_string();
        Self {
            file,
            prefix,
            used: BTreeSet::new(),
        }
    }

    /// The file's names under the prefix that look like backbone parameters but were not used.
    fn check_unused(&self, config: &DinoV2Config) -> Result<(), LoadError> {
        for full in self.file.names() {
            let Some(name) = full.strip_prefix(&self.prefix) else {
                continue;
            };
            if self.used.contains(name) {
                continue;
            }
            if let Some(rest) = name.strip_prefix("encoder.layer.") {
                let layers = config.num_layers;
                let hint = match rest.split('.').next().and_then(|i| i.parse::<usize>().ok()) {
                    Some(i) if i >= layers => format!(
                        "the file has more than the configuration's {layers} layers; choose the matching `model`"
                    ),
                    _ => "its layer has another structure (MLP vs SwiGLU?); choose the matching `model`".into(),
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
}

impl Source for SafetensorsSource<'_> {
    fn get(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f32>, LoadError> {
        let full = format!("{}{name}", self.prefix);
        let view = self.file.tensor(&full).map_err(|_| LoadError::Missing {
            name: full.clone(),
            expected: shape.to_vec(),
        })?;
        if view.shape() != shape {
            return Err(LoadError::Shape {
                name: full,
                expected: shape.to_vec(),
                actual: view.shape().to_vec(),
            });
        }
        let data = view.data();
        let values = match view.dtype() {
            Dtype::F32 => data
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
            Dtype::F16 => data
                .chunks_exact(2)
                .map(|c| f16_to_f32(u16::from_le_bytes([c[0], c[1]])))
                .collect(),
            Dtype::BF16 => data
                .chunks_exact(2)
                .map(|c| f32::from_bits(u32::from(u16::from_le_bytes([c[0], c[1]])) << 16))
                .collect(),
            other => {
                return Err(LoadError::Dtype {
                    name: full,
                    dtype: format!("{other:?}"),
                });
            }
        };
        self.used.insert(name.to_string());
        Ok(values)
    }
}

/// Builds tensors from a [`Source`] on one device.
struct Builder<'s, S: Source> {
    src: &'s mut S,
    device: &'s Device,
}

impl<S: Source> Builder<'_, S> {
    fn tensor<const N: usize>(
        &mut self,
        name: &str,
        shape: [usize; N],
    ) -> Result<Tensor<N>, LoadError> {
        let values = self.src.get(name, &shape)?;
        Ok(Tensor::from_data(
            TensorData::new(values, shape),
            self.device,
        ))
    }

    fn param<const N: usize>(
        &mut self,
        name: &str,
        shape: [usize; N],
    ) -> Result<Param<Tensor<N>>, LoadError> {
        self.tensor(name, shape).map(Param::from_tensor)
    }

    /// `name.weight` `[out, in]` (transposed to `[in, out]`) and `name.bias` `[out]`.
    fn linear(&mut self, name: &str, d_in: usize, d_out: usize) -> Result<Linear, LoadError> {
        let w = self.src.get(&format!("{name}.weight"), &[d_out, d_in])?;
        let mut t = vec![0.0f32; w.len()];
        for o in 0..d_out {
            for i in 0..d_in {
                t[i * d_out + o] = w[o * d_in + i];
            }
        }
        let weight = Tensor::<2>::from_data(TensorData::new(t, [d_in, d_out]), self.device);
        Ok(Linear {
            weight: Param::from_tensor(weight),
            bias: Some(self.param(&format!("{name}.bias"), [d_out])?),
        })
    }

    fn layer_norm(&mut self, name: &str, d: usize, eps: f64) -> Result<LayerNorm, LoadError> {
        let mut norm = LayerNormConfig::new(d).with_epsilon(eps).init(self.device);
        norm.gamma = self.param(&format!("{name}.weight"), [d])?;
        norm.beta = Some(self.param(&format!("{name}.bias"), [d])?);
        Ok(norm)
    }

    fn layer(&mut self, c: &DinoV2Config, i: usize) -> Result<Layer, LoadError> {
        let d = c.hidden_size;
        let p = format!("encoder.layer.{i}");
        let eps = c.layer_norm_eps;
        Ok(Layer {
            norm1: self.layer_norm(&format!("{p}.norm1"), d, eps)?,
            attention: Attention {
                attention: SelfAttention {
                    query: self.linear(&format!("{p}.attention.attention.query"), d, d)?,
                    key: self.linear(&format!("{p}.attention.attention.key"), d, d)?,
                    value: self.linear(&format!("{p}.attention.attention.value"), d, d)?,
                    num_heads: c.num_heads,
                },
                output: SelfOutput {
                    dense: self.linear(&format!("{p}.attention.output.dense"), d, d)?,
                },
            },
            layer_scale1: LayerScale {
                lambda1: self.param(&format!("{p}.layer_scale1.lambda1"), [d])?,
            },
            norm2: self.layer_norm(&format!("{p}.norm2"), d, eps)?,
            mlp: match c.ffn {
                FfnKind::Mlp => Ffn::Mlp(Mlp {
                    fc1: self.linear(&format!("{p}.mlp.fc1"), d, c.ffn_hidden)?,
                    fc2: self.linear(&format!("{p}.mlp.fc2"), c.ffn_hidden, d)?,
                }),
                FfnKind::SwiGlu => Ffn::SwiGlu(SwiGlu {
                    weights_in: self.linear(&format!("{p}.mlp.weights_in"), d, 2 * c.ffn_hidden)?,
                    weights_out: self.linear(&format!("{p}.mlp.weights_out"), c.ffn_hidden, d)?,
                }),
            },
            layer_scale2: LayerScale {
                lambda1: self.param(&format!("{p}.layer_scale2.lambda1"), [d])?,
            },
        })
    }
}

/// Builds a model of shape `config` with every parameter from `src`.
pub(crate) fn build<S: Source>(
    config: &DinoV2Config,
    src: &mut S,
    device: &Device,
) -> Result<DinoV2, LoadError> {
    config.validate().map_err(LoadError::Config)?;
    let d = config.hidden_size;
    let (p, g, ch) = (config.patch_size, config.pos_grid, config.num_channels);
    let mut b = Builder { src, device };
    let mut projection = Conv2dConfig::new([ch, d], [p, p])
        .with_stride([p, p])
        .init(device);
    projection.weight = b.param(
        "embeddings.patch_embeddings.projection.weight",
        [d, ch, p, p],
    )?;
    projection.bias = Some(b.param("embeddings.patch_embeddings.projection.bias", [d])?);
    let embeddings = Embeddings {
        cls_token: b.param("embeddings.cls_token", [1, 1, d])?,
        register_tokens: match config.num_register_tokens {
            0 => None,
            r => Some(b.param("embeddings.register_tokens", [1, r, d])?),
        },
        position_embeddings: b.param("embeddings.position_embeddings", [1, 1 + g * g, d])?,
        patch_embeddings: PatchEmbeddings { projection },
        pos_grid: g,
        patch_size: p,
        pos_interpolation: config.pos_interpolation,
    };
    let layer = (0..config.num_layers)
        .map(|i| b.layer(config, i))
        .collect::<Result<Vec<_>, _>>()?;
    let layernorm = b.layer_norm("layernorm", d, config.layer_norm_eps)?;
    Ok(DinoV2 {
        embeddings,
        encoder: Encoder { layer },
        layernorm,
        num_register_tokens: config.num_register_tokens,
        patch_size: p,
    })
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
    let file = SafeTensors::deserialize(bytes).map_err(|e| LoadError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut src = SafetensorsSource::new(file);
    let model = build(config, &mut src, device)?;
    src.check_unused(config)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f16_conversion_covers_normal_subnormal_and_special_values() {
        assert_eq!(f16_to_f32(0x3c00), 1.0);
        assert_eq!(f16_to_f32(0xc000), -2.0);
        assert_eq!(f16_to_f32(0x3555), 0.333_251_95);
        assert_eq!(f16_to_f32(0x0001), 5.960_464_5e-8);
        assert_eq!(f16_to_f32(0x8000), -0.0);
        assert!(f16_to_f32(0x7c00).is_infinite());
        assert!(f16_to_f32(0x7e00).is_nan());
    }
}
