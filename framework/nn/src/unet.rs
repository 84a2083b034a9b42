//! Diffusion Policy's `ConditionalUnet1D` (real-stanford/diffusion_policy,
//! `model/diffusion/conditional_unet1d.py`), without the unused local-condition branch.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv1d, Conv1dConfig, ConvTranspose1d, ConvTranspose1dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, Linear, LinearConfig, PaddingConfig1d};
use burn::tensor::{Device, Tensor, TensorData};

use crate::NnError;
use crate::conv::conv1d_gemm;
use crate::error::check_shape;

/// Configuration of a [`ConditionalUnet1D`]. Defaults are Diffusion Policy's low-dim
/// configuration (down_dims [256, 512, 1024], kernel 5, step embedding 256, 8 groups, FiLM
/// with scale); [`ConditionalUnet1DConfig::cpu`] is the CPU-sized preset.
#[derive(Config, Debug)]
pub struct ConditionalUnet1DConfig {
    /// Action dimension A (channels of the sample).
    pub input_dim: usize,
    /// Size of the global condition (0: none).
    #[config(default = 0)]
    pub global_cond_dim: usize,
    /// Width d of the diffusion-step embedding (even, ≥ 4).
    #[config(default = 256)]
    pub diffusion_step_embed_dim: usize,
    /// Channels per level; the horizon must be a multiple of 2^(len − 1).
    #[config(default = "vec![256, 512, 1024]")]
    pub down_dims: Vec<usize>,
    /// Kernel of the Conv1dBlocks (odd).
    #[config(default = 5)]
    pub kernel_size: usize,
    /// GroupNorm groups in the residual blocks (must divide every entry of `down_dims`).
    #[config(default = 8)]
    pub n_groups: usize,
    /// FiLM predicts a per-channel scale and bias (true) or only a bias (false).
    #[config(default = true)]
    pub cond_predict_scale: bool,
}

impl ConditionalUnet1DConfig {
    /// The CPU-sized preset: down_dims [64, 128], kernel 5, step embedding 64, 8 groups, FiLM
    /// with scale.
    pub fn cpu(input_dim: usize, global_cond_dim: usize) -> Self {
        Self::new(input_dim)
            .with_global_cond_dim(global_cond_dim)
            .with_diffusion_step_embed_dim(64)
            .with_down_dims(vec![64, 128])
    }

    /// Checks the configuration; the message names the offending field.
    pub fn validate(&self) -> Result<(), NnError> {
        let fail = |m: String| Err(NnError::Config(m));
        if self.input_dim == 0 {
            return fail("input_dim must be positive".into());
        }
        if self.down_dims.is_empty() || self.down_dims.contains(&0) {
            return fail(format!(
                "down_dims {:?} must be non-empty and positive",
                self.down_dims
            ));
        }
        if self.n_groups == 0 || self.down_dims.iter().any(|d| d % self.n_groups != 0) {
            return fail(format!(
                "n_groups {} must divide every entry of down_dims {:?}",
                self.n_groups, self.down_dims
            ));
        }
        if !self.down_dims[0].is_multiple_of(FINAL_GROUPS) {
            return fail(format!(
                "down_dims[0] = {} must be a multiple of {FINAL_GROUPS} (the final Conv1dBlock's GroupNorm, as in Diffusion Policy)",
                self.down_dims[0]
            ));
        }
        if self.kernel_size.is_multiple_of(2) {
            return fail(format!("kernel_size {} must be odd", self.kernel_size));
        }
        let d = self.diffusion_step_embed_dim;
        if d < 4 || !d.is_multiple_of(2) {
            return fail(format!(
                "diffusion_step_embed_dim {d} must be even and at least 4"
            ));
        }
        Ok(())
    }

