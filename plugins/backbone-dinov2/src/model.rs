//! The DINOv2 vision transformer as burn modules.
//!
//! The module tree mirrors Hugging Face's `Dinov2Model`, so every parameter's path is its
//! safetensors name: `embeddings.patch_embeddings.projection.weight`,
//! `encoder.layer.3.attention.attention.query.weight`, `encoder.layer.3.layer_scale1.lambda1`,
//! `layernorm.bias`, ... (burn's [`Linear`] stores `[in, out]` and its [`LayerNorm`] names its
//! parameters `gamma` and `beta`; the loader's name mapper and skil-nn's parameter loader take
//! care of both).

use burn::module::{Module, Param};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Initializer, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::silu;
use burn::tensor::{Device, Tensor, TensorData};

use crate::config::{DinoV2Config, FfnKind, PosInterpolation};
use crate::resample::{self, Method};

/// The 14×14 patch projection (`embeddings.patch_embeddings.projection`).
#[derive(Module, Debug)]
pub struct PatchEmbeddings {
    /// Conv2d with kernel = stride = patch size.
    pub projection: Conv2d,
}

impl PatchEmbeddings {
    /// `[B, C, H, W]` → `[B, (H/p)·(W/p), D]`, patches in row-major order.
    pub fn forward(&self, pixels: Tensor<4>) -> Tensor<3> {
        let x = self.projection.forward(pixels);
        let [b, d, gh, gw] = x.dims();
        x.reshape([b, d, gh * gw]).swap_dims(1, 2)
    }
}

/// Class token, optional register tokens, patch embeddings and the interpolated position table.
#[derive(Module, Debug)]
pub struct Embeddings {
    /// `[1, 1, D]`.
    pub cls_token: Param<Tensor<3>>,
    /// `[1, R, D]`, for the `-reg` models.
    pub register_tokens: Option<Param<Tensor<3>>>,
    /// `[1, 1 + G², D]`: the class token's entry, then the G×G patch table row-major.
    pub position_embeddings: Param<Tensor<3>>,
    /// Patch projection.
    pub patch_embeddings: PatchEmbeddings,
    /// Side G of the position table.
    pub pos_grid: usize,
    /// Patch side.
    pub patch_size: usize,
    /// Position-table interpolation.
    #[module(skip)]
    pub pos_interpolation: PosInterpolation,
}

impl Embeddings {
    /// The position table resized to a `gh × gw` patch grid: `[1, 1 + gh·gw, D]`.
    pub fn interpolated_positions(&self, gh: usize, gw: usize) -> Tensor<3> {
        let table = self.position_embeddings.val();
        let [_, n, d] = table.dims();
        let g = self.pos_grid;
        if gh == g && gw == g {
            return table;
        }
        let device = table.device();
        let cls = table.clone().narrow(1, 0, 1);
        let patches = table.narrow(1, 1, n - 1).reshape([g, g * d]);
        let method = match self.pos_interpolation {
            PosInterpolation::Bicubic => Method::Cubic { a: -0.75 },
            PosInterpolation::BicubicAntialias => Method::CubicAntialias,
        };
        let wy = Tensor::<2>::from_data(
            TensorData::new(resample::matrix(g, gh, method), [gh, g]),
            &device,
        );
        let wx = Tensor::<2>::from_data(
            TensorData::new(resample::matrix(g, gw, method), [gw, g]),
            &device,
        );
        // Rows: [gh, G] · [G, G·D] → [gh, G, D]; columns: [gh, D, G] · [G, gw] → [gh, D, gw].
        let rows = wy.matmul(patches).reshape([gh, g, d]).swap_dims(1, 2);
        let both = rows
            .reshape([gh * d, g])
            .matmul(wx.transpose())
            .reshape([gh, d, gw]);
        let grid = both.swap_dims(1, 2).reshape([1, gh * gw, d]);
        Tensor::cat(vec![cls, grid], 1)
    }

    /// `[B, C, H, W]` → `[B, 1 + R + N, D]`: class token, registers, then patches.
    pub fn forward(&self, pixels: Tensor<4>) -> Tensor<3> {
        let [b, _, h, w] = pixels.dims();
        let (gh, gw) = (h / self.patch_size, w / self.patch_size);
        let patches = self.patch_embeddings.forward(pixels);
        let [_, _, d] = patches.dims();
        let cls = self.cls_token.val().expand([b, 1, d]);
        let x = Tensor::cat(vec![cls, patches], 1) + self.interpolated_positions(gh, gw);
        match &self.register_tokens {
            None => x,
            Some(reg) => {
                let reg = reg.val();
                let [_, r, _] = reg.dims();
                let n = x.dims()[1];
                Tensor::cat(
                    vec![
                        x.clone().narrow(1, 0, 1),
                        reg.expand([b, r, d]),
                        x.narrow(1, 1, n - 1),
                    ],
                    1,
                )
            }
        }
    }
}

