//! A minimal ONNX reader: a protobuf wire-format decoder for the few fields of `ModelProto`,
//! `GraphProto`, `NodeProto` and `TensorProto` that the weight conversion needs.
//!
//! Field numbers follow `onnx/onnx.proto` (ONNX IR 7+). Tensor data is borrowed from the file
//! buffer; nothing is copied until a tensor is converted to `f32`. Unknown fields are skipped, so
//! newer files with extra fields still read.

use std::collections::HashMap;

/// What went wrong while reading an ONNX file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("ONNX decode error: {0}")]
pub struct OnnxError(pub String);

type Result<T> = std::result::Result<T, OnnxError>;

fn err(message: impl Into<String>) -> OnnxError {
    OnnxError(message.into())
}

/// One protobuf field value as it sits on the wire.
enum Wire<'a> {
    Varint(u64),
    Fixed64,
    Bytes(&'a [u8]),
    Fixed32(u32),
}

/// Reads the fields of one protobuf message in order.
struct Fields<'a> {
    buf: &'a [u8],
    pos: usize,
    what: &'static str,
}

impl<'a> Fields<'a> {
    fn new(buf: &'a [u8], what: &'static str) -> Self {
        Self { buf, pos: 0, what }
    }

    fn varint(&mut self) -> Result<u64> {
        let mut value = 0u64;
        for shift in (0..64).step_by(7) {
            let Some(&byte) = self.buf.get(self.pos) else {
                return Err(err(format!("{}: truncated varint", self.what)));
            };
            self.pos += 1;
            value |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                return Ok(value);
            }
        }
        Err(err(format!("{}: varint longer than 10 bytes", self.what)))
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| {
                err(format!(
                    "{}: field of {n} bytes runs past the end of its message",
                    self.what
                ))
            })?;
        let out = &self.buf[self.pos..end];
        self.pos = end;
        Ok(out)
    }

    /// The next `(field number, value)`, or `None` at the end of the message.
    fn next_field(&mut self) -> Result<Option<(u32, Wire<'a>)>> {
        if self.pos >= self.buf.len() {
            return Ok(None);
        }
        let key = self.varint()?;
        let field = (key >> 3) as u32;
        let value = match key & 7 {
            0 => Wire::Varint(self.varint()?),
            1 => {
                self.take(8)?;
                Wire::Fixed64
            }
            2 => {
                let n = self.varint()? as usize;
                Wire::Bytes(self.take(n)?)
            }
            5 => {
                let b = self.take(4)?;
                Wire::Fixed32(u32::from_le_bytes(
                    b.try_into().map_err(|_| err("fixed32"))?,
                ))
            }
            t => {
                return Err(err(format!(
                    "{}: unsupported wire type {t} (field {field})",
                    self.what
                )));
            }
        };
        Ok(Some((field, value)))
    }
}

fn string(bytes: &[u8], what: &str) -> Result<String> {
    std::str::from_utf8(bytes)
        .map(str::to_owned)
        .map_err(|_| err(format!("{what}: string is not UTF-8")))
}

/// Appends a repeated int64 field that may be packed (bytes) or not (one varint per entry).
fn push_i64s(value: Wire<'_>, out: &mut Vec<i64>, what: &'static str) -> Result<()> {
    match value {
        Wire::Varint(v) => out.push(v as i64),
        Wire::Bytes(b) => {
            let mut f = Fields::new(b, what);
            while f.pos < b.len() {
                out.push(f.varint()? as i64);
            }
        }
        _ => return Err(err(format!("{what}: int64 field with a wrong wire type"))),
    }
    Ok(())
}

/// ONNX `TensorProto.DataType.FLOAT`.
pub const FLOAT: i32 = 1;

/// An initializer or constant tensor (`TensorProto`), its data borrowed from the file.
#[derive(Debug, Clone, Default)]
pub struct Tensor<'a> {
    /// Name (`TensorProto.name`, field 8).
    pub name: String,
    /// Shape (`dims`, field 1).
    pub dims: Vec<i64>,
    /// Element type (`data_type`, field 2; 1 = float).
    pub data_type: i32,
    /// Little-endian packed data (`raw_data`, field 9), when the file stores it that way.
    pub raw_data: Option<&'a [u8]>,
    /// Packed `float_data` (field 4) as little-endian bytes, when the file stores it that way.
    pub float_data: Vec<f32>,
    /// Whether the data lives in an external file (`data_location`, field 14 = EXTERNAL).
    pub external: bool,
}

