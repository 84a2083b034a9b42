//! Actions in the robot's action space and chunks of them predicted by a policy.

use super::ShapeError;

/// One action vector in the robot plugin's action space (e.g. MetaWorld's 4-d `[dx, dy, dz, grip]`
/// in [-1, 1]); its meaning is defined by the robot plugin.
pub type Action = Vec<f32>;

/// A sequence of `steps × dim` actions predicted at once, row-major.
///
/// A chunk may carry *labels*: for each step, the action a demonstration should record instead of
/// the one executed. A scripted expert that injects noise into what it executes (DART) labels
/// each step with its clean action, so the recorded demonstrations show the expert correcting
/// the perturbations it did not cause itself.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionChunk {
    dim: usize,
    data: Vec<f32>,
    labels: Option<Vec<f32>>,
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
        Ok(Self {
            dim,
            data,
            labels: None,
        })
    }

    /// The same chunk with `labels` (row-major `steps × dim`, as the actions) to record.
    pub fn with_labels(mut self, labels: Vec<f32>) -> Result<Self, ShapeError> {
        if labels.len() != self.data.len() {
            return Err(ShapeError::new(
                "ActionChunk labels",
                format!("{} values (one label per action value)", self.data.len()),
                format!("{} values", labels.len()),
            ));
        }
        self.labels = Some(labels);
        Ok(self)
    }

    /// The label of step `t`: what a recording keeps (the action itself when unlabelled).
    pub fn label(&self, t: usize) -> &[f32] {
        match &self.labels {
            Some(l) => &l[t * self.dim..(t + 1) * self.dim],
            None => self.step(t),
        }
    }

    /// Whether the chunk carries labels that differ from its actions.
    pub fn is_labelled(&self) -> bool {
        self.labels.is_some()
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
