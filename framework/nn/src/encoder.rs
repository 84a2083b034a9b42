//! The keypoint transformer encoder (SKIL, "Policy Module" and Table "Main Parameters of the
//! Transformer Encoder").

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Dropout, DropoutConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::{relu, softmax};
use burn::tensor::{Bool, Device, Tensor, TensorData};

use crate::NnError;
use crate::dropout::{DropoutStream, dropout};
use crate::error::check_shape;

/// Score added to attention logits of dropped keys (finite, so a sample whose every token is
/// dropped gets uniform attention instead of NaN).
const MASKED_SCORE: f32 = -1.0e9;

/// Configuration of a [`KeypointEncoder`]; the defaults are the paper's (1 layer, hidden 128,
/// 8 heads, FF 512, dropout 0.1).
#[derive(Config, Debug)]
pub struct KeypointEncoderConfig {
    /// Size of one keypoint descriptor χ_i = [s_i (N similarities), p_i (3D point)]: N + 3.
    pub d_input: usize,
    /// Token width d.
    #[config(default = 128)]
    pub d_model: usize,
    /// Attention heads (must divide `d_model`).
    #[config(default = 8)]
    pub n_heads: usize,
    /// Feed-forward width.
    #[config(default = 512)]
    pub d_ff: usize,
    /// Encoder layers.
    #[config(default = 1)]
    pub n_layers: usize,
    /// Dropout after the positional encoding, on the attention weights, inside the
    /// feed-forward block and on both residual branches (PyTorch's `TransformerEncoderLayer`).
    /// Active only on an autodiff device in training mode.
    #[config(default = 0.1)]
    pub dropout: f64,
    /// LayerNorm epsilon.
    #[config(default = 1e-5)]
    pub layer_norm_eps: f64,
}

/// Configuration of one post-LN [`EncoderLayer`].
#[derive(Config, Debug)]
pub struct EncoderLayerConfig {
    /// Token width.
    pub d_model: usize,
    /// Attention heads.
    pub n_heads: usize,
    /// Feed-forward width.
    pub d_ff: usize,
    /// Dropout probability.
    #[config(default = 0.1)]
    pub dropout: f64,
    /// LayerNorm epsilon.
    #[config(default = 1e-5)]
    pub layer_norm_eps: f64,
}

/// Multi-head self-attention with separate query, key, value and output projections
/// (PyTorch's `nn.MultiheadAttention` split into four Linears).
#[derive(Module, Debug)]
pub struct SelfAttention {
    /// Query projection d → d.
    pub query: Linear,
    /// Key projection d → d.
    pub key: Linear,
    /// Value projection d → d.
    pub value: Linear,
    /// Output projection d → d.
    pub output: Linear,
    /// Dropout on the attention weights.
    pub dropout: Dropout,
    /// Number of heads.
    pub n_heads: usize,
}

impl SelfAttention {
    /// `[B, N, d]` → `[B, N, d]`: softmax(QKᵀ/√d_head + bias)·V per head, heads concatenated,
    /// then the output projection. `key_bias` `[B, 1, 1, N]` is added to the logits (0 for kept
    /// keys, a large negative number for dropped ones); the attention dropout's mask comes from
    /// `stream` (none: no dropout).
    pub fn forward(
        &self,
        x: Tensor<3>,
        key_bias: Option<Tensor<4>>,
        stream: Option<&mut DropoutStream>,
    ) -> Tensor<3> {
        let [b, n, d] = x.dims();
        let h = self.n_heads;
        let dh = d / h;
        let split = |y: Tensor<3>| y.reshape([b, n, h, dh]).swap_dims(1, 2);
        let q = split(self.query.forward(x.clone()));
        let k = split(self.key.forward(x.clone()));
        let v = split(self.value.forward(x));
        let mut scores = q
            .matmul(k.swap_dims(2, 3))
            .mul_scalar(1.0 / (dh as f64).sqrt());
        if let Some(bias) = key_bias {
            scores = scores + bias;
        }
        let weights = dropout(&self.dropout, softmax(scores, 3), stream);
        let out = weights.matmul(v).swap_dims(1, 2).reshape([b, n, d]);
        self.output.forward(out)
    }
}

/// One post-LN transformer encoder layer with ReLU:
/// `x = LN₁(x + drop(attn(x)))`, `x = LN₂(x + drop(W₂ drop(relu(W₁ x))))`.
#[derive(Module, Debug)]
pub struct EncoderLayer {
    /// Self-attention.
    pub self_attn: SelfAttention,
    /// LayerNorm after the attention residual.
    pub norm_1: LayerNorm,
    /// Feed-forward d → d_ff.
    pub linear_1: Linear,
    /// Feed-forward d_ff → d.
    pub linear_2: Linear,
    /// LayerNorm after the feed-forward residual.
    pub norm_2: LayerNorm,
    /// Dropout on the residual branches and inside the feed-forward block.
    pub dropout: Dropout,
}

