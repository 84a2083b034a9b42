//! Tensors written by `TensorWriter` read back as they went in, and the bytes are the ones the
//! `safetensors` crate's own writer (what every SKIL file was written with before) produces.

use std::collections::HashMap;

use half::{bf16, f16};
use safetensors::tensor::TensorView;
use skil_tensor_io::{Dtype, FloatTensor, FloatTensors, TensorFile, TensorIoError, TensorWriter};

fn le<T: Copy, const N: usize>(v: &[T], f: fn(T) -> [u8; N]) -> Vec<u8> {
    v.iter().flat_map(|&x| f(x)).collect()
}

#[test]
fn every_element_type_round_trips_with_metadata() {
    let mut w = TensorWriter::new();
    w.metadata("format", "test-1").metadata("b", "second");
    w.push("rgb", &[2, 3], &[1u8, 2, 3, 250, 251, 252]).unwrap();
    w.push("seg", &[3], &[0u16, 7, u16::MAX]).unwrap();
    w.push("pixels", &[2, 2], &[1u32, 2, 3, u32::MAX]).unwrap();
    w.push("depth", &[2], &[0.5f32, -1.0e-30]).unwrap();
    w.push("half", &[2], &[f16::from_f32(1.5), f16::from_f32(-2.0)])
        .unwrap();
    w.push("brain", &[1], &[bf16::from_f32(3.0)]).unwrap();
    let bytes = w.to_bytes().unwrap();
    assert_eq!(bytes, w.to_bytes().unwrap());

    let file = TensorFile::parse(&bytes).unwrap();
    assert_eq!(file.metadata("format"), Some("test-1"));
    assert_eq!(file.metadata("b"), Some("second"));
    assert_eq!(file.metadata("none"), None);
    assert_eq!(
        file.names(),
        ["brain", "depth", "half", "pixels", "rgb", "seg"]
    );
    assert_eq!(
        file.values::<u8>("rgb", &[2, 3]).unwrap(),
        [1, 2, 3, 250, 251, 252]
    );
    assert_eq!(file.values::<u16>("seg", &[3]).unwrap(), [0, 7, u16::MAX]);
    assert_eq!(
        file.values::<u32>("pixels", &[2, 2]).unwrap(),
        [1, 2, 3, u32::MAX]
    );
    assert_eq!(file.values::<f32>("depth", &[2]).unwrap(), [0.5, -1.0e-30]);
    // Half-precision floats widen exactly.
    assert_eq!(
        file.f32("half").unwrap(),
        FloatTensor {
            shape: vec![2],
            values: vec![1.5, -2.0]
        }
    );
    assert_eq!(file.f32("brain").unwrap().values, [3.0]);
    assert!(matches!(
        file.f32("rgb"),
        Err(TensorIoError::Dtype {
            dtype: Dtype::U8,
            ..
        })
    ));
}

#[test]
fn mismatches_name_the_tensor_and_both_layouts() {
    let mut w = TensorWriter::new();
    w.push("depth", &[2, 2], &[0f32; 4]).unwrap();
    let bytes = w.to_bytes().unwrap();
    let file = TensorFile::parse(&bytes).unwrap();
    let e = file.expect("depth", Dtype::F32, &[2, 3]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "tensor `depth` is F32 [2, 2], expected F32 [2, 3]"
    );
    let e = file.expect_rank("depth", Dtype::U32, 2).unwrap_err();
    assert_eq!(
        e.to_string(),
        "tensor `depth` is F32 [2, 2], expected U32 with 2 dimensions"
    );
    assert_eq!(
        file.view("rgb").unwrap_err().to_string(),
        "missing tensor `rgb`"
    );
    assert!(matches!(
        TensorFile::parse(b"not safetensors"),
        Err(TensorIoError::Format(_))
    ));
    // The writer refuses data that does not fill its shape, and a name given twice.
    let mut w = TensorWriter::new();
    assert!(matches!(
        w.push("x", &[3], &[1f32, 2.0]),
        Err(TensorIoError::Layout { .. })
    ));
    w.push("x", &[1], &[1f32]).unwrap();
    assert!(matches!(
        w.push("x", &[1], &[1f32]),
        Err(TensorIoError::Duplicate(_))
    ));
}

