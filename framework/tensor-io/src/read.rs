//! Reading named tensors from safetensors bytes.

use std::collections::HashMap;

use half::{bf16, f16};
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};

use crate::element::decode;
use crate::{Element, FloatTensor, FloatTensors, TensorIoError};

/// A parsed safetensors buffer: its metadata and its tensors, borrowed from the bytes.
pub struct TensorFile<'a> {
    tensors: SafeTensors<'a>,
    metadata: HashMap<String, String>,
}

impl std::fmt::Debug for TensorFile<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TensorFile")
            .field("tensors", &self.names())
            .field("metadata", &self.metadata)
            .finish()
    }
}

impl<'a> TensorFile<'a> {
    /// Parses `bytes`; fails when they are not a safetensors file.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, TensorIoError> {
        let format = |e: safetensors::SafeTensorError| TensorIoError::Format(e.to_string());
        let tensors = SafeTensors::deserialize(bytes).map_err(format)?;
        let (_, header) = SafeTensors::read_metadata(bytes).map_err(format)?;
        Ok(Self {
            tensors,
            metadata: header.metadata().clone().unwrap_or_default(),
        })
    }

    /// The metadata entry `key` (from `__metadata__`), if there is one.
    pub fn metadata(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }

    /// Every tensor name, sorted.
    pub fn names(&self) -> Vec<&str> {
        let mut names = self.tensors.names();
        names.sort_unstable();
        names
    }

    /// Whether the file holds tensor `name`.
    pub fn contains(&self, name: &str) -> bool {
        self.tensors.tensor(name).is_ok()
    }

    /// Tensor `name` as stored.
    pub fn view(&self, name: &str) -> Result<TensorView<'a>, TensorIoError> {
        self.tensors
            .tensor(name)
            .map_err(|_| TensorIoError::Missing { name: name.into() })
    }

    /// Tensor `name`, which must have `dtype` and `shape`.
    pub fn expect(
        &self,
        name: &str,
        dtype: Dtype,
        shape: &[usize],
    ) -> Result<TensorView<'a>, TensorIoError> {
        let v = self.view(name)?;
        if v.dtype() != dtype || v.shape() != shape {
            return Err(mismatch(name, &v, format!("{dtype:?} {shape:?}")));
        }
        Ok(v)
    }

    /// Tensor `name`, which must have `dtype` and `rank` dimensions.
    pub fn expect_rank(
        &self,
        name: &str,
        dtype: Dtype,
        rank: usize,
    ) -> Result<TensorView<'a>, TensorIoError> {
        let v = self.view(name)?;
        if v.dtype() != dtype || v.shape().len() != rank {
            return Err(mismatch(
                name,
                &v,
                format!("{dtype:?} with {rank} dimensions"),
            ));
        }
        Ok(v)
    }

    /// The elements of tensor `name`, which must be stored as `T` with `shape`.
    pub fn values<T: Element>(&self, name: &str, shape: &[usize]) -> Result<Vec<T>, TensorIoError> {
        Ok(decode(self.expect(name, T::DTYPE, shape)?.data()))
    }

    /// Float tensor `name` widened to `f32` (stored as F32, F16 or BF16), with its shape.
    pub fn f32(&self, name: &str) -> Result<FloatTensor, TensorIoError> {
        let v = self.view(name)?;
        Ok(FloatTensor {
            shape: v.shape().to_vec(),
            values: widen(name, &v)?,
        })
    }

    /// Every tensor whose name starts with `prefix`, by its name with the prefix stripped
    /// (`""` takes every tensor), widened to `f32`. Tensors of other dtypes are an error.
    pub fn f32_with_prefix(&self, prefix: &str) -> Result<FloatTensors, TensorIoError> {
        let mut out = FloatTensors::new();
        for name in self.names() {
            if let Some(short) = name.strip_prefix(prefix) {
                out.insert(short.to_string(), self.f32(name)?);
            }
        }
        Ok(out)
    }
}

fn mismatch(name: &str, v: &TensorView<'_>, expected: String) -> TensorIoError {
    TensorIoError::Mismatch {
        name: name.into(),
        dtype: v.dtype(),
        shape: v.shape().to_vec(),
        expected,
    }
}

/// The values of a float view as `f32`: F32 as stored, F16 and BF16 widened exactly.
fn widen(name: &str, v: &TensorView<'_>) -> Result<Vec<f32>, TensorIoError> {
    Ok(match v.dtype() {
        Dtype::F32 => decode::<f32>(v.data()),
        Dtype::F16 => decode::<f16>(v.data())
            .into_iter()
            .map(f16::to_f32)
            .collect(),
        Dtype::BF16 => decode::<bf16>(v.data())
            .into_iter()
            .map(bf16::to_f32)
            .collect(),
        dtype => {
            return Err(TensorIoError::Dtype {
                name: name.into(),
                dtype,
            });
        }
    })
}
