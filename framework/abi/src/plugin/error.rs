//! The error a plugin returns ([`Error`], [`ErrorKind`]) and the checked readers of pointers
//! the host lends (`lent_slice`, `lent_ref`), which fail with it.

use std::fmt;

/// What kind of failure an [`Error`] is; decides the [`AbiStatus`](crate::AbiStatus) the host sees.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ErrorKind {
    /// The plugin could not do what was asked.
    Failed,
    /// Parameter `key` is invalid; the host reports it as `<section>.params.<key>`.
    Param {
        /// The key inside the plugin's `params` table.
        key: String,
    },
    /// The input data was malformed.
    InvalidInput,
}

/// An error returned by a plugin method. `From<String>` and `From<&str>` make
/// [`ErrorKind::Failed`] errors, so `Result<_, String>` code converts with `?`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    kind: ErrorKind,
    pub(super) message: String,
}

impl Error {
    /// A failure with `message`.
    pub fn new(message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::Failed,
            message: message.into(),
        }
    }

    /// An invalid parameter `key` (without the section prefix) with what was expected.
    pub fn param(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::Param { key: key.into() },
            message: message.into(),
        }
    }

    /// Malformed input data.
    pub fn invalid_input(message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::InvalidInput,
            message: message.into(),
        }
    }

    /// The kind of failure.
    pub fn kind(&self) -> &ErrorKind {
        &self.kind
    }

    /// The message, without the key of a parameter error.
    pub fn message(&self) -> &str {
        &self.message
    }

    pub(crate) fn into_parts(self) -> (ErrorKind, String) {
        (self.kind, self.message)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.kind {
            ErrorKind::Param { key } => write!(f, "`{key}`: {}", self.message),
            _ => f.write_str(&self.message),
        }
    }
}

impl std::error::Error for Error {}

impl From<String> for Error {
    fn from(message: String) -> Self {
        Self::new(message)
    }
}

impl From<&str> for Error {
    fn from(message: &str) -> Self {
        Self::new(message)
    }
}

/// Builds a slice from a pointer and length lent by the host, refusing null or misaligned
/// pointers instead of trusting them.
///
/// # Safety
/// If `ptr` is non-null and aligned it must point at `len` initialised values valid for `'a`.
pub(crate) unsafe fn lent_slice<'a, T>(
    ptr: *const T,
    len: usize,
    what: &str,
) -> Result<&'a [T], Error> {
    if len == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(Error::invalid_input(format!(
            "{what}: null pointer with length {len}"
        )));
    }
    if !ptr.is_aligned() {
        return Err(Error::invalid_input(format!("{what}: misaligned pointer")));
    }
    // SAFETY: non-null and aligned, checked above; `len` valid values by the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// Dereferences a struct pointer lent by the host.
///
/// # Safety
/// If non-null and aligned, `ptr` must point at a valid `T` for `'a`.
pub(crate) unsafe fn lent_ref<'a, T>(ptr: *const T, what: &str) -> Result<&'a T, Error> {
    if ptr.is_null() || !ptr.is_aligned() {
        return Err(Error::invalid_input(format!(
            "{what}: null or misaligned pointer"
        )));
    }
    // SAFETY: non-null and aligned, checked above; valid by the caller's contract.
    Ok(unsafe { &*ptr })
}
