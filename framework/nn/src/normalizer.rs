//! Diffusion Policy's "limits" normaliser (`SingleFieldLinearNormalizer`, mode `limits`).

use burn::tensor::{Tensor, TensorData};
use serde::{Deserialize, Serialize};

use crate::NnError;

/// Below this range a dimension is only re-centred (DP's `range_eps`).
const RANGE_EPS: f64 = 1e-4;

/// Per-dimension affine map of the data's [min, max] onto [−1, 1]: `y = x · scale + offset`.
///
/// A dimension whose range is below 1e-4 keeps scale 1 and is shifted so its minimum maps to 0
/// (DP: `offset = (max_out + min_out)/2 − min`). Serialisable, to be saved with a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinMaxNormalizer {
    /// Multiplier per dimension.
    pub scale: Vec<f64>,
    /// Offset per dimension.
    pub offset: Vec<f64>,
    /// The data minimum per dimension (kept for reports).
    pub input_min: Vec<f64>,
    /// The data maximum per dimension (kept for reports).
    pub input_max: Vec<f64>,
}

impl MinMaxNormalizer {
    /// Fits the limits of `rows` (each a sample of `dim` values).
    pub fn fit<R: AsRef<[f32]>>(rows: &[R], dim: usize) -> Result<Self, NnError> {
        if rows.is_empty() || dim == 0 {
            return Err(NnError::Shape {
                what: "normaliser data".into(),
                expected: "[N ≥ 1, D ≥ 1]".into(),
                actual: vec![rows.len(), dim],
            });
        }
        let mut lo = vec![f64::INFINITY; dim];
        let mut hi = vec![f64::NEG_INFINITY; dim];
        for (i, row) in rows.iter().enumerate() {
            let row = row.as_ref();
            if row.len() != dim {
                return Err(NnError::Shape {
                    what: format!("normaliser data row {i}"),
                    expected: format!("[{dim}]"),
                    actual: vec![row.len()],
                });
            }
            for (j, v) in row.iter().enumerate() {
                let v = f64::from(*v);
                if !v.is_finite() {
                    return Err(NnError::Data(format!(
                        "normaliser data row {i} dim {j} is {v}"
                    )));
                }
                lo[j] = lo[j].min(v);
                hi[j] = hi[j].max(v);
            }
        }
        Ok(Self::from_limits(lo, hi))
    }

    /// Fits the limits of a `[N, D]` row-major buffer.
    pub fn fit_flat(values: &[f32], dim: usize) -> Result<Self, NnError> {
        if dim == 0 || values.is_empty() || !values.len().is_multiple_of(dim) {
            return Err(NnError::Shape {
                what: "normaliser data (flat, row-major)".into(),
                expected: format!("N·{dim} values"),
                actual: vec![values.len()],
            });
        }
        let rows: Vec<&[f32]> = values.chunks_exact(dim).collect();
        Self::fit(&rows, dim)
    }

    /// The normaliser for known per-dimension limits.
    pub fn from_limits(input_min: Vec<f64>, input_max: Vec<f64>) -> Self {
        let (out_min, out_max) = (-1.0, 1.0);
        let mut scale = Vec::with_capacity(input_min.len());
        let mut offset = Vec::with_capacity(input_min.len());
        for (lo, hi) in input_min.iter().zip(&input_max) {
            let range = hi - lo;
            if range < RANGE_EPS {
                scale.push(1.0);
                offset.push((out_max + out_min) / 2.0 - lo);
            } else {
                let s = (out_max - out_min) / range;
                scale.push(s);
                offset.push(out_min - s * lo);
            }
        }
        Self {
            scale,
            offset,
            input_min,
            input_max,
        }
    }

    /// Dimension D.
    pub fn dim(&self) -> usize {
        self.scale.len()
    }

