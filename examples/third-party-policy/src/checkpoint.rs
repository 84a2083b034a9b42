//! The `knn.json` checkpoint: the fitted model, the observation horizon it was trained for and
//! the spec hash, written atomically.

use std::path::Path;

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use crate::KnnModel;

/// The `format` of a `knn.json` file.
pub const FORMAT: &str = "skil-example-knn/1";

/// A fitted `knn` policy as saved by training and loaded by the factory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KnnCheckpoint {
    /// [`FORMAT`].
    pub format: String,
    /// `[policy] obs_horizon` at training.
    pub obs_horizon: usize,
    /// Hash of the task spec it was trained with.
    pub spec_hash: Option<String>,
    /// Mean squared error on the training episodes.
    pub train_mse: f64,
    /// Mean squared error on the validation episodes (none held out: `None`).
    pub val_mse: Option<f64>,
    /// The model.
    pub model: KnnModel,
}

impl KnnCheckpoint {
    /// Reads `path`; fails naming the file when it is missing, no JSON or another format.
    pub fn read(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the knn checkpoint {}", path.display()))?;
        let ckpt: Self = serde_json::from_str(&text)
            .with_context(|| format!("{} is no knn checkpoint", path.display()))?;
        if ckpt.format != FORMAT {
            bail!(
                "{}: format `{}`, expected `{FORMAT}`",
                path.display(),
                ckpt.format
            );
        }
        ckpt.model
            .check()
            .with_context(|| format!("{} is inconsistent", path.display()))?;
        Ok(ckpt)
    }

    /// Writes `path` atomically (a killed run leaves the previous file or none).
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        let json = serde_json::to_vec(self)?;
        skil_dataset::write_atomic(path, &json)
            .with_context(|| format!("writing {}", path.display()))
    }
}
