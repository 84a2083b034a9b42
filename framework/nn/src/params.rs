//! Parameters by name: listing, exporting and loading a module's float parameters.
//!
//! A parameter's name is its burn module path joined by dots: struct fields by their field
//! names, `Vec` elements by index, `Option`s transparently (`down_modules.0.res_1.block_1.conv.weight`).
//! Values use PyTorch's layouts, so weights exported from a PyTorch model with the same names load
//! as they are: burn's [`Linear`](burn::nn::Linear) stores `[in, out]` and PyTorch `[out, in]`, so
//! every `weight` of a `Linear` is transposed on the way in and out; every other tensor (Conv1d
//! `[out, in, k]`, ConvTranspose1d `[in, out, k]`, norms, biases) has the same layout in both.

use std::collections::BTreeSet;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::tensor::{Tensor, TensorData};
use skil_tensor_io::TensorFile;

use crate::NnError;

/// One tensor's shape and row-major values (skil-tensor-io's float tensor).
pub use skil_tensor_io::FloatTensor as NamedTensor;
/// Tensors by parameter name.
pub use skil_tensor_io::FloatTensors as NamedTensors;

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

/// A float parameter the loader asks a source for.
#[derive(Debug, Clone, Copy)]
pub struct ParamSlot<'a> {
    /// The module path, one entry per level (field names, `Vec` indices, enum variant names).
    pub names: &'a [String],
    /// burn's container type of each level (`Struct:LayerNorm`, `Enum:Ffn`, `Vec`, ...).
    pub containers: &'a [String],
    /// The shape the parameter needs, in PyTorch layout.
    pub shape: &'a [usize],
}

impl ParamSlot<'_> {
    /// The parameter's name: its module path joined by dots.
    pub fn name(&self) -> String {
        self.names.join(".")
    }
}

struct Loader<F, E> {
    path: Path,
    source: F,
    error: Option<E>,
}

impl<F, E> ModuleMapper for Loader<F, E>
where
    F: FnMut(&ParamSlot<'_>) -> Result<Vec<f32>, E>,
    E: From<NnError>,
{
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
        let dims: [usize; D] = param.lazy_shape().dims();
        let linear = self.path.is_linear_weight() && D == 2;
        let mut expected = dims.to_vec();
        if linear {
            expected.reverse();
        }
        let slot = ParamSlot {
            names: &self.path.names,
            containers: &self.path.containers,
            shape: &expected,
        };
        let given = match (self.source)(&slot) {
            Ok(values) => values,
            Err(e) => {
                self.error = Some(e);
                return param;
            }
        };
        if given.len() != expected.iter().product::<usize>() {
            self.error = Some(E::from(NnError::Data(format!(
                "{} values for parameter `{}` of shape {expected:?}",
                given.len(),
                slot.name()
            ))));
            return param;
        }
        let values = if linear {
            transpose(&given, expected[0], expected[1])
        } else {
            given
        };
        param.map(|old| {
            let device = old.device();
            let require_grad = old.is_require_grad();
            Tensor::from_data(TensorData::new(values, dims), &device).set_require_grad(require_grad)
        })
    }
}

/// `module` with every float parameter replaced by the values `source` gives for it, in
/// PyTorch layout (see the [module docs](self)), on the parameter's device.
///
/// `source` is asked once per parameter, in visiting order, and must give exactly as many
/// values as the slot's shape holds; the first error it returns ends the load. This is how a
/// checkpoint whose names differ from the module's paths loads: the source maps each slot to
/// the file's name for it.
pub fn load_params_from<M, F, E>(module: M, source: F) -> Result<M, E>
where
    M: Module,
    F: FnMut(&ParamSlot<'_>) -> Result<Vec<f32>, E>,
    E: From<NnError>,
{
    let mut loader = Loader {
        path: Path::default(),
        source,
        error: None,
    };
    let module = module.map(&mut loader);
    match loader.error {
        Some(e) => Err(e),
        None => Ok(module),
    }
}

/// `module` with every float parameter replaced by the tensor of the same name in `tensors`
/// (PyTorch layout, see the [module docs](self)), on the parameter's device.
///
/// Fails, naming the parameter and both shapes, when a parameter is missing or has another
/// shape, and when `tensors` holds names the module has no parameter for.
pub fn load_params<M: Module>(module: M, tensors: &NamedTensors) -> Result<M, NnError> {
    let mut used = BTreeSet::new();
    let module = load_params_from(module, |slot: &ParamSlot<'_>| {
        let name = slot.name();
        let Some(given) = tensors.get(&name) else {
            return Err(NnError::MissingParam {
                name,
                expected: slot.shape.to_vec(),
            });
        };
        if given.shape != slot.shape || given.values.len() != slot.shape.iter().product::<usize>() {
            return Err(NnError::ParamShape {
                name,
                expected: slot.shape.to_vec(),
                actual: given.shape.clone(),
            });
        }
        let values = given.values.clone();
        used.insert(name);
        Ok(values)
    })?;
    let unused: Vec<String> = tensors
        .keys()
        .filter(|k| !used.contains(*k))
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
    TensorFile::parse(bytes)
        .and_then(|file| file.f32_with_prefix(prefix))
        .map_err(|e| NnError::Format(e.to_string()))
}

struct Materialize;

impl ModuleVisitor for Materialize {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let _ = param.val();
    }
}

/// Gives every lazily initialised parameter of `module` its value now, so that the values come
/// from the generator's state at this call (under [`init_lock`](crate::init_lock), after seeding)
/// rather than at first use.
pub fn materialize<M: Module>(module: &M) {
    module.visit(&mut Materialize);
}

struct SequentialIds {
    next: u64,
}

impl ModuleMapper for SequentialIds {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (_, value, mapper) = param.consume();
        self.next += 1;
        Param::from_mapped_value(ParamId::from(self.next), value, mapper)
    }
}

/// The same module with parameter ids 1, 2, … in visiting order, so that an optimiser state
/// saved with one instance of a network applies to another (burn keys optimiser state by
/// parameter id).
pub fn with_sequential_ids<M: Module>(module: M) -> M {
    module.map(&mut SequentialIds { next: 0 })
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
