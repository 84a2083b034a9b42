//! Parameters by name: listing, exporting and loading a module's float parameters.
//!
//! A parameter's name is its burn module path joined by dots: struct fields by their field
//! names, `Vec` elements by index, `Option`s transparently (`down_modules.0.res_1.block_1.conv.weight`).
//! Values use PyTorch's layouts, so weights exported from a PyTorch model with the same names load
//! as they are: burn's [`Linear`](burn::nn::Linear) stores `[in, out]` and PyTorch `[out, in]`, so
//! every `weight` of a `Linear` is transposed on the way in and out; every other tensor (Conv1d
//! `[out, in, k]`, ConvTranspose1d `[in, out, k]`, norms, biases) has the same layout in both.

use std::collections::{BTreeMap, BTreeSet};

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::{Tensor, TensorData};
use safetensors::{Dtype, SafeTensors};

use crate::NnError;

/// One tensor's shape and row-major values.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedTensor {
    /// Shape, in PyTorch layout.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub values: Vec<f32>,
}

/// Tensors by parameter name.
pub type NamedTensors = BTreeMap<String, NamedTensor>;

/// Tracks the module path while a visitor or mapper walks a module.
#[derive(Default)]
struct Path {
    names: Vec<String>,
    containers: Vec<String>,
}

impl Path {
    fn enter(&mut self, name: &str, container: &str) {
        self.names.push(name.to_string());
        self.containers.push(container.to_string());
    }

    fn exit(&mut self) {
        self.names.pop();
        self.containers.pop();
    }

    fn name(&self) -> String {
        self.names.join(".")
    }

    /// Whether the current parameter is the `weight` of a burn `Linear` (stored `[in, out]`).
    fn is_linear_weight(&self) -> bool {
        self.names.last().is_some_and(|n| n == "weight")
            && self.containers.last().is_some_and(|c| c == "Struct:Linear")
    }
}

/// Swaps the two axes of a row-major `[rows, cols]` matrix.
fn transpose(values: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut out = vec![0.0; values.len()];
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = values[r * cols + c];
        }
    }
    out
}

struct Lister {
    path: Path,
    out: Vec<(String, Vec<usize>)>,
}

impl ModuleVisitor for Lister {
    fn enter_module(&mut self, name: &str, container_type: &str) {
        self.path.enter(name, container_type);
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.exit();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let mut shape = param.lazy_shape().to_vec();
        if self.path.is_linear_weight() {
            shape.reverse();
        }
        self.out.push((self.path.name(), shape));
    }
}

/// Every float parameter of `module` in visiting order, with its shape in PyTorch layout.
pub fn param_names<M: Module>(module: &M) -> Vec<(String, Vec<usize>)> {
    let mut lister = Lister {
        path: Path::default(),
        out: Vec::new(),
    };
    module.visit(&mut lister);
    lister.out
}

struct Exporter {
    path: Path,
    out: NamedTensors,
    error: Option<NnError>,
}

impl ModuleVisitor for Exporter {
    fn enter_module(&mut self, name: &str, container_type: &str) {
        self.path.enter(name, container_type);
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.exit();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if self.error.is_some() {
            return;
        }
        let tensor = param.val();
        let mut shape = tensor.dims().to_vec();
        match tensor.try_into_vec_as::<f32>() {
            Ok(mut values) => {
                if self.path.is_linear_weight() {
                    values = transpose(&values, shape[0], shape[1]);
                    shape.reverse();
                }
                self.out
                    .insert(self.path.name(), NamedTensor { shape, values });
            }
            Err(e) => {
                self.error = Some(NnError::Data(format!(
                    "cannot read parameter `{}`: {e:?}",
                    self.path.name()
                )))
            }
        }
    }
}

/// Every float parameter of `module` by name, in PyTorch layout (copied to the host).
pub fn export_params<M: Module>(module: &M) -> Result<NamedTensors, NnError> {
    let mut exporter = Exporter {
        path: Path::default(),
        out: NamedTensors::new(),
        error: None,
    };
    module.visit(&mut exporter);
    match exporter.error {
        Some(e) => Err(e),
        None => Ok(exporter.out),
    }
}

struct Loader<'a> {
    path: Path,
    tensors: &'a NamedTensors,
    used: BTreeSet<String>,
    error: Option<NnError>,
}

impl ModuleMapper for Loader<'_> {
    fn enter_module(&mut self, name: &str, container_type: &str) {
        self.path.enter(name, container_type);
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.exit();
    }

    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        if self.error.is_some() {
            return param;
        }
        let name = self.path.name();
        let dims: [usize; D] = param.lazy_shape().dims();
        let linear = self.path.is_linear_weight() && D == 2;
        let mut expected = dims.to_vec();
        if linear {
            expected.reverse();
        }
        let Some(given) = self.tensors.get(&name) else {
            self.error = Some(NnError::MissingParam { name, expected });
            return param;
        };
        let count: usize = given.shape.iter().product();
        if given.shape != expected || given.values.len() != count {
            self.error = Some(NnError::ParamShape {
                name,
                expected,
                actual: given.shape.clone(),
            });
            return param;
        }
        let values = if linear {
            transpose(&given.values, expected[0], expected[1])
        } else {
            given.values.clone()
        };
        self.used.insert(name);
        param.map(|old| {
            let device = old.device();
            let require_grad = old.is_require_grad();
            Tensor::from_data(TensorData::new(values, dims), &device).set_require_grad(require_grad)
        })
    }
}

