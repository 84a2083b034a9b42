//! What can be wrong with named tensors; callers add the file's path.

use safetensors::Dtype;

/// Why tensors could not be read or written. The messages name the tensor and, for a mismatch,
/// what the file holds and what the format expects.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TensorIoError {
    /// The bytes are not a safetensors file.
    #[error("not a safetensors file: {0}")]
    Format(String),
    /// A tensor the format needs is not in the file.
    #[error("missing tensor `{name}`")]
    Missing {
        /// The tensor's name.
        name: String,
    },
    /// A tensor has another dtype or shape than the format expects.
    #[error("tensor `{name}` is {dtype:?} {shape:?}, expected {expected}")]
    Mismatch {
        /// The tensor's name.
        name: String,
        /// Its dtype in the file.
        dtype: Dtype,
        /// Its shape in the file.
        shape: Vec<usize>,
        /// What the format expects, e.g. `F32 [4, 2]` or `U32 with 2 dimensions`.
        expected: String,
    },
    /// A float tensor's dtype cannot be widened to `f32`.
    #[error("tensor `{name}` has dtype {dtype:?} (supported: F32, F16, BF16)")]
    Dtype {
        /// The tensor's name.
        name: String,
        /// Its dtype in the file.
        dtype: Dtype,
    },
    /// Data given to the writer does not fill the shape given with it.
    #[error("tensor `{name}`: {bytes} bytes of {dtype:?} do not fill shape {shape:?}")]
    Layout {
        /// The tensor's name.
        name: String,
        /// The dtype given.
        dtype: Dtype,
        /// The shape given.
        shape: Vec<usize>,
        /// How many bytes were given.
        bytes: usize,
    },
    /// The same name was given to the writer twice.
    #[error("tensor `{0}` is written twice")]
    Duplicate(String),
    /// The header could not be encoded.
    #[error("safetensors header: {0}")]
    Header(String),
}