#[test]
fn bytes_equal_the_safetensors_crates_writer() {
    // The layout every SKIL file had when it was written with `safetensors::serialize` and one
    // metadata entry (episodes, references, descriptor caches, checkpoints).
    let rgb = [9u8; 12];
    let depth = le(&[0.25f32, 1.0, 2.0, 4.0], f32::to_le_bytes);
    let seg = le(&[1u16, 2, 3, 4], u16::to_le_bytes);
    let state = le(&[0.1f32, 0.2, 0.3], f32::to_le_bytes);
    let old = safetensors::serialize(
        vec![
            (
                "rgb",
                TensorView::new(Dtype::U8, vec![1, 2, 2, 3], &rgb).unwrap(),
            ),
            (
                "depth",
                TensorView::new(Dtype::F32, vec![1, 2, 2], &depth).unwrap(),
            ),
            (
                "seg",
                TensorView::new(Dtype::U16, vec![1, 2, 2], &seg).unwrap(),
            ),
            (
                "state",
                TensorView::new(Dtype::F32, vec![1, 3], &state).unwrap(),
            ),
        ],
        Some(HashMap::from([(
            "format".to_string(),
            "skil-episode-1".to_string(),
        )])),
    )
    .unwrap();
    let mut w = TensorWriter::new();
    w.metadata("format", "skil-episode-1");
    w.push("state", &[1, 3], &[0.1f32, 0.2, 0.3]).unwrap();
    w.push("seg", &[1, 2, 2], &[1u16, 2, 3, 4]).unwrap();
    w.push("rgb", &[1, 2, 2, 3], &rgb).unwrap();
    w.push("depth", &[1, 2, 2], &[0.25f32, 1.0, 2.0, 4.0])
        .unwrap();
    assert_eq!(w.to_bytes().unwrap(), old);
    // No metadata: no `__metadata__` entry, as the crate writes with `None`.
    let mut w = TensorWriter::new();
    w.push("rgb", &[1, 2, 2, 3], &rgb).unwrap();
    let old = safetensors::serialize(
        vec![(
            "rgb",
            TensorView::new(Dtype::U8, vec![1, 2, 2, 3], &rgb).unwrap(),
        )],
        None,
    )
    .unwrap();
    assert_eq!(w.to_bytes().unwrap(), old);
}

#[test]
fn several_metadata_entries_give_the_same_bytes_in_any_insertion_order() {
    let tensors = FloatTensors::from([
        (
            "b.weight".to_string(),
            FloatTensor {
                shape: vec![2, 1],
                values: vec![1.0, -2.0],
            },
        ),
        (
            "a\"q".to_string(),
            FloatTensor {
                shape: vec![3],
                values: vec![0.5, 0.25, 4.0],
            },
        ),
    ]);
    let mut one = TensorWriter::new();
    one.metadata("z", "last").metadata("format", "pt");
    one.push_f32_tensors("", &tensors).unwrap();
    let mut two = TensorWriter::new();
    two.push_f32_tensors("", &tensors).unwrap();
    two.metadata("format", "pt").metadata("z", "last");
    let bytes = one.to_bytes().unwrap();
    assert_eq!(bytes, two.to_bytes().unwrap());
    let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    assert_eq!(header_len % 8, 0);
    let header = std::str::from_utf8(&bytes[8..8 + header_len]).unwrap();
    assert!(
        header.starts_with(r#"{"__metadata__":{"format":"pt","z":"last"},"a\"q":{"dtype":"F32""#),
        "{header}"
    );
    let file = TensorFile::parse(&bytes).unwrap();
    assert_eq!(file.f32_with_prefix("").unwrap(), tensors);
    assert_eq!(file.f32_with_prefix("b.").unwrap().len(), 1);
}

#[test]
fn f16_widening_covers_normal_subnormal_and_special_values() {
    let bits = [0x3c00u16, 0xc000, 0x3555, 0x0001, 0x8000, 0x7c00, 0x7e00];
    let mut w = TensorWriter::new();
    w.push_bytes("h", Dtype::F16, &[7], le(&bits, u16::to_le_bytes))
        .unwrap();
    let bytes = w.to_bytes().unwrap();
    let v = TensorFile::parse(&bytes).unwrap().f32("h").unwrap().values;
    assert_eq!(v[..4], [1.0, -2.0, 0.333_251_95, 5.960_464_5e-8]);
    assert!(v[4] == 0.0 && v[4].is_sign_negative());
    assert!(v[5].is_infinite() && v[5] > 0.0);
    assert!(v[6].is_nan());
    // bf16 is the top half of an f32.
    let mut w = TensorWriter::new();
    w.push_bytes("b", Dtype::BF16, &[1], 0x4049u16.to_le_bytes().to_vec())
        .unwrap();
    let bytes = w.to_bytes().unwrap();
    let v = TensorFile::parse(&bytes).unwrap().f32("b").unwrap().values;
    assert_eq!(v, [f32::from_bits(0x4049_0000)]);
}
