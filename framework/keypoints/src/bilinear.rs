//! Per-axis bilinear interpolation taps of a feature grid upsampled to its image size.

use skil_core::types::FeatureMap;

/// How one image row (or column) samples the grid: the two neighbouring grid rows (columns) and
/// the weight of the second, `w1 ∈ [0, 1)`; the first has weight `1 − w1`.
///
/// At the clamped borders `i0 == i1` and `w1 == 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisTap {
    /// First grid index.
    pub i0: usize,
    /// Second grid index, `i0 + 1` or `i0` at the far border.
    pub i1: usize,
    /// Weight of `i1`.
    pub w1: f32,
}

impl AxisTap {
    /// Weight of `i0`.
    pub fn w0(&self) -> f32 {
        1.0 - self.w1
    }
}

/// The taps of one continuous grid coordinate, clamped to `[0, n − 1]` exactly as
/// [`FeatureMap::sample_bilinear`] clamps it, so both give bit-identical weights.
fn tap(g: f64, n: usize) -> AxisTap {
    let g = g.clamp(0.0, (n - 1) as f64);
    let i0 = g.floor() as usize;
    AxisTap {
        i0,
        i1: (i0 + 1).min(n - 1),
        w1: (g - i0 as f64) as f32,
    }
}

/// The row taps (one per image row `v`) and column taps (one per image column `u`) of an
/// `align_corners = false` bilinear upsampling of `features` to its image size.
///
/// Bilinear upsampling is separable, so these `H + W` taps describe the whole `H × W` upsampling:
/// pixel `(u, v)` is `Σ rows[v].w_a · cols[u].w_b · F[a, b]` over the two taps of each axis.
pub fn axis_taps(features: &FeatureMap) -> (Vec<AxisTap>, Vec<AxisTap>) {
    let (w, h) = features.image_size();
    // grid_coords is the single definition of the convention; its row coordinate does not depend
    // on u and its column coordinate not on v.
    let rows = (0..h)
        .map(|v| tap(features.grid_coords(0.0, v as f64).0, features.grid_h()))
        .collect();
    let cols = (0..w)
        .map(|u| tap(features.grid_coords(u as f64, 0.0).1, features.grid_w()))
        .collect();
    (rows, cols)
}
