//! Diffusion Policy's image encoder backbone: a ResNet-18 layout (He et al. 2016) whose
//! BatchNorms are GroupNorms with `channels / 16` groups, trained from scratch, as Diffusion
//! Policy's `replace_bn_with_gn` makes of torchvision's `resnet18`.
//!
//! Why GroupNorm: the policy trains on small batches of strongly correlated frames and runs
//! one frame at a time; BatchNorm's running statistics then differ between the two, and
//! Diffusion Policy reports that the swap is what makes from-scratch image encoders train
//! together with the diffusion head.
//!
//! Layout (the stem and four stages of widths `w₀ … w₃`, two [`BasicBlock`]s each, stride 2 at
//! the first block of stages 2–4):
//! `conv 7×7/2 → GN → ReLU → max-pool 3×3/2 → stage₁ … stage₄` → feature map `[B, w₃, H/32, W/32]`
//! (sizes rounded up). The classifier head is not part of it: the policy pools the map
//! ([`SpatialSoftmax`](crate::SpatialSoftmax) or a global average).

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

use crate::NnError;
use crate::error::check_shape;

/// Channels per GroupNorm group, as Diffusion Policy's `replace_bn_with_gn`
/// (`num_groups = num_features // 16`), with at least one group.
pub const CHANNELS_PER_GROUP: usize = 16;

/// The GroupNorm Diffusion Policy puts where ResNet has a BatchNorm over `channels`.
fn group_norm(channels: usize, device: &Device) -> GroupNorm {
    GroupNormConfig::new((channels / CHANNELS_PER_GROUP).max(1), channels).init(device)
}

/// A bias-free `k × k` convolution with padding `k / 2` (ResNet's convolutions).
fn conv(c_in: usize, c_out: usize, k: usize, stride: usize, device: &Device) -> Conv2d {
    Conv2dConfig::new([c_in, c_out], [k, k])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(k / 2, k / 2, k / 2, k / 2))
        .with_bias(false)
        .init(device)
}

/// ResNet's basic block with GroupNorm:
/// `y = ReLU(GN(conv₃ₓ₃(ReLU(GN(conv₃ₓ₃/s(x))))) + shortcut(x))`, where the shortcut is the
/// identity, or `GN(conv₁ₓ₁/s(x))` when the block changes the width or the resolution.
#[derive(Module, Debug)]
pub struct BasicBlock {
    /// First 3×3 convolution (carries the block's stride).
    pub conv1: Conv2d,
    /// Its GroupNorm.
    pub gn1: GroupNorm,
    /// Second 3×3 convolution.
    pub conv2: Conv2d,
    /// Its GroupNorm.
    pub gn2: GroupNorm,
    /// Projection shortcut (1×1 convolution with the stride, GroupNorm), when needed.
    pub downsample: Option<(Conv2d, GroupNorm)>,
}

impl BasicBlock {
    /// A block from `c_in` to `c_out` channels with `stride` (1 or 2).
    pub fn new(c_in: usize, c_out: usize, stride: usize, device: &Device) -> Self {
        Self {
            conv1: conv(c_in, c_out, 3, stride, device),
            gn1: group_norm(c_out, device),
            conv2: conv(c_out, c_out, 3, 1, device),
            gn2: group_norm(c_out, device),
            downsample: (stride != 1 || c_in != c_out).then(|| {
                (
                    conv(c_in, c_out, 1, stride, device),
                    group_norm(c_out, device),
                )
            }),
        }
    }

    /// `[B, C_in, H, W]` → `[B, C_out, ⌈H/s⌉, ⌈W/s⌉]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let shortcut = match &self.downsample {
            Some((conv, gn)) => gn.forward(conv.forward(x.clone())),
            None => x.clone(),
        };
        let y = relu(self.gn1.forward(self.conv1.forward(x)));
        let y = self.gn2.forward(self.conv2.forward(y));
        relu(y + shortcut)
    }
}

/// Widths and input channels of a [`ResNetEncoder`].
#[derive(Config, Debug)]
pub struct ResNetEncoderConfig {
    /// Channels of the input image (3 for RGB).
    #[config(default = 3)]
    pub in_channels: usize,
    /// Widths of the four stages; the stem has the first. ResNet-18: `[64, 128, 256, 512]`.
    #[config(default = "vec![64, 128, 256, 512]")]
    pub widths: Vec<usize>,
    /// Basic blocks per stage (ResNet-18: 2).
    #[config(default = 2)]
    pub blocks_per_stage: usize,
}