    /// A randomly initialised U-Net (PyTorch-equivalent default initialisers).
    pub fn init(&self, device: &Device) -> Result<ConditionalUnet1D, NnError> {
        self.validate()?;
        let dsed = self.diffusion_step_embed_dim;
        let cond_dim = dsed + self.global_cond_dim;
        let (k, g, scale) = (self.kernel_size, self.n_groups, self.cond_predict_scale);
        let res = |i, o| residual_block(i, o, cond_dim, k, g, scale, device);
        let mut all = vec![self.input_dim];
        all.extend_from_slice(&self.down_dims);
        let levels = self.down_dims.len();
        let down_modules = (0..levels)
            .map(|i| DownLevel {
                res_1: res(all[i], all[i + 1]),
                res_2: res(all[i + 1], all[i + 1]),
                downsample: (i + 1 < levels).then(|| {
                    Conv1dConfig::new(all[i + 1], all[i + 1], 3)
                        .with_stride(2)
                        .with_padding(PaddingConfig1d::Explicit(1, 1))
                        .init(device)
                }),
            })
            .collect();
        let mid = all[levels];
        let mid_modules = vec![res(mid, mid), res(mid, mid)];
        // reversed(in_out[1:]): pairs (dims[j], dims[j+1]) for j = L-1 down to 1.
        let up_modules = (1..levels)
            .rev()
            .map(|j| UpLevel {
                res_1: res(2 * all[j + 1], all[j]),
                res_2: res(all[j], all[j]),
                upsample: ConvTranspose1dConfig::new([all[j], all[j]], 4)
                    .with_stride(2)
                    .with_padding(1)
                    .init(device),
            })
            .collect();
        let start = self.down_dims[0];
        Ok(ConditionalUnet1D {
            diffusion_step_encoder: DiffusionStepEncoder {
                linear_1: LinearConfig::new(dsed, 4 * dsed).init(device),
                linear_2: LinearConfig::new(4 * dsed, dsed).init(device),
            },
            down_modules,
            mid_modules,
            up_modules,
            final_block: conv_block(start, start, k, FINAL_GROUPS, device),
            final_conv: Conv1dConfig::new(start, self.input_dim, 1).init(device),
        })
    }
}

/// Mish, `x · tanh(softplus(x))`, in the closed form `x · n / (n + 2)` with `n = eˣ(eˣ + 2)`
/// (since `tanh(ln(1 + eˣ)) = ((1 + eˣ)² − 1) / ((1 + eˣ)² + 1)`): one `exp` instead of burn's
/// `exp`, `log1p` and `tanh`, ~10× faster on `flex` (where those run as scalar libm calls), and
/// differentiable with burn's ops. The exponent is capped at 20, where the ratio is 1 in f32.
pub fn mish<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    let e = x.clone().clamp_max(20.0).exp();
    let n = e.clone() * (e + 2.0);
    x * n.clone() / (n + 2.0)
}

/// Groups of the final Conv1dBlock (Diffusion Policy's default, not its `n_groups`).
const FINAL_GROUPS: usize = 8;

fn conv_block(c_in: usize, c_out: usize, k: usize, groups: usize, device: &Device) -> Conv1dBlock {
    Conv1dBlock {
        conv: Conv1dConfig::new(c_in, c_out, k)
            .with_padding(PaddingConfig1d::Explicit(k / 2, k / 2))
            .init(device),
        norm: GroupNormConfig::new(groups, c_out).init(device),
    }
}

fn residual_block(
    c_in: usize,
    c_out: usize,
    cond_dim: usize,
    k: usize,
    groups: usize,
    predict_scale: bool,
    device: &Device,
) -> ConditionalResidualBlock1D {
    let cond_channels = if predict_scale { 2 * c_out } else { c_out };
    ConditionalResidualBlock1D {
        block_1: conv_block(c_in, c_out, k, groups, device),
        block_2: conv_block(c_out, c_out, k, groups, device),
        cond_encoder: LinearConfig::new(cond_dim, cond_channels).init(device),
        residual_conv: (c_in != c_out).then(|| Conv1dConfig::new(c_in, c_out, 1).init(device)),
        out_channels: c_out,
        predict_scale,
    }
}

