//! Element types and their little-endian encoding.

use half::{bf16, f16};
use safetensors::Dtype;

/// A tensor element type: its safetensors dtype and its little-endian bytes.
pub trait Element: Copy {
    /// The dtype that stores it.
    const DTYPE: Dtype;
    /// Bytes per element.
    const SIZE: usize;
    /// The element from its `SIZE` little-endian bytes.
    fn from_le(bytes: &[u8]) -> Self;
    /// Appends the element's little-endian bytes to `out`.
    fn put_le(self, out: &mut Vec<u8>);
}

macro_rules! element {
    ($t:ty, $dtype:ident, $n:literal) => {
        impl Element for $t {
            const DTYPE: Dtype = Dtype::$dtype;
            const SIZE: usize = $n;
            fn from_le(bytes: &[u8]) -> Self {
                let mut a = [0u8; $n];
                a.copy_from_slice(bytes);
                <$t>::from_le_bytes(a)
            }
            fn put_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
}

element!(u8, U8, 1);
element!(u16, U16, 2);
element!(u32, U32, 4);
element!(f32, F32, 4);
element!(f64, F64, 8);
element!(f16, F16, 2);
element!(bf16, BF16, 2);

/// Decodes little-endian `bytes` (a whole number of elements) into elements.
pub(crate) fn decode<T: Element>(bytes: &[u8]) -> Vec<T> {
    bytes.chunks_exact(T::SIZE).map(T::from_le).collect()
}

/// The little-endian bytes of `values`.
pub(crate) fn encode<T: Element>(values: &[T]) -> Vec<u8> {
    let mut out = Vec::with_capacity(values.len() * T::SIZE);
    for &v in values {
        v.put_le(&mut out);
    }
    out
}