/// Query, key and value projections (`attention.attention`).
#[derive(Module, Debug)]
pub struct SelfAttention {
    /// Query projection.
    pub query: Linear,
    /// Key projection.
    pub key: Linear,
    /// Value projection.
    pub value: Linear,
    /// Number of heads.
    pub num_heads: usize,
}

impl SelfAttention {
    /// `[B, T, D]` → `[B, T, D]`: softmax(QKᵀ/√d_head)·V per head, heads concatenated.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let [b, t, d] = x.dims();
        let h = self.num_heads;
        let split = |y: Tensor<3>| y.reshape([b, t, h, d / h]).swap_dims(1, 2);
        let q = split(self.query.forward(x.clone()));
        let k = split(self.key.forward(x.clone()));
        let v = split(self.value.forward(x));
        let out = crate::ops::attention(q, k, v);
        out.swap_dims(1, 2).reshape([b, t, d])
    }
}

/// The attention output projection (`attention.output`).
#[derive(Module, Debug)]
pub struct SelfOutput {
    /// Output projection.
    pub dense: Linear,
}

/// Multi-head self-attention with its output projection (`attention`).
#[derive(Module, Debug)]
pub struct Attention {
    /// Q, K, V and the attention itself.
    pub attention: SelfAttention,
    /// Output projection.
    pub output: SelfOutput,
}

impl Attention {
    /// `[B, T, D]` → `[B, T, D]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        self.output.dense.forward(self.attention.forward(x))
    }
}

/// Per-channel scaling of a residual branch (`layer_scale1`, `layer_scale2`).
#[derive(Module, Debug)]
pub struct LayerScale {
    /// `[D]`.
    pub lambda1: Param<Tensor<1>>,
}

impl LayerScale {
    /// `x · λ` along the last axis.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        x * self.lambda1.val().unsqueeze::<3>()
    }
}

/// GELU MLP (`mlp.fc1`, `mlp.fc2`).
#[derive(Module, Debug)]
pub struct Mlp {
    /// D → hidden.
    pub fc1: Linear,
    /// hidden → D.
    pub fc2: Linear,
}

impl Mlp {
    /// `fc2(GELU(fc1(x)))` with the exact (erf) GELU.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        self.fc2.forward(crate::ops::gelu(self.fc1.forward(x)))
    }
}

/// SwiGLU feed-forward (`mlp.weights_in`, `mlp.weights_out`), ViT-g.
#[derive(Module, Debug)]
pub struct SwiGlu {
    /// D → 2·hidden.
    pub weights_in: Linear,
    /// hidden → D.
    pub weights_out: Linear,
}

impl SwiGlu {
    /// `weights_out(SiLU(x1) · x2)`, `[x1, x2]` the two halves of `weights_in(x)`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let y = self.weights_in.forward(x);
        let half = y.dims()[2] / 2;
        let x1 = y.clone().narrow(2, 0, half);
        let x2 = y.narrow(2, half, half);
        self.weights_out.forward(silu(x1) * x2)
    }
}

/// The feed-forward block of a layer (`mlp`).
#[derive(Module, Debug)]
pub enum Ffn {
    /// GELU MLP.
    Mlp(Mlp),
    /// SwiGLU.
    SwiGlu(SwiGlu),
}

impl Ffn {
    /// `[B, T, D]` → `[B, T, D]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        match self {
            Ffn::Mlp(m) => m.forward(x),
            Ffn::SwiGlu(m) => m.forward(x),
        }
    }
}

/// One pre-LN transformer block with layer scale (`encoder.layer.N`).
#[derive(Module, Debug)]
pub struct Layer {
    /// LayerNorm before attention.
    pub norm1: LayerNorm,
    /// Self-attention.
    pub attention: Attention,
    /// Scale of the attention branch.
    pub layer_scale1: LayerScale,
    /// LayerNorm before the feed-forward block.
    pub norm2: LayerNorm,
    /// Feed-forward block.
    pub mlp: Ffn,
    /// Scale of the feed-forward branch.
    pub layer_scale2: LayerScale,
}

impl Layer {
    /// `x + ls1(attn(norm1(x)))`, then `+ ls2(mlp(norm2(·)))`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let x = x.clone()
            + self
                .layer_scale1
                .forward(self.attention.forward(self.norm1.forward(x)));
        x.clone()
            + self
                .layer_scale2
                .forward(self.mlp.forward(self.norm2.forward(x)))
    }
}

