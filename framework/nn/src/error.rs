//! The crate's error type.

/// Why a `skil-nn` call failed. Shape errors name the tensor, the shape that was expected and
/// the shape that was given.
#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// An input tensor has the wrong shape.
    #[error("{what}: expected shape {expected}, got {actual:?}")]
    Shape {
        /// Which input.
        what: String,
        /// The expected shape, with symbolic sizes where they are free (`[B, T, 7]`).
        expected: String,
        /// The shape that was given.
        actual: Vec<usize>,
    },
    /// A configuration is invalid (the message says which field and why).
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A parameter the module needs is not among the given tensors.
    #[error("parameter `{name}` (shape {expected:?}) is missing from the given tensors")]
    MissingParam {
        /// The module path of the parameter.
        name: String,
        /// The shape the module needs (in the tensors' layout).
        expected: Vec<usize>,
    },
    /// A given tensor has another shape than the module's parameter.
    #[error("parameter `{name}` has shape {actual:?} but the module needs {expected:?}")]
    ParamShape {
        /// The module path of the parameter.
        name: String,
        /// The shape the module needs (in the tensors' layout).
        expected: Vec<usize>,
        /// The given shape.
        actual: Vec<usize>,
    },
    /// Given tensors have names the module has no parameter for.
    #[error("tensors {names:?} match no parameter of the module")]
    UnexpectedParams {
        /// The unused names.
        names: Vec<String>,
    },
    /// A tensor file could not be parsed.
    #[error("invalid tensor file: {0}")]
    Format(String),
    /// Tensor values could not be read back from the device or have the wrong element type.
    #[error("tensor data: {0}")]
    Data(String),
    /// Two modules or states that must match do not (EMA of another architecture, …).
    #[error("mismatch: {0}")]
    Mismatch(String),
}

/// One axis of an expected shape: its symbol (`"B"`) and, when it is fixed, its size.
pub(crate) type Axis<'a> = (&'a str, Option<usize>);

/// `Err(NnError::Shape)` unless `actual` matches `expected` (a `None` size matches any size).
pub(crate) fn check_shape(what: &str, actual: &[usize], expected: &[Axis]) -> Result<(), NnError> {
    let ok = actual.len() == expected.len()
        && actual
            .iter()
            .zip(expected)
            .all(|(a, (_, e))| e.is_none_or(|e| e == *a));
    if ok {
        Ok(())
    } else {
        Err(shape_error(what, actual, expected))
    }
}

/// The [`NnError::Shape`] for `actual` against `expected`: fixed sizes print as numbers, free
/// ones as their symbol (`[B, 16, 7]`).
pub(crate) fn shape_error(what: &str, actual: &[usize], expected: &[Axis]) -> NnError {
    let parts: Vec<String> = expected
        .iter()
        .map(|(name, size)| match size {
            Some(n) => n.to_string(),
            None => (*name).to_string(),
        })
        .collect();
    NnError::Shape {
        what: what.to_string(),
        expected: format!("[{}]", parts.join(", ")),
        actual: actual.to_vec(),
    }
}