impl Tensor<'_> {
    fn decode<'a>(buf: &'a [u8]) -> Result<Tensor<'a>> {
        let mut t = Tensor::default();
        let mut f = Fields::new(buf, "TensorProto");
        while let Some((field, value)) = f.next_field()? {
            match (field, value) {
                (1, v) => push_i64s(v, &mut t.dims, "TensorProto.dims")?,
                (2, Wire::Varint(v)) => t.data_type = v as i32,
                (4, Wire::Bytes(b)) => t.float_data.extend(
                    b.chunks_exact(4)
                        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
                ),
                (4, Wire::Fixed32(v)) => t.float_data.push(f32::from_bits(v)),
                (8, Wire::Bytes(b)) => t.name = string(b, "TensorProto.name")?,
                (9, Wire::Bytes(b)) => t.raw_data = Some(b),
                (14, Wire::Varint(v)) => t.external = v == 1,
                _ => {}
            }
        }
        Ok(t)
    }

    /// The number of elements the shape describes.
    pub fn numel(&self) -> usize {
        self.dims.iter().map(|&d| d.max(0) as usize).product()
    }

    /// The shape as `usize`s.
    pub fn shape(&self) -> Vec<usize> {
        self.dims.iter().map(|&d| d.max(0) as usize).collect()
    }

    /// The values as `f32`, checking the type and the element count against the shape.
    pub fn to_f32(&self) -> Result<Vec<f32>> {
        if self.data_type != FLOAT {
            return Err(err(format!(
                "tensor `{}` has ONNX data type {} (expected 1 = float)",
                self.name, self.data_type
            )));
        }
        if self.external {
            return Err(err(format!(
                "tensor `{}` stores its data in an external file, which is not supported",
                self.name
            )));
        }
        let n = self.numel();
        let values = match self.raw_data {
            Some(raw) => {
                if raw.len() != n * 4 {
                    return Err(err(format!(
                        "tensor `{}`: raw_data has {} bytes, shape {:?} needs {}",
                        self.name,
                        raw.len(),
                        self.dims,
                        n * 4
                    )));
                }
                raw.chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect()
            }
            None => {
                if self.float_data.len() != n {
                    return Err(err(format!(
                        "tensor `{}`: {} float values, shape {:?} needs {n}",
                        self.name,
                        self.float_data.len(),
                        self.dims
                    )));
                }
                self.float_data.clone()
            }
        };
        Ok(values)
    }
}

/// One graph node (`NodeProto`); attributes are not decoded.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Node {
    /// Node name (field 3), e.g. `/backbone/encoder/layer.0/mlp/fc1/MatMul`.
    pub name: String,
    /// Operator (field 4), e.g. `MatMul`.
    pub op_type: String,
    /// Input value names (field 1); an empty name is an omitted optional input.
    pub inputs: Vec<String>,
    /// Output value names (field 2).
    pub outputs: Vec<String>,
}

impl Node {
    fn decode(buf: &[u8]) -> Result<Node> {
        let mut n = Node::default();
        let mut f = Fields::new(buf, "NodeProto");
        while let Some((field, value)) = f.next_field()? {
            match (field, value) {
                (1, Wire::Bytes(b)) => n.inputs.push(string(b, "NodeProto.input")?),
                (2, Wire::Bytes(b)) => n.outputs.push(string(b, "NodeProto.output")?),
                (3, Wire::Bytes(b)) => n.name = string(b, "NodeProto.name")?,
                (4, Wire::Bytes(b)) => n.op_type = string(b, "NodeProto.op_type")?,
                _ => {}
            }
        }
        Ok(n)
    }
}

/// The parts of a model's graph the converter walks: nodes in file order and initializers by
/// name.
#[derive(Debug, Default)]
pub struct Graph<'a> {
    /// Nodes in topological (file) order.
    pub nodes: Vec<Node>,
    /// Initializers by name.
    pub initializers: HashMap<String, Tensor<'a>>,
}

impl<'a> Graph<'a> {
    /// Decodes a serialised `ModelProto` and returns its main graph.
    pub fn from_model_bytes(bytes: &'a [u8]) -> Result<Self> {
        let mut f = Fields::new(bytes, "ModelProto");
        let mut graph = None;
        while let Some((field, value)) = f.next_field()? {
            if let (7, Wire::Bytes(b)) = (field, value) {
                graph = Some(b);
            }
        }
        let graph = graph.ok_or_else(|| err("ModelProto has no graph (field 7)"))?;
        Self::decode(graph)
    }

    fn decode(buf: &'a [u8]) -> Result<Self> {
        let mut g = Graph::default();
        let mut f = Fields::new(buf, "GraphProto");
        while let Some((field, value)) = f.next_field()? {
            match (field, value) {
                (1, Wire::Bytes(b)) => g.nodes.push(Node::decode(b)?),
                (5, Wire::Bytes(b)) => {
                    let t = Tensor::decode(b)?;
                    g.initializers.insert(t.name.clone(), t);
                }
                _ => {}
            }
        }
        Ok(g)
    }