impl EncoderLayerConfig {
    /// A randomly initialised layer (burn's default initialisers).
    pub fn init(&self, device: &Device) -> Result<EncoderLayer, NnError> {
        if self.n_heads == 0 || !self.d_model.is_multiple_of(self.n_heads) {
            return Err(NnError::Config(format!(
                "d_model {} must be a positive multiple of n_heads {}",
                self.d_model, self.n_heads
            )));
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return Err(NnError::Config(format!(
                "dropout {} must be in [0, 1)",
                self.dropout
            )));
        }
        let d = self.d_model;
        let lin = |i, o| LinearConfig::new(i, o).init(device);
        let dropout = DropoutConfig::new(self.dropout).init();
        let norm = || {
            LayerNormConfig::new(d)
                .with_epsilon(self.layer_norm_eps)
                .init(device)
        };
        Ok(EncoderLayer {
            self_attn: SelfAttention {
                query: lin(d, d),
                key: lin(d, d),
                value: lin(d, d),
                output: lin(d, d),
                dropout: dropout.clone(),
                n_heads: self.n_heads,
            },
            norm_1: norm(),
            linear_1: lin(d, self.d_ff),
            linear_2: lin(self.d_ff, d),
            norm_2: norm(),
            dropout,
        })
    }
}

impl EncoderLayer {
    /// `[B, N, d]` → `[B, N, d]`; `key_bias` and `stream` as in [`SelfAttention::forward`].
    pub fn forward(
        &self,
        x: Tensor<3>,
        key_bias: Option<Tensor<4>>,
        mut stream: Option<&mut DropoutStream>,
    ) -> Tensor<3> {
        let att = self
            .self_attn
            .forward(x.clone(), key_bias, stream.as_deref_mut());
        let x = self
            .norm_1
            .forward(x + dropout(&self.dropout, att, stream.as_deref_mut()));
        let ff = self.linear_2.forward(dropout(
            &self.dropout,
            relu(self.linear_1.forward(x.clone())),
            stream.as_deref_mut(),
        ));
        self.norm_2.forward(x + dropout(&self.dropout, ff, stream))
    }
}

/// The keypoint encoder: `[B, N, N+3]` descriptors → `[B, d]` fused embedding W_t.
///
/// Linear embedding to d, plus the sinusoidal positional encoding of the keypoint index
/// ([`sinusoidal_positions`], added without scaling), dropout, the post-LN [`EncoderLayer`]s,
/// then the mean of the output tokens. [`forward_masked`](Self::forward_masked) takes a
/// keep-mask: dropped tokens are excluded as attention keys and from the mean (SKIL's 20 %
/// keypoint-token dropout and its test-time ensemble).
#[derive(Module, Debug)]
pub struct KeypointEncoder {
    /// Descriptor embedding N+3 → d.
    pub embed: Linear,
    /// Encoder layers.
    pub layers: Vec<EncoderLayer>,
    /// Dropout after the positional encoding.
    pub dropout: Dropout,
}

impl KeypointEncoderConfig {
    /// A randomly initialised encoder (burn's default initialisers).
    pub fn init(&self, device: &Device) -> Result<KeypointEncoder, NnError> {
        if self.d_input == 0 || self.d_model == 0 {
            return Err(NnError::Config(format!(
                "d_input {} and d_model {} must be positive",
                self.d_input, self.d_model
            )));
        }
        let layer = EncoderLayerConfig::new(self.d_model, self.n_heads, self.d_ff)
            .with_dropout(self.dropout)
            .with_layer_norm_eps(self.layer_norm_eps);
        let layers = (0..self.n_layers)
            .map(|_| layer.init(device))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(KeypointEncoder {
            embed: LinearConfig::new(self.d_input, self.d_model).init(device),
            layers,
            dropout: DropoutConfig::new(self.dropout).init(),
        })
    }
}

impl KeypointEncoder {
    /// Descriptor size N+3 the encoder takes.
    pub fn d_input(&self) -> usize {
        self.embed.weight.lazy_shape().dims::<2>()[0]
    }

    /// Output width d.
    pub fn d_model(&self) -> usize {
        self.embed.weight.lazy_shape().dims::<2>()[1]
    }

    /// `[B, N, N+3]` → `[B, d]`, every token kept. Dropout (while training on an autodiff
    /// device) draws its masks from `stream`; `None` (inference, validation) means no dropout.
    pub fn forward(
        &self,
        keypoints: Tensor<3>,
        stream: Option<&mut DropoutStream>,
    ) -> Result<Tensor<2>, NnError> {
        self.encode(keypoints, None, stream)
    }