/// Conv1d(k, padding k/2) → GroupNorm → Mish.
#[derive(Module, Debug)]
pub struct Conv1dBlock {
    /// The convolution.
    pub conv: Conv1d,
    /// The group norm.
    pub norm: GroupNorm,
}

impl Conv1dBlock {
    /// `[B, C_in, T]` → `[B, C_out, T]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        mish(self.norm.forward(conv1d_gemm(&self.conv, x)))
    }
}

/// Residual block with FiLM conditioning (DP's `ConditionalResidualBlock1D`).
#[derive(Module, Debug)]
pub struct ConditionalResidualBlock1D {
    /// First Conv1dBlock, C_in → C_out.
    pub block_1: Conv1dBlock,
    /// Second Conv1dBlock, C_out → C_out.
    pub block_2: Conv1dBlock,
    /// FiLM: cond → 2·C_out (scale, then bias) or C_out (bias), applied after a Mish.
    pub cond_encoder: Linear,
    /// 1×1 conv of the input when C_in ≠ C_out.
    pub residual_conv: Option<Conv1d>,
    /// C_out.
    pub out_channels: usize,
    /// Whether FiLM predicts a scale as well as a bias.
    pub predict_scale: bool,
}

impl ConditionalResidualBlock1D {
    /// `x` `[B, C_in, T]`, `cond` `[B, cond_dim]` → `[B, C_out, T]`.
    pub fn forward(&self, x: Tensor<3>, cond: Tensor<2>) -> Tensor<3> {
        self.forward_activated(x, mish(cond))
    }

    /// As [`forward`](Self::forward) with `mish(cond)` already computed (the U-Net computes it
    /// once for all blocks).
    fn forward_activated(&self, x: Tensor<3>, cond_mish: Tensor<2>) -> Tensor<3> {
        let out = self.block_1.forward(x.clone());
        let embed = self.cond_encoder.forward(cond_mish);
        let [b, _] = embed.dims();
        let c = self.out_channels;
        let out = if self.predict_scale {
            let scale = embed.clone().narrow(1, 0, c).reshape([b, c, 1]);
            let bias = embed.narrow(1, c, c).reshape([b, c, 1]);
            out * scale + bias
        } else {
            out + embed.reshape([b, c, 1])
        };
        let out = self.block_2.forward(out);
        match &self.residual_conv {
            Some(conv) => out + conv1d_gemm(conv, x),
            None => out + x,
        }
    }
}

/// Sinusoidal embedding of the diffusion step followed by Linear(d, 4d) → Mish → Linear(4d, d).
#[derive(Module, Debug)]
pub struct DiffusionStepEncoder {
    /// d → 4d.
    pub linear_1: Linear,
    /// 4d → d.
    pub linear_2: Linear,
}

impl DiffusionStepEncoder {
    /// `[B]` timesteps → `[B, d]`.
    pub fn forward(&self, timesteps: Tensor<1>) -> Tensor<2> {
        let d = self.linear_1.weight.lazy_shape().dims::<2>()[0];
        let emb = timestep_embedding(timesteps, d);
        self.linear_2.forward(mish(self.linear_1.forward(emb)))
    }
}

/// DP's `SinusoidalPosEmb`: `[B]` → `[B, dim]`, `[sin(t·f_i), cos(t·f_i)]` with
/// `f_i = exp(−ln(10000) · i / (dim/2 − 1))`, i < dim/2. `dim` must be even and ≥ 4.
pub fn timestep_embedding(timesteps: Tensor<1>, dim: usize) -> Tensor<2> {
    let half = dim / 2;
    let step = (10000f64).ln() / (half as f64 - 1.0);
    let freqs: Vec<f32> = (0..half).map(|i| (-step * i as f64).exp() as f32).collect();
    let [b] = timesteps.dims();
    let freqs = Tensor::<2>::from_data(TensorData::new(freqs, [1, half]), &timesteps.device());
    let arg = timesteps.reshape([b, 1]) * freqs;
    Tensor::cat(vec![arg.clone().sin(), arg.cos()], 1)
}