    fn check(&self, len: usize) -> Result<(), NnError> {
        if self.dim() == 0 || !len.is_multiple_of(self.dim()) {
            return Err(NnError::Shape {
                what: "normaliser input (flat, last axis D)".into(),
                expected: format!("k·{} values", self.dim()),
                actual: vec![len],
            });
        }
        Ok(())
    }

    /// `x · scale + offset` over a buffer whose last axis is D, in place.
    pub fn normalize_in_place(&self, values: &mut [f32]) -> Result<(), NnError> {
        self.check(values.len())?;
        for row in values.chunks_exact_mut(self.dim()) {
            for ((v, s), o) in row.iter_mut().zip(&self.scale).zip(&self.offset) {
                *v = (f64::from(*v) * s + o) as f32;
            }
        }
        Ok(())
    }

    /// `(y − offset) / scale` over a buffer whose last axis is D, in place.
    pub fn unnormalize_in_place(&self, values: &mut [f32]) -> Result<(), NnError> {
        self.check(values.len())?;
        for row in values.chunks_exact_mut(self.dim()) {
            for ((v, s), o) in row.iter_mut().zip(&self.scale).zip(&self.offset) {
                *v = ((f64::from(*v) - o) / s) as f32;
            }
        }
        Ok(())
    }

    /// Clamps each value of a buffer whose last axis is D to its dimension's data limits
    /// `[input_min, input_max]`, in place.
    ///
    /// Un-normalised network outputs need it: a constant dimension maps [−1, 1] back to
    /// `[min − 1, min + 1]`, and a sample's overshoot would otherwise leave the range the
    /// demonstrations covered (and the robot's action bounds).
    pub fn clamp_to_limits(&self, values: &mut [f32]) -> Result<(), NnError> {
        self.check(values.len())?;
        for row in values.chunks_exact_mut(self.dim()) {
            for ((v, lo), hi) in row.iter_mut().zip(&self.input_min).zip(&self.input_max) {
                *v = f64::from(*v).clamp(*lo, *hi) as f32;
            }
        }
        Ok(())
    }

    /// [`normalize_in_place`](Self::normalize_in_place) on a copy.
    pub fn normalize(&self, values: &[f32]) -> Result<Vec<f32>, NnError> {
        let mut out = values.to_vec();
        self.normalize_in_place(&mut out)?;
        Ok(out)
    }

    /// [`unnormalize_in_place`](Self::unnormalize_in_place) on a copy.
    pub fn unnormalize(&self, values: &[f32]) -> Result<Vec<f32>, NnError> {
        let mut out = values.to_vec();
        self.unnormalize_in_place(&mut out)?;
        Ok(out)
    }

    fn affine<const D: usize>(&self, x: &Tensor<D>) -> Result<(Tensor<D>, Tensor<D>), NnError> {
        let dims = x.dims();
        if dims[D - 1] != self.dim() {
            return Err(NnError::Shape {
                what: "normaliser input (last axis D)".into(),
                expected: format!("[…, {}]", self.dim()),
                actual: dims.to_vec(),
            });
        }
        let mut shape = [1usize; D];
        shape[D - 1] = self.dim();
        let to = |v: &[f64]| {
            let v: Vec<f32> = v.iter().map(|x| *x as f32).collect();
            Tensor::<D>::from_data(TensorData::new(v, shape), &x.device())
        };
        Ok((to(&self.scale), to(&self.offset)))
    }

    /// `x · scale + offset` on a tensor whose last axis is D.
    pub fn normalize_tensor<const D: usize>(&self, x: Tensor<D>) -> Result<Tensor<D>, NnError> {
        let (s, o) = self.affine(&x)?;
        Ok(x * s + o)
    }

    /// `(y − offset) / scale` on a tensor whose last axis is D.
    pub fn unnormalize_tensor<const D: usize>(&self, y: Tensor<D>) -> Result<Tensor<D>, NnError> {
        let (s, o) = self.affine(&y)?;
        Ok((y - o) / s)
    }
}