    /// `[B, N, N+3]` → `[B, d]` with `keep` `[B, N]` (true = kept): dropped tokens are not
    /// attended to and not averaged. A sample with no kept token gets the mean of nothing, 0.
    /// `stream` as in [`forward`](Self::forward).
    pub fn forward_masked(
        &self,
        keypoints: Tensor<3>,
        keep: Tensor<2, Bool>,
        stream: Option<&mut DropoutStream>,
    ) -> Result<Tensor<2>, NnError> {
        self.encode(keypoints, Some(keep), stream)
    }

    fn encode(
        &self,
        x: Tensor<3>,
        keep: Option<Tensor<2, Bool>>,
        mut stream: Option<&mut DropoutStream>,
    ) -> Result<Tensor<2>, NnError> {
        let [b, n, _] = x.dims();
        check_shape(
            "keypoint descriptors",
            &x.dims(),
            &[("B", None), ("N", None), ("N+3", Some(self.d_input()))],
        )?;
        if b == 0 || n == 0 {
            return Err(NnError::Shape {
                what: "keypoint descriptors".into(),
                expected: "[B ≥ 1, N ≥ 1, N+3]".into(),
                actual: x.dims().to_vec(),
            });
        }
        let d = self.d_model();
        let device = x.device();
        let keep = match keep {
            Some(k) => {
                check_shape("keep mask", &k.dims(), &[("B", Some(b)), ("N", Some(n))])?;
                Some(k.float())
            }
            None => None,
        };
        let pe =
            Tensor::<2>::from_data(TensorData::new(sinusoidal_positions(n, d), [n, d]), &device);
        let mut y = dropout(
            &self.dropout,
            self.embed.forward(x) + pe.unsqueeze::<3>(),
            stream.as_deref_mut(),
        );
        let key_bias = keep.clone().map(|k| {
            (k.neg().add_scalar(1.0))
                .mul_scalar(MASKED_SCORE)
                .reshape([b, 1, 1, n])
        });
        for layer in &self.layers {
            y = layer.forward(y, key_bias.clone(), stream.as_deref_mut());
        }
        Ok(match keep {
            None => y.mean_dim(1).reshape([b, d]),
            Some(k) => {
                let count = k.clone().sum_dim(1).clamp_min(1.0); // [B, 1]
                let sum = (y * k.reshape([b, n, 1])).sum_dim(1).reshape([b, d]);
                sum / count
            }
        })
    }
}

/// A keep-mask from a float mask: values > 0.5 are kept.
pub fn keep_mask_from_float(mask: Tensor<2>) -> Tensor<2, Bool> {
    mask.greater_elem(0.5)
}

/// The sinusoidal positional encoding `[n, d]` row-major:
/// `pe[pos, 2i] = sin(pos / 10000^(2i/d))`, `pe[pos, 2i+1] = cos(pos / 10000^(2i/d))`.
pub fn sinusoidal_positions(n: usize, d: usize) -> Vec<f32> {
    let mut pe = Vec::with_capacity(n * d);
    for pos in 0..n {
        for j in 0..d {
            let i2 = (j - j % 2) as f64;
            let angle = pos as f64 / 10000f64.powf(i2 / d as f64);
            pe.push(if j % 2 == 0 { angle.sin() } else { angle.cos() } as f32);
        }
    }
    pe
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_and_errors() {
        let device = Device::flex();
        let enc = KeypointEncoderConfig::new(8)
            .with_d_model(16)
            .with_n_heads(4)
            .with_d_ff(32)
            .init(&device)
            .expect("init");
        let x = Tensor::<3>::zeros([2, 5, 8], &device);
        assert_eq!(
            enc.forward(x.clone(), None).expect("forward").dims(),
            [2, 16]
        );
        let bad = Tensor::<3>::zeros([2, 5, 7], &device);
        let err = enc.forward(bad, None).expect_err("wrong width");
        assert!(err.to_string().contains("[B, N, 8]"), "{err}");
        let keep = Tensor::<2, Bool>::from_data(TensorData::new(vec![true; 8], [2, 4]), &device);
        let err = enc
            .forward_masked(x.clone(), keep, None)
            .expect_err("mask shape");
        assert!(err.to_string().contains("[2, 5]"), "{err}");
        // Nothing kept: finite zeros.
        let none = Tensor::<2, Bool>::from_data(TensorData::new(vec![false; 10], [2, 5]), &device);
        let out = enc.forward_masked(x, none, None).expect("forward");
        let v = out.try_into_vec_as::<f32>().expect("read");
        assert!(v.iter().all(|x| *x == 0.0));
        assert!(
            KeypointEncoderConfig::new(8)
                .with_d_model(10)
                .with_n_heads(4)
                .init(&device)
                .is_err()
        );
    }
}