/// One level of the down path.
#[derive(Module, Debug)]
pub struct DownLevel {
    /// C_prev → C.
    pub res_1: ConditionalResidualBlock1D,
    /// C → C.
    pub res_2: ConditionalResidualBlock1D,
    /// Conv1d(k3, s2, p1), absent on the last level.
    pub downsample: Option<Conv1d>,
}

/// One level of the up path.
#[derive(Module, Debug)]
pub struct UpLevel {
    /// 2·C_deeper → C (after concatenating the skip).
    pub res_1: ConditionalResidualBlock1D,
    /// C → C.
    pub res_2: ConditionalResidualBlock1D,
    /// ConvTranspose1d(k4, s2, p1).
    pub upsample: ConvTranspose1d,
}

/// Diffusion Policy's 1D temporal U-Net with FiLM conditioning (DP's `ConditionalUnet1D`).
///
/// Structure, with `L = down_dims.len()` levels and `dims = [A] + down_dims`:
///
/// - diffusion-step encoder: sinusoidal embedding (dim d) → Linear(d, 4d) → Mish →
///   Linear(4d, d); its output concatenated with the global condition is the FiLM condition of
///   every residual block;
/// - down path, level i: residual block `dims[i]` → `dims[i+1]`, residual block `dims[i+1]` →
///   `dims[i+1]`, the output kept as a skip, then Conv1d(k3, s2, p1), except on the last level;
/// - mid: 2 residual blocks at `dims[L]`;
/// - up path, L − 1 levels, from the deepest: concatenate the skip of the same resolution,
///   residual block `2·dims[j+1]` → `dims[j]`, residual block `dims[j]` → `dims[j]`, then
///   ConvTranspose1d(k4, s2, p1) — on *every* up level, as DP does (its `is_last` test there
///   never fires), so the up path restores the full horizon and the first level's skip is unused;
/// - final: Conv1dBlock(`dims[1]`, `dims[1]`) with 8 groups (DP passes no `n_groups` there) and a
///   1×1 Conv1d to A.
///
/// Residual block: Conv1dBlock → FiLM (Mish → Linear(cond, 2C) → `scale · x + bias`, scale the
/// first C outputs) → Conv1dBlock, plus a 1×1 conv of the input when the channel counts differ.
/// Conv1dBlock: Conv1d(k, padding k/2) → GroupNorm → Mish.
///
/// The horizon T must be a multiple of 2^(L−1): each downsampling halves it (rounding up) and
/// each upsampling doubles it, so skips only line up when no halving rounds.
#[derive(Module, Debug)]
pub struct ConditionalUnet1D {
    /// Diffusion-step encoder.
    pub diffusion_step_encoder: DiffusionStepEncoder,
    /// Down path, one entry per level.
    pub down_modules: Vec<DownLevel>,
    /// The two middle residual blocks.
    pub mid_modules: Vec<ConditionalResidualBlock1D>,
    /// Up path, deepest first.
    pub up_modules: Vec<UpLevel>,
    /// Final Conv1dBlock.
    pub final_block: Conv1dBlock,
    /// Final 1×1 conv to the action dimension.
    pub final_conv: Conv1d,
}

impl ConditionalUnet1D {
    /// Action dimension A.
    pub fn input_dim(&self) -> usize {
        self.final_conv.weight.lazy_shape().dims::<3>()[0]
    }

    /// Width of the global condition the blocks expect.
    pub fn global_cond_dim(&self) -> usize {
        let cond = self.mid_modules[0]
            .cond_encoder
            .weight
            .lazy_shape()
            .dims::<2>()[0];
        cond - self.diffusion_step_embed_dim()
    }