/// The layer stack (`encoder.layer`).
#[derive(Module, Debug)]
pub struct Encoder {
    /// Layers in order.
    pub layer: Vec<Layer>,
}

/// A DINOv2 backbone: embeddings, encoder, final LayerNorm (Hugging Face `Dinov2Model` without
/// its pooler).
#[derive(Module, Debug)]
pub struct DinoV2 {
    /// Token embeddings.
    pub embeddings: Embeddings,
    /// Transformer layers.
    pub encoder: Encoder,
    /// Final LayerNorm.
    pub layernorm: LayerNorm,
    /// Register tokens R between the class token and the patches.
    pub num_register_tokens: usize,
    /// Patch side.
    pub patch_size: usize,
}

impl DinoV2 {
    /// All tokens after the final LayerNorm, `[B, 1 + R + N, D]` (Hugging Face's
    /// `last_hidden_state`). `H` and `W` of `pixels` must be multiples of the patch size.
    pub fn forward(&self, pixels: Tensor<4>) -> Tensor<3> {
        let mut x = self.embeddings.forward(pixels);
        for layer in &self.encoder.layer {
            x = layer.forward(x);
        }
        self.layernorm.forward(x)
    }

    /// The patch tokens after the final LayerNorm, `[B, N, D]` in row-major grid order.
    pub fn patch_tokens(&self, pixels: Tensor<4>) -> Tensor<3> {
        let x = self.forward(pixels);
        let skip = 1 + self.num_register_tokens;
        let n = x.dims()[1];
        x.narrow(1, skip, n - skip)
    }
}

/// The initialiser of weights, biases and embeddings: N(0, 0.02), Hugging Face's
/// `initializer_range`.
const NORMAL: Initializer = Initializer::Normal {
    mean: 0.0,
    std: 0.02,
};

impl DinoV2Config {
    /// A randomly initialised model of this shape, built with burn's own module initialisers:
    /// weights, biases and embeddings N(0, 0.02) from the device's generator, LayerNorm 1 and 0,
    /// layer scales 1 (Hugging Face's `layerscale_value`). Load real weights with
    /// [`crate::load::load_safetensors`], which starts from this model.
    pub fn init(&self, device: &Device) -> DinoV2 {
        let d = self.hidden_size;
        let (p, g) = (self.patch_size, self.pos_grid);
        let linear = |d_in: usize, d_out: usize| {
            LinearConfig::new(d_in, d_out)
                .with_initializer(NORMAL)
                .init(device)
        };
        let norm = || {
            LayerNormConfig::new(d)
                .with_epsilon(self.layer_norm_eps)
                .init(device)
        };
        let scale = || LayerScale {
            lambda1: Initializer::Ones.init([d], device),
        };
        let layer = |_| Layer {
            norm1: norm(),
            attention: Attention {
                attention: SelfAttention {
                    query: linear(d, d),
                    key: linear(d, d),
                    value: linear(d, d),
                    num_heads: self.num_heads,
                },
                output: SelfOutput {
                    dense: linear(d, d),
                },
            },
            layer_scale1: scale(),
            norm2: norm(),
            mlp: match self.ffn {
                FfnKind::Mlp => Ffn::Mlp(Mlp {
                    fc1: linear(d, self.ffn_hidden),
                    fc2: linear(self.ffn_hidden, d),
                }),
                FfnKind::SwiGlu => Ffn::SwiGlu(SwiGlu {
                    weights_in: linear(d, 2 * self.ffn_hidden),
                    weights_out: linear(self.ffn_hidden, d),
                }),
            },
            layer_scale2: scale(),
        };
        let projection = Conv2dConfig::new([self.num_channels, d], [p, p])
            .with_stride([p, p])
            .with_initializer(NORMAL)
            .init(device);
        DinoV2 {
            embeddings: Embeddings {
                cls_token: NORMAL.init([1, 1, d], device),
                register_tokens: (self.num_register_tokens > 0)
                    .then(|| NORMAL.init([1, self.num_register_tokens, d], device)),
                position_embeddings: NORMAL.init([1, 1 + g * g, d], device),
                patch_embeddings: PatchEmbeddings { projection },
                pos_grid: g,
                patch_size: p,
                pos_interpolation: self.pos_interpolation,
            },
            encoder: Encoder {
                layer: (0..self.num_layers).map(layer).collect(),
            },
            layernorm: norm(),
            num_register_tokens: self.num_register_tokens,
            patch_size: p,
        }
    }
}