impl ResNetEncoderConfig {
    /// Checks the configuration; the message names the offending field.
    pub fn validate(&self) -> Result<(), NnError> {
        if self.in_channels == 0 {
            return Err(NnError::Config("in_channels must be positive".into()));
        }
        if self.widths.is_empty() || self.widths.contains(&0) {
            return Err(NnError::Config(format!(
                "widths {:?} must be non-empty and positive",
                self.widths
            )));
        }
        if let Some(w) = self
            .widths
            .iter()
            .find(|w| **w > CHANNELS_PER_GROUP && !w.is_multiple_of(CHANNELS_PER_GROUP))
        {
            return Err(NnError::Config(format!(
                "width {w} of widths {:?} must be at most {CHANNELS_PER_GROUP} or a multiple of \
                 {CHANNELS_PER_GROUP} (GroupNorm groups of {CHANNELS_PER_GROUP} channels)",
                self.widths
            )));
        }
        if self.blocks_per_stage == 0 {
            return Err(NnError::Config("blocks_per_stage must be positive".into()));
        }
        Ok(())
    }

    /// A randomly initialised encoder (burn's default initialisers).
    pub fn init(&self, device: &Device) -> Result<ResNetEncoder, NnError> {
        self.validate()?;
        let w0 = self.widths[0];
        let mut stages = Vec::with_capacity(self.widths.len());
        let mut c_in = w0;
        for (i, &w) in self.widths.iter().enumerate() {
            let stride = if i == 0 { 1 } else { 2 };
            let mut blocks = vec![BasicBlock::new(c_in, w, stride, device)];
            blocks.extend((1..self.blocks_per_stage).map(|_| BasicBlock::new(w, w, 1, device)));
            stages.push(blocks);
            c_in = w;
        }
        Ok(ResNetEncoder {
            stem: Conv2dConfig::new([self.in_channels, w0], [7, 7])
                .with_stride([2, 2])
                .with_padding(PaddingConfig2d::Explicit(3, 3, 3, 3))
                .with_bias(false)
                .init(device),
            stem_gn: group_norm(w0, device),
            pool: MaxPool2dConfig::new([3, 3])
                .with_strides([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(),
            stages,
            in_channels: self.in_channels,
        })
    }
}

/// The backbone (see the module's doc): images `[B, C, H, W]` → feature maps.
#[derive(Module, Debug)]
pub struct ResNetEncoder {
    /// The 7×7 stride-2 stem convolution.
    pub stem: Conv2d,
    /// Its GroupNorm.
    pub stem_gn: GroupNorm,
    /// The 3×3 stride-2 max-pool after the stem.
    pub pool: MaxPool2d,
    /// The stages, each a list of basic blocks.
    pub stages: Vec<Vec<BasicBlock>>,
    /// C.
    pub in_channels: usize,
}

impl ResNetEncoder {
    /// Channels of the output map (the last stage's width).
    pub fn out_channels(&self) -> usize {
        self.stages
            .last()
            .and_then(|s| s.last())
            .map_or(0, |b| b.conv2.weight.dims()[0])
    }

    /// Side of the output map for an input side `h`: each of the stem, the pool and every
    /// stage after the first halves it, rounding up.
    pub fn out_size(&self, h: usize) -> usize {
        let halvings = 2 + self.stages.len().saturating_sub(1);
        (0..halvings).fold(h, |s, _| s.div_ceil(2))
    }

    /// `[B, C, H, W]` → `[B, w_last, out_size(H), out_size(W)]`.
    pub fn forward(&self, images: Tensor<4>) -> Result<Tensor<4>, NnError> {
        check_shape(
            "images",
            &images.dims(),
            &[
                ("B", None),
                ("C", Some(self.in_channels)),
                ("H", None),
                ("W", None),
            ],
        )?;
        let mut x = relu(self.stem_gn.forward(self.stem.forward(images)));
        x = self.pool.forward(x);
        for block in self.stages.iter().flatten() {
            x = block.forward(x);
        }
        Ok(x)
    }
}
