//! # skil-tensor-io
//!
//! The one place where SKIL turns named tensors into safetensors bytes and back. Episodes,
//! reference files, descriptor caches, policy checkpoints and the DINOv2 weights cache all go
//! through it; it knows nothing of burn (skil-nn maps these tensors onto burn modules).
//!
//! - [`TensorFile`] reads: metadata by key, a tensor's view checked against the dtype and shape
//!   a format expects, its elements decoded ([`Element`]), and float tensors widened to `f32`
//!   from F32, F16 or BF16 ([`TensorFile::f32`], via the `half` crate).
//! - [`TensorWriter`] writes: tensors and string metadata in, bytes out. The bytes depend only
//!   on the content: tensors are laid out as the `safetensors` crate lays them out (descending
//!   dtype alignment, then name) and the metadata is written in key order, so equal content
//!   gives byte-identical files however many metadata entries there are (the `safetensors`
//!   crate keeps metadata in a `HashMap`).
//!
//! Writing a file is the caller's: `skil_dataset::write_atomic` renames a finished
//! temporary into place.

#![warn(missing_docs)]

mod element;
mod error;
mod read;
mod write;

pub use element::Element;
pub use error::TensorIoError;
pub use read::TensorFile;
pub use safetensors::Dtype;
pub use write::TensorWriter;

use std::collections::BTreeMap;

/// One float tensor: its shape and row-major values.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatTensor {
    /// Shape.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub values: Vec<f32>,
}

/// Float tensors by name.
pub type FloatTensors = BTreeMap<String, FloatTensor>;
