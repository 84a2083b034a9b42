//! Writing named tensors as safetensors bytes that depend only on their content.

use std::collections::BTreeMap;

use safetensors::Dtype;
use safetensors::tensor::TensorInfo;
use serde::ser::{Serialize, SerializeMap, Serializer};

use crate::element::encode;
use crate::{Element, FloatTensors, TensorIoError};

/// Collects tensors and metadata, then encodes them ([`TensorWriter::to_bytes`]).
#[derive(Debug, Default, Clone)]
pub struct TensorWriter {
    tensors: BTreeMap<String, Stored>,
    metadata: BTreeMap<String, String>,
}

/// A tensor as the writer keeps it: dtype, shape, little-endian bytes.
type Stored = (Dtype, Vec<usize>, Vec<u8>);

/// The JSON header: `__metadata__` first (when there is any), then the tensors in data order,
/// the layout the `safetensors` crate writes.
struct Header<'a> {
    metadata: &'a BTreeMap<String, String>,
    tensors: Vec<(&'a str, TensorInfo)>,
}

impl Serialize for Header<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let extra = usize::from(!self.metadata.is_empty());
        let mut map = serializer.serialize_map(Some(self.tensors.len() + extra))?;
        if !self.metadata.is_empty() {
            map.serialize_entry("__metadata__", self.metadata)?;
        }
        for (name, info) in &self.tensors {
            map.serialize_entry(name, info)?;
        }
        map.end()
    }
}

impl TensorWriter {
    /// An empty writer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets metadata entry `key` (written under `__metadata__`, in key order).
    pub fn metadata(&mut self, key: impl Into<String>, value: impl Into<String>) -> &mut Self {
        self.metadata.insert(key.into(), value.into());
        self
    }

    /// Adds tensor `name` of `shape` holding `values` (row-major).
    pub fn push<T: Element>(
        &mut self,
        name: impl Into<String>,
        shape: &[usize],
        values: &[T],
    ) -> Result<&mut Self, TensorIoError> {
        self.push_bytes(name, T::DTYPE, shape, encode(values))
    }

    /// Adds tensor `name` of `dtype` and `shape` from its little-endian bytes.
    pub fn push_bytes(
        &mut self,
        name: impl Into<String>,
        dtype: Dtype,
        shape: &[usize],
        bytes: Vec<u8>,
    ) -> Result<&mut Self, TensorIoError> {
        let name = name.into();
        let bits = shape.iter().product::<usize>() * dtype.bitsize();
        if bits != bytes.len() * 8 {
            return Err(TensorIoError::Layout {
                name,
                dtype,
                shape: shape.to_vec(),
                bytes: bytes.len(),
            });
        }
        if self.tensors.contains_key(&name) {
            return Err(TensorIoError::Duplicate(name));
        }
        self.tensors.insert(name, (dtype, shape.to_vec(), bytes));
        Ok(self)
    }

    /// Adds every tensor of `tensors` as F32, each named `prefix` + its name.
    pub fn push_f32_tensors(
        &mut self,
        prefix: &str,
        tensors: &FloatTensors,
    ) -> Result<&mut Self, TensorIoError> {
        for (name, t) in tensors {
            self.push(format!("{prefix}{name}"), &t.shape, &t.values)?;
        }
        Ok(self)
    }

    /// The safetensors bytes: an 8-byte little-endian header length, the JSON header padded
    /// with spaces to a multiple of 8 bytes, then the tensors' data in header order.
    pub fn to_bytes(&self) -> Result<Vec<u8>, TensorIoError> {
        // The order the `safetensors` crate uses: descending dtype alignment, then name.
        let mut order: Vec<(&String, &Stored)> = self.tensors.iter().collect();
        order.sort_by(|(ln, (ld, ..)), (rn, (rd, ..))| rd.cmp(ld).then(ln.cmp(rn)));
        let mut offset = 0;
        let mut infos = Vec::with_capacity(order.len());
        for (name, (dtype, shape, bytes)) in &order {
            infos.push((
                name.as_str(),
                TensorInfo {
                    dtype: *dtype,
                    shape: shape.clone(),
                    data_offsets: (offset, offset + bytes.len()),
                },
            ));
            offset += bytes.len();
        }
        let header = Header {
            metadata: &self.metadata,
            tensors: infos,
        };
        let mut json =
            serde_json::to_vec(&header).map_err(|e| TensorIoError::Header(e.to_string()))?;
        json.resize(json.len().next_multiple_of(8), b' ');
        let mut out = Vec::with_capacity(8 + json.len() + offset);
        out.extend_from_slice(&(json.len() as u64).to_le_bytes());
        out.extend_from_slice(&json);
        for (_, (_, _, bytes)) in order {
            out.extend_from_slice(bytes);
        }
        Ok(out)
    }
}