    /// Width of the diffusion-step embedding.
    pub fn diffusion_step_embed_dim(&self) -> usize {
        self.diffusion_step_encoder
            .linear_2
            .weight
            .lazy_shape()
            .dims::<2>()[1]
    }

    /// The factor the horizon must be a multiple of: 2^(levels − 1).
    pub fn horizon_multiple(&self) -> usize {
        1 << (self.down_modules.len().saturating_sub(1))
    }

    /// `sample` `[B, T, A]`, `timestep` `[B]` (diffusion step, as floats), `global_cond`
    /// `[B, C]` (required when the configuration has `global_cond_dim` > 0, absent otherwise) →
    /// `[B, T, A]`. T must be a positive multiple of [`horizon_multiple`](Self::horizon_multiple).
    pub fn forward(
        &self,
        sample: Tensor<3>,
        timestep: Tensor<1>,
        global_cond: Option<Tensor<2>>,
    ) -> Result<Tensor<3>, NnError> {
        let [b, t, _] = sample.dims();
        check_shape(
            "sample",
            &sample.dims(),
            &[("B", None), ("T", None), ("A", Some(self.input_dim()))],
        )?;
        let m = self.horizon_multiple();
        if t == 0 || t % m != 0 {
            return Err(NnError::Shape {
                what: format!(
                    "sample (horizon T must be a positive multiple of 2^(levels-1) = {m} for {} U-Net levels)",
                    self.down_modules.len()
                ),
                expected: format!("[B, k·{m}, {}]", self.input_dim()),
                actual: sample.dims().to_vec(),
            });
        }
        check_shape("timestep", &timestep.dims(), &[("B", Some(b))])?;
        let c = self.global_cond_dim();
        let step = self.diffusion_step_encoder.forward(timestep);
        let cond = match (global_cond, c) {
            (None, 0) => step,
            (Some(g), c) if c > 0 => {
                check_shape("global_cond", &g.dims(), &[("B", Some(b)), ("C", Some(c))])?;
                Tensor::cat(vec![step, g], 1)
            }
            (None, c) => {
                return Err(NnError::Shape {
                    what: "global_cond (missing)".into(),
                    expected: format!("[{b}, {c}]"),
                    actual: vec![],
                });
            }
            (Some(g), _) => {
                return Err(NnError::Shape {
                    what: "global_cond (the U-Net was built without one)".into(),
                    expected: "none".into(),
                    actual: g.dims().to_vec(),
                });
            }
        };
        let cond = mish(cond);
        let mut x = sample.swap_dims(1, 2);
        let mut skips = Vec::with_capacity(self.down_modules.len());
        for level in &self.down_modules {
            x = level.res_1.forward_activated(x, cond.clone());
            x = level.res_2.forward_activated(x, cond.clone());
            skips.push(x.clone());
            if let Some(down) = &level.downsample {
                x = conv1d_gemm(down, x);
            }
        }
        for block in &self.mid_modules {
            x = block.forward_activated(x, cond.clone());
        }
        for level in &self.up_modules {
            let skip = skips.pop().ok_or_else(|| {
                NnError::Mismatch("U-Net has more up levels than down levels".into())
            })?;
            x = Tensor::cat(vec![x, skip], 1);
            x = level.res_1.forward_activated(x, cond.clone());
            x = level.res_2.forward_activated(x, cond.clone());
            x = level.upsample.forward(x);
        }
        let x = conv1d_gemm(&self.final_conv, self.final_block.forward(x));
        Ok(x.swap_dims(1, 2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small(levels: Vec<usize>) -> ConditionalUnet1D {
        ConditionalUnet1DConfig::new(3)
            .with_global_cond_dim(5)
            .with_diffusion_step_embed_dim(8)
            .with_down_dims(levels)
            .with_n_groups(4)
            .init(&Device::flex())
            .expect("init")
    }

    #[test]
    fn horizons_and_shape_errors() {
        let device = Device::flex();
        let unet = small(vec![8, 16]);
        let cond = Tensor::<2>::zeros([2, 5], &device);
        let t = Tensor::<1>::zeros([2], &device);
        for h in [2, 4, 16] {
            let x = Tensor::<3>::zeros([2, h, 3], &device);
            let y = unet
                .forward(x, t.clone(), Some(cond.clone()))
                .expect("forward");
            assert_eq!(y.dims(), [2, h, 3]);
        }
        let x = Tensor::<3>::zeros([2, 5, 3], &device);
        let err = unet
            .forward(x, t.clone(), Some(cond.clone()))
            .expect_err("odd horizon");
        assert!(err.to_string().contains("[2, 5, 3]"), "{err}");
        let x = Tensor::<3>::zeros([2, 4, 2], &device);
        let err = unet
            .forward(x, t.clone(), Some(cond.clone()))
            .expect_err("action dim");
        assert!(err.to_string().contains("[B, T, 3]"), "{err}");
        let x = Tensor::<3>::zeros([2, 4, 3], &device);
        assert!(unet.forward(x.clone(), t.clone(), None).is_err());
        let bad = Tensor::<2>::zeros([2, 4], &device);
        let err = unet.forward(x, t, Some(bad)).expect_err("cond");
        assert!(err.to_string().contains("[2, 5]"), "{err}");

        let three = small(vec![8, 8, 16]);
        assert_eq!(three.horizon_multiple(), 4);
        let x = Tensor::<3>::zeros([2, 6, 3], &device);
        let t = Tensor::<1>::zeros([2], &device);
        assert!(three.forward(x, t, Some(cond)).is_err());
    }

    #[test]
    fn closed_form_mish_matches_burn() {
        let device = Device::flex();
        let v: Vec<f32> = (-4000..=4000).map(|i| i as f32 * 0.01).collect();
        let n = v.len();
        let x = Tensor::<1>::from_data(TensorData::new(v.clone(), [n]), &device);
        let fast = mish(x.clone()).try_into_vec_as::<f32>().expect("read");
        for (x, f) in v.iter().zip(fast) {
            let x = f64::from(*x);
            let exact = x * (x.exp().ln_1p()).tanh();
            assert!(
                (f64::from(f) - exact).abs() <= 1e-6 * exact.abs().max(1.0),
                "mish({x}) = {f}, exact {exact}"
            );
        }
    }

    #[test]
    fn closed_form_mish_gradient() {
        let device = Device::flex().autodiff();
        let v = vec![-30.0f32, -3.0, -0.5, 0.0, 0.7, 2.0, 19.0, 25.0];
        let n = v.len();
        let x = Tensor::<1>::from_data(TensorData::new(v.clone(), [n]), &device).require_grad();
        let grads = mish(x.clone()).sum().backward();
        let g = x
            .grad(&grads)
            .expect("gradient")
            .try_into_vec_as::<f32>()
            .expect("read");
        for (x, g) in v.iter().zip(g) {
            let x = f64::from(*x);
            let sp = x.exp().ln_1p();
            let sig = 1.0 / (1.0 + (-x).exp());
            let exact = sp.tanh() + x * (1.0 - sp.tanh().powi(2)) * sig;
            assert!(
                (f64::from(g) - exact).abs() <= 1e-5,
                "mish'({x}) = {g}, exact {exact}"
            );
        }
    }

    #[test]
    fn config_validation() {
        let c = ConditionalUnet1DConfig::new(3).with_kernel_size(4);
        assert!(c.validate().is_err());
        let c = ConditionalUnet1DConfig::new(3).with_down_dims(vec![12, 24]);
        assert!(c.validate().is_err());
        let c = ConditionalUnet1DConfig::cpu(7, 263);
        assert!(c.validate().is_ok());
    }
}
