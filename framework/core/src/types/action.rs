//! Actions in the robot's action space and chunks of them predicted by a policy.

use super::ShapeError;

/// One action vector in the robot plugin's action space (e.g. MetaWorld's 4-d `[dx, dy, dz, grip]`
/// in [-1, 1]); its meaning is defined by the robot plugin.
pub type Action = Vec<f32>;

/// A sequence of `steps × dim` actions predicted at once, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionChunk {
    dim: usize,
    data: Vec<f32>,
}

impl ActionChunk {
    /// Wraps a row-major `steps × dim` buffer.
    pub fn from_raw(dim: usize, data: Vec<f32>) -> Result<Self, ShapeError> {
        if dim == 0 || data.is_empty() || !data.len().is_multiple_of(dim) {
            return Err(ShapeError::new(
                "ActionChunk",
                format!("a non-empty multiple of the action dimension {dim}"),
                format!("{} values", data.len()),
            ));
        }
        Ok(Self { dim, data })
    }

    /// Action dimension A.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// Number of steps T.
    pub fn steps(&self) -> usize {
        self.data.len() / self.dim
    }
    /// Action at step `t`.
    pub fn step(&self, t: usize) -> &[f32] {
        &self.data[t * self.dim..(t + 1) * self.dim]
    }
    /// Iterates over the actions in time order.
    pub fn iter(&self) -> impl Iterator<Item = &[f32]> {
        self.data.chunks_exact(self.dim)
    }
    /// The flat row-major buffer.
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }
}