    /// The node that produces value `name`, if any.
    pub fn producer(&self, name: &str) -> Option<&Node> {
        self.nodes
            .iter()
            .find(|n| n.outputs.iter().any(|o| o == name))
    }

    /// The nodes that read value `name`.
    pub fn consumers<'g>(&'g self, name: &'g str) -> impl Iterator<Item = &'g Node> + 'g {
        self.nodes
            .iter()
            .filter(move |n| n.inputs.iter().any(|i| i == name))
    }
}

/// Protobuf encoding helpers, the inverse of the decoder, for hand-built test models.
#[cfg(test)]
pub(crate) mod encode {
    /// Appends `v` as a varint.
    pub(crate) fn varint(mut v: u64, out: &mut Vec<u8>) {
        loop {
            let b = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                out.push(b);
                return;
            }
            out.push(b | 0x80);
        }
    }
    /// Appends a length-delimited field.
    pub(crate) fn bytes_field(field: u32, data: &[u8], out: &mut Vec<u8>) {
        varint(u64::from(field << 3 | 2), out);
        varint(data.len() as u64, out);
        out.extend_from_slice(data);
    }
    /// Appends a varint field.
    pub(crate) fn varint_field(field: u32, v: u64, out: &mut Vec<u8>) {
        varint(u64::from(field << 3), out);
        varint(v, out);
    }
}

#[cfg(test)]
mod tests {
    use super::encode::*;
    use super::*;

    #[test]
    fn decodes_a_hand_built_model() {
        // Initializer "w", dims [2, 3] (unpacked), float raw_data.
        let mut tensor = Vec::new();
        varint_field(1, 2, &mut tensor);
        varint_field(1, 3, &mut tensor);
        varint_field(2, 1, &mut tensor);
        bytes_field(8, b"w", &mut tensor);
        let raw: Vec<u8> = (0..6).flat_map(|i| (i as f32).to_le_bytes()).collect();
        bytes_field(9, &raw, &mut tensor);
        // Initializer "b", packed dims [3], float_data packed.
        let mut bias = Vec::new();
        let mut dims = Vec::new();
        varint(3, &mut dims);
        bytes_field(1, &dims, &mut bias);
        varint_field(2, 1, &mut bias);
        let floats: Vec<u8> = [1.5f32, -2.0, 0.25]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        bytes_field(4, &floats, &mut bias);
        bytes_field(8, b"b", &mut bias);
        // Node x·w.
        let mut node = Vec::new();
        bytes_field(1, b"x", &mut node);
        bytes_field(1, b"w", &mut node);
        bytes_field(2, b"y", &mut node);
        bytes_field(3, b"/fc/MatMul", &mut node);
        bytes_field(4, b"MatMul", &mut node);
        varint_field(99, 7, &mut node); // an unknown field is skipped
        let mut graph = Vec::new();
        bytes_field(1, &node, &mut graph);
        bytes_field(5, &tensor, &mut graph);
        bytes_field(5, &bias, &mut graph);
        let mut model = Vec::new();
        varint_field(1, 7, &mut model); // ir_version
        bytes_field(7, &graph, &mut model);

        let g = Graph::from_model_bytes(&model).unwrap();
        assert_eq!(g.nodes.len(), 1);
        assert_eq!(g.nodes[0].op_type, "MatMul");
        assert_eq!(g.nodes[0].inputs, ["x", "w"]);
        assert_eq!(g.producer("y").unwrap().name, "/fc/MatMul");
        assert_eq!(g.consumers("w").count(), 1);
        let w = &g.initializers["w"];
        assert_eq!(w.shape(), [2, 3]);
        assert_eq!(w.to_f32().unwrap(), [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(g.initializers["b"].to_f32().unwrap(), [1.5, -2.0, 0.25]);
    }

    #[test]
    fn truncated_input_is_an_error_not_a_panic() {
        let mut graph = Vec::new();
        bytes_field(1, b"\x0a\x05ab", &mut graph); // node whose input claims 5 bytes
        let mut model = Vec::new();
        bytes_field(7, &graph, &mut model);
        let e = Graph::from_model_bytes(&model).unwrap_err();
        assert!(e.0.contains("runs past the end"), "{e}");
        assert!(Graph::from_model_bytes(&[0x3a, 0xff]).is_err());
        assert!(Graph::from_model_bytes(&[]).is_err());
    }
}