/// `module` with every float parameter replaced by the tensor of the same name in `tensors`
/// (PyTorch layout, see the [module docs](self)), on the parameter's device.
///
/// Fails, naming the parameter and both shapes, when a parameter is missing or has another
/// shape, and when `tensors` holds names the module has no parameter for.
pub fn load_params<M: Module>(module: M, tensors: &NamedTensors) -> Result<M, NnError> {
    let mut loader = Loader {
        path: Path::default(),
        tensors,
        used: BTreeSet::new(),
        error: None,
    };
    let module = module.map(&mut loader);
    if let Some(e) = loader.error {
        return Err(e);
    }
    let unused: Vec<String> = tensors
        .keys()
        .filter(|k| !loader.used.contains(*k))
        .cloned()
        .collect();
    if !unused.is_empty() {
        return Err(NnError::UnexpectedParams { names: unused });
    }
    Ok(module)
}

/// The tensors of a safetensors file whose names start with `prefix`, the prefix stripped
/// (`prefix` `""` takes every tensor). F32, F16 and BF16 are read as f32.
pub fn read_safetensors(bytes: &[u8], prefix: &str) -> Result<NamedTensors, NnError> {
    let file = SafeTensors::deserialize(bytes).map_err(|e| NnError::Format(e.to_string()))?;
    let mut out = NamedTensors::new();
    for (name, view) in file.tensors() {
        let Some(short) = name.strip_prefix(prefix) else {
            continue;
        };
        let data = view.data();
        let values: Vec<f32> = match view.dtype() {
            Dtype::F32 => data
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
            Dtype::BF16 => data
                .chunks_exact(2)
                .map(|c| f32::from_bits(u32::from(u16::from_le_bytes([c[0], c[1]])) << 16))
                .collect(),
            Dtype::F16 => data
                .chunks_exact(2)
                .map(|c| f16_to_f32(u16::from_le_bytes([c[0], c[1]])))
                .collect(),
            other => {
                return Err(NnError::Format(format!(
                    "tensor `{name}` has dtype {other:?} (supported: F32, F16, BF16)"
                )));
            }
        };
        out.insert(
            short.to_string(),
            NamedTensor {
                shape: view.shape().to_vec(),
                values,
            },
        );
    }
    Ok(out)
}

fn f16_to_f32(bits: u16) -> f32 {
    let sign = u32::from(bits >> 15) << 31;
    let exp = u32::from((bits >> 10) & 0x1f);
    let frac = u32::from(bits & 0x3ff);
    let out = match (exp, frac) {
        (0, 0) => sign,
        (0, _) => {
            let mut e = 127 - 15 + 1;
            let mut f = frac;
            while f & 0x400 == 0 {
                f <<= 1;
                e -= 1;
            }
            sign | (e << 23) | ((f & 0x3ff) << 13)
        }
        (0x1f, _) => sign | 0x7f80_0000 | (frac << 13),
        _ => sign | ((exp + 127 - 15) << 23) | (frac << 13),
    };
    f32::from_bits(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::LinearConfig;
    use burn::tensor::Device;

    #[test]
    fn linear_round_trip_transposes() {
        let device = Device::flex();
        let lin = LinearConfig::new(3, 2).init(&device);
        let names = param_names(&lin);
        assert_eq!(
            names,
            vec![("weight".into(), vec![2, 3]), ("bias".into(), vec![2])]
        );
        let mut t = NamedTensors::new();
        t.insert(
            "weight".into(),
            NamedTensor {
                shape: vec![2, 3],
                values: vec![1., 2., 3., 4., 5., 6.],
            },
        );
        t.insert(
            "bias".into(),
            NamedTensor {
                shape: vec![2],
                values: vec![0.5, -0.5],
            },
        );
        let lin = load_params(lin, &t).expect("load");
        // burn layout [in, out]: W^T.
        let w = lin.weight.val().try_into_vec_as::<f32>().expect("read");
        assert_eq!(w, vec![1., 4., 2., 5., 3., 6.]);
        assert_eq!(export_params(&lin).expect("export"), t);

        let mut bad = t.clone();
        bad.get_mut("weight").expect("weight").shape = vec![3, 2];
        let err = load_params(lin.clone(), &bad).expect_err("shape");
        assert!(err.to_string().contains("[3, 2]"), "{err}");
        let mut extra = t.clone();
        extra.insert("other".into(), t["bias"].clone());
        assert!(matches!(
            load_params(lin, &extra),
            Err(NnError::UnexpectedParams { .. })
        ));
    }
}
