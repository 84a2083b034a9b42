//! Arrow columns in the layout Hugging Face `datasets` gives LeRobot's features, and reading
//! them back with every length checked.
//!
//! | LeRobot feature                  | arrow type                                  |
//! |----------------------------------|---------------------------------------------|
//! | scalar (`shape [1]`)             | the primitive                               |
//! | vector (`shape [N]`)             | `fixed_size_list<N>` (`datasets.Sequence`)   |
//! | array (`shape [H, W]`)           | `list<list<…>>` (`datasets.Array2D` storage) |
//! | `image`                          | `struct<bytes: binary, path: string>`        |

use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::types::{
    Float32Type, Float64Type, Int32Type, Int64Type, UInt8Type, UInt16Type, UInt32Type, UInt64Type,
};
use arrow_array::{
    Array, ArrayRef, ArrowPrimitiveType, BinaryArray, FixedSizeListArray, ListArray,
    PrimitiveArray, StringArray, StructArray,
};
use arrow_buffer::OffsetBuffer;
use arrow_schema::{DataType, Field, Fields};

/// The element field of list types, named as pyarrow names it.
fn item(data_type: DataType) -> Arc<Field> {
    Arc::new(Field::new("item", data_type, true))
}

/// A `fixed_size_list<len>` column of `rows.len() / len` rows.
pub fn vector<T: ArrowPrimitiveType>(values: Vec<T::Native>, len: usize) -> ArrayRef {
    let values: ArrayRef = Arc::new(PrimitiveArray::<T>::from_iter_values(values));
    Arc::new(
        FixedSizeListArray::try_new(item(T::DATA_TYPE), len as i32, values, None)
            .expect("the values are a whole number of rows"),
    )
}

/// A column of `rows` nested lists of `shape` (`[H, W]` gives `list<list<…>>`, the storage of
/// `datasets.Array2D`), from row-major values.
pub fn nested<T: ArrowPrimitiveType>(
    values: Vec<T::Native>,
    rows: usize,
    shape: &[usize],
) -> ArrayRef {
    let mut column: ArrayRef = Arc::new(PrimitiveArray::<T>::from_iter_values(values));
    // Innermost lists first: level d has rows × shape[..d] lists of shape[d] values each.
    for d in (0..shape.len()).rev() {
        let lists = rows * shape[..d].iter().product::<usize>();
        let data_type = column.data_type().clone();
        column = Arc::new(
            ListArray::try_new(
                item(data_type),
                OffsetBuffer::from_lengths(std::iter::repeat_n(shape[d], lists)),
                column,
                None,
            )
            .expect("offsets match the values"),
        );
    }
    column
}

/// The arrow type of `datasets.Image()`.
pub fn image_type() -> DataType {
    DataType::Struct(image_fields())
}

fn image_fields() -> Fields {
    Fields::from(vec![
        Field::new("bytes", DataType::Binary, true),
        Field::new("path", DataType::Utf8, true),
    ])
}

/// An image column of encoded files (PNG), each with a `path` that names the frame.
pub fn images(encoded: &[Vec<u8>], paths: &[String]) -> ArrayRef {
    let bytes: ArrayRef = Arc::new(BinaryArray::from_iter_values(encoded.iter()));
    let paths: ArrayRef = Arc::new(StringArray::from_iter_values(paths.iter()));
    Arc::new(StructArray::new(image_fields(), vec![bytes, paths], None))
}

/// Values of a leaf array in the element type a SKIL tensor has. Wider or narrower types are
/// converted (a foreign dataset's `float64` state); values that do not fit are refused.
pub trait Leaf: Sized + Copy {
    /// Appends the values of `array` (a primitive array) to `out`.
    fn extend(array: &dyn Array, out: &mut Vec<Self>) -> Result<(), String>;
}

fn no_nulls(array: &dyn Array) -> Result<(), String> {
    match array.null_count() {
        0 => Ok(()),
        n => Err(format!("{n} null values")),
    }
}

fn mistyped(array: &dyn Array, want: &str) -> String {
    format!("holds {}, expected {want}", array.data_type())
}

impl Leaf for f32 {
    fn extend(array: &dyn Array, out: &mut Vec<Self>) -> Result<(), String> {
        no_nulls(array)?;
        match array.data_type() {
            DataType::Float32 => out.extend(array.as_primitive::<Float32Type>().values()),
            DataType::Float64 => out.extend(
                array
                    .as_primitive::<Float64Type>()
                    .values()
                    .iter()
                    .map(|&v| v as f32),
            ),
            _ => return Err(mistyped(array, "float32 or float64 values")),
        }
        Ok(())
    }
}

