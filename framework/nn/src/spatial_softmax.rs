//! Spatial softmax (Levine et al. 2016, "End-to-End Training of Deep Visuomotor Policies"), the
//! pooling of Diffusion Policy's image encoder in its robomimic configuration: a 1×1
//! convolution to K maps, a softmax over each map's pixels, and each map's expected image
//! position — K learned 2-D "keypoints" of the feature map, which keep where things are where a
//! global average would not.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::tensor::activation::softmax;
use burn::tensor::{Device, Tensor, TensorData};

use crate::NnError;
use crate::error::check_shape;

/// A [`SpatialSoftmax`] over `in_channels` maps with `keypoints` outputs.
#[derive(Config, Debug)]
pub struct SpatialSoftmaxConfig {
    /// Channels C of the feature map.
    pub in_channels: usize,
    /// K (robomimic and Diffusion Policy: 32).
    #[config(default = 32)]
    pub keypoints: usize,
}

impl SpatialSoftmaxConfig {
    /// A randomly initialised module.
    pub fn init(&self, device: &Device) -> Result<SpatialSoftmax, NnError> {
        if self.in_channels == 0 || self.keypoints == 0 {
            return Err(NnError::Config(format!(
                "spatial softmax: in_channels {} and keypoints {} must be positive",
                self.in_channels, self.keypoints
            )));
        }
        Ok(SpatialSoftmax {
            conv: Conv2dConfig::new([self.in_channels, self.keypoints], [1, 1]).init(device),
        })
    }
}

/// Feature map `[B, C, H, W]` → expected positions `[B, 2K]`, `(x₀, y₀, x₁, y₁, …)`, in
/// `[−1, 1]` (x along the width, y along the height, −1 at the first pixel's centre, 1 at the
/// last's; a side of one pixel sits at −1), with the softmax at temperature 1 as robomimic's
/// default.
#[derive(Module, Debug)]
pub struct SpatialSoftmax {
    /// The 1×1 convolution to K maps.
    pub conv: Conv2d,
}

/// `n` evenly spaced values from −1 to 1 (`[−1]` for one).
fn linspace(n: usize) -> Vec<f32> {
    if n == 1 {
        return vec![-1.0];
    }
    (0..n)
        .map(|i| -1.0 + 2.0 * i as f32 / (n - 1) as f32)
        .collect()
}

impl SpatialSoftmax {
    /// K.
    pub fn keypoints(&self) -> usize {
        self.conv.weight.dims()[0]
    }

    /// See the type's doc.
    pub fn forward(&self, features: Tensor<4>) -> Result<Tensor<2>, NnError> {
        let c = self.conv.weight.dims()[1];
        check_shape(
            "feature map",
            &features.dims(),
            &[("B", None), ("C", Some(c)), ("H", None), ("W", None)],
        )?;
        let [b, _, h, w] = features.dims();
        let k = self.keypoints();
        let device = features.device();
        let maps = self.conv.forward(features).reshape([b * k, h * w]);
        let attention = softmax(maps, 1);
        // Pixel p = row · W + column has x = linspace(W)[column], y = linspace(H)[row].
        let (xs, ys) = (linspace(w), linspace(h));
        let mut grid = Vec::with_capacity(h * w * 2);
        for y in &ys {
            for x in &xs {
                grid.extend([*x, *y]);
            }
        }
        let grid = Tensor::<2>::from_data(TensorData::new(grid, [h * w, 2]), &device);
        Ok(attention.matmul(grid).reshape([b, k * 2]))
    }
}
