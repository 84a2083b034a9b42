//! 3D Diffusion Policy's point-cloud encoder (Ze et al. 2024, "DP3Encoder" with
//! `PointNetEncoderXYZ`): a per-point MLP whose layers are `Linear → LayerNorm → ReLU`, a max
//! over the points, and a projection `Linear → LayerNorm` to the feature width. Light by
//! design — DP3 reports that this small encoder generalises better than PointNet++ or
//! PointTransformer backbones on its tasks.

use burn::config::Config;
use burn::module::Module;
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

use crate::NnError;
use crate::error::check_shape;

/// Widths of a [`PointEncoder`].
#[derive(Config, Debug)]
pub struct PointEncoderConfig {
    /// Values per point (3: x, y, z).
    #[config(default = 3)]
    pub in_channels: usize,
    /// Widths of the per-point MLP's layers (DP3: 64, 128, 256).
    #[config(default = "vec![64, 128, 256]")]
    pub widths: Vec<usize>,
    /// Width of the output feature (DP3: 64).
    #[config(default = 64)]
    pub out_channels: usize,
}

impl PointEncoderConfig {
    /// A randomly initialised encoder (burn's default initialisers).
    pub fn init(&self, device: &Device) -> Result<PointEncoder, NnError> {
        if self.in_channels == 0
            || self.out_channels == 0
            || self.widths.is_empty()
            || self.widths.contains(&0)
        {
            return Err(NnError::Config(format!(
                "point encoder: in_channels {}, widths {:?} and out_channels {} must be positive and widths non-empty",
                self.in_channels, self.widths, self.out_channels
            )));
        }
        let mut layers = Vec::with_capacity(self.widths.len());
        let mut c_in = self.in_channels;
        for &w in &self.widths {
            layers.push(PointLayer {
                linear: LinearConfig::new(c_in, w).init(device),
                norm: LayerNormConfig::new(w).init(device),
            });
            c_in = w;
        }
        Ok(PointEncoder {
            layers,
            project: LinearConfig::new(c_in, self.out_channels).init(device),
            project_norm: LayerNormConfig::new(self.out_channels).init(device),
            in_channels: self.in_channels,
        })
    }
}

/// One layer of the per-point MLP: `ReLU(LayerNorm(Linear(x)))`.
#[derive(Module, Debug)]
pub struct PointLayer {
    /// The linear map.
    pub linear: Linear,
    /// Its LayerNorm.
    pub norm: LayerNorm,
}

/// Points `[B, P, C]` → features `[B, out_channels]` (see the module's doc). The max makes the
/// feature independent of the points' order and of repeated points.
#[derive(Module, Debug)]
pub struct PointEncoder {
    /// The per-point MLP.
    pub layers: Vec<PointLayer>,
    /// Projection after the max.
    pub project: Linear,
    /// Its LayerNorm.
    pub project_norm: LayerNorm,
    /// C.
    pub in_channels: usize,
}

impl PointEncoder {
    /// See the type's doc.
    pub fn forward(&self, points: Tensor<3>) -> Result<Tensor<2>, NnError> {
        check_shape(
            "points",
            &points.dims(),
            &[("B", None), ("P", None), ("C", Some(self.in_channels))],
        )?;
        let [b, p, _] = points.dims();
        if p == 0 {
            return Err(NnError::Shape {
                what: "points".into(),
                expected: "[B, P ≥ 1, C]".into(),
                actual: points.dims().to_vec(),
            });
        }
        let mut x = points;
        for layer in &self.layers {
            x = relu(layer.norm.forward(layer.linear.forward(x)));
        }
        let c = x.dims()[2];
        let pooled = x.max_dim(1).reshape([b, c]);
        Ok(self.project_norm.forward(self.project.forward(pooled)))
    }
}