impl Leaf for f64 {
    fn extend(array: &dyn Array, out: &mut Vec<Self>) -> Result<(), String> {
        no_nulls(array)?;
        match array.data_type() {
            DataType::Float64 => out.extend(array.as_primitive::<Float64Type>().values()),
            DataType::Float32 => out.extend(
                array
                    .as_primitive::<Float32Type>()
                    .values()
                    .iter()
                    .map(|&v| f64::from(v)),
            ),
            _ => return Err(mistyped(array, "float64 or float32 values")),
        }
        Ok(())
    }
}

/// Integers of any arrow width, converted to `T` when they fit.
fn integers<T: TryFrom<i128> + Copy>(array: &dyn Array, out: &mut Vec<T>) -> Result<(), String> {
    no_nulls(array)?;
    fn push<T: TryFrom<i128>>(
        out: &mut Vec<T>,
        values: impl Iterator<Item = i128>,
    ) -> Result<(), String> {
        for v in values {
            out.push(T::try_from(v).map_err(|_| format!("value {v} is out of range"))?);
        }
        Ok(())
    }
    match array.data_type() {
        DataType::UInt8 => push(
            out,
            array
                .as_primitive::<UInt8Type>()
                .values()
                .iter()
                .map(|&v| v.into()),
        ),
        DataType::UInt16 => push(
            out,
            array
                .as_primitive::<UInt16Type>()
                .values()
                .iter()
                .map(|&v| v.into()),
        ),
        DataType::UInt32 => push(
            out,
            array
                .as_primitive::<UInt32Type>()
                .values()
                .iter()
                .map(|&v| v.into()),
        ),
        DataType::UInt64 => push(
            out,
            array
                .as_primitive::<UInt64Type>()
                .values()
                .iter()
                .map(|&v| v.into()),
        ),
        DataType::Int32 => push(
            out,
            array
                .as_primitive::<Int32Type>()
                .values()
                .iter()
                .map(|&v| v.into()),
        ),
        DataType::Int64 => push(
            out,
            array
                .as_primitive::<Int64Type>()
                .values()
                .iter()
                .map(|&v| v.into()),
        ),
        _ => Err(mistyped(array, "integers")),
    }
}

impl Leaf for u16 {
    fn extend(array: &dyn Array, out: &mut Vec<Self>) -> Result<(), String> {
        integers(array, out)
    }
}

impl Leaf for i64 {
    fn extend(array: &dyn Array, out: &mut Vec<Self>) -> Result<(), String> {
        integers(array, out)
    }
}

/// Any arrow integer, `uint64` seeds above `i64::MAX` included.
impl Leaf for i128 {
    fn extend(array: &dyn Array, out: &mut Vec<Self>) -> Result<(), String> {
        integers(array, out)
    }
}

/// The values of row `row` of a (possibly nested) list column, checked against `shape`
/// (empty for a scalar column), appended to `out`.
pub fn row_values<T: Leaf>(
    column: &dyn Array,
    row: usize,
    shape: &[usize],
    out: &mut Vec<T>,
) -> Result<(), String> {
    if column.is_null(row) {
        return Err(format!("row {row} is null"));
    }
    let Some((&len, inner)) = shape.split_first() else {
        return T::extend(&column.slice(row, 1), out);
    };
    let child: ArrayRef = match column.data_type() {
        DataType::List(_) => column.as_list::<i32>().value(row),
        DataType::LargeList(_) => column.as_list::<i64>().value(row),
        DataType::FixedSizeList(_, _) => column.as_fixed_size_list().value(row),
        other => return Err(format!("holds {other}, expected a list of {len}")),
    };
    if child.len() != len {
        return Err(format!(
            "row {row} has {} values, expected {len}",
            child.len()
        ));
    }
    if inner.is_empty() {
        return T::extend(child.as_ref(), out);
    }
    for i in 0..len {
        row_values(child.as_ref(), i, inner, out).map_err(|e| format!("row {row}: {e}"))?;
    }
    Ok(())
}

/// The encoded file of row `row` of an image column (`struct<bytes, path>`).
pub fn image_bytes(column: &dyn Array, row: usize) -> Result<&[u8], String> {
    let s = column.as_struct_opt().ok_or_else(|| {
        format!(
            "holds {}, expected an image struct<bytes, path>",
            column.data_type()
        )
    })?;
    let bytes = s
        .column_by_name("bytes")
        .ok_or("has no `bytes` field (an image column is struct<bytes, path>)")?;
    if bytes.is_null(row) {
        let path = s
            .column_by_name("path")
            .and_then(|p| p.as_string_opt::<i32>().map(|p| p.value(row).to_string()));
        return Err(format!(
            "row {row} has no embedded bytes (path {path:?}); images must be stored in the parquet"
        ));
    }
    match bytes.data_type() {
        DataType::Binary => Ok(bytes.as_binary::<i32>().value(row)),
        DataType::LargeBinary => Ok(bytes.as_binary::<i64>().value(row)),
        other => Err(format!("`bytes` holds {other}, expected binary")),
    }
}
