//! The host side: opening a plugin library, checking its declaration, and calling its vtables
//! through safe wrappers that copy every plugin-owned result into host memory and free the
//! plugin's buffers with the plugin's own `free_*` functions.
//!
//! [`Library::open`] needs the `host` feature (it uses libloading); everything else works on an
//! in-process declaration too ([`Library::from_declaration`]), which is how this crate tests the
//! whole boundary without building a shared library.

use core::ffi::c_void;
use std::fmt;
use std::path::{Path, PathBuf};
use std::ptr::NonNull;

use crate::types::{
    AbiActionChunk, AbiError, AbiExtractorInfo, AbiF32Buf, AbiFeatureShape, AbiFeatureView,
    AbiFeatures, AbiImage, AbiMask, AbiObsWindow, AbiParam, AbiParamDoc, AbiParamKind, AbiParams,
    AbiPixel, AbiPixelBuf, AbiPolicyInfo, AbiStatus, AbiStr, AbiString, DeclarationHeader,
    FeatureExtractorVTable, KeypointProposerVTable, PluginDeclaration, PolicyVTable,
};
use crate::{ABI_VERSION, DECLARATION_SYMBOL, LAYOUT_HASH};

mod env;
mod robot;

pub use env::{BackendInstance, EnvironmentFactory, EnvironmentInstance};
pub use robot::{FingerInfo, RobotBody, RobotFactory, RobotInstance};

/// Why a library could not be loaded. `Display` names the file first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LoadError {
    /// The dynamic loader could not open the file.
    Open {
        /// The library path.
        path: PathBuf,
        /// The loader's message.
        message: String,
    },
    /// The library has no [`DECLARATION_SYMBOL`].
    MissingSymbol {
        /// The library path.
        path: PathBuf,
        /// The symbol that was looked up.
        symbol: &'static str,
        /// The loader's message.
        message: String,
    },
    /// The plugin was built for another ABI version.
    AbiVersion {
        /// The library path.
        path: PathBuf,
        /// The plugin's ABI version.
        plugin: u32,
        /// The host's ABI version ([`ABI_VERSION`]).
        host: u32,
    },
    /// Same ABI version but different type layouts (the two sides compiled different skil-abi
    /// sources).
    LayoutHash {
        /// The library path.
        path: PathBuf,
        /// The plugin's layout hash.
        plugin: u64,
        /// The host's layout hash ([`LAYOUT_HASH`]).
        host: u64,
    },
    /// The declaration is unusable (null pointer).
    Invalid {
        /// The library path.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
}

impl LoadError {
    /// The library path.
    pub fn path(&self) -> &Path {
        match self {
            Self::Open { path, .. }
            | Self::MissingSymbol { path, .. }
            | Self::AbiVersion { path, .. }
            | Self::LayoutHash { path, .. }
            | Self::Invalid { path, .. } => path,
        }
    }

    /// What went wrong, without the path (for callers that print the path themselves).
    pub fn reason(&self) -> String {
        match self {
            Self::Open { message, .. } => format!("cannot open the library: {message}"),
            Self::MissingSymbol {
                symbol, message, ..
            } => format!(
                "missing symbol `{symbol}`: not a SKIL plugin (a plugin exports it with \
                 `skil_abi::export_plugin!`) ({message})"
            ),
            Self::AbiVersion { plugin, host, .. } => format!(
                "plugin ABI version {plugin} does not match the host's ABI version {host}; \
                 rebuild the plugin against the host's skil-abi"
            ),
            Self::LayoutHash { plugin, host, .. } => format!(
                "plugin ABI layout hash {plugin:#018x} does not match the host's {host:#018x} \
                 (both ABI version {ABI_VERSION}); rebuild the plugin against the host's skil-abi"
            ),
            Self::Invalid { message, .. } => message.clone(),
        }
    }
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path().display(), self.reason())
    }
}

impl std::error::Error for LoadError {}

/// The dynamic loader's own reason for `error` (libloading's message is only "dlopen failed";
/// the system's text is its source), without the path the loader puts in front, which
/// [`LoadError`] prints already.
#[cfg(feature = "host")]
fn loader_reason(error: &libloading::Error, path: &Path, target: &Path) -> String {
    use std::error::Error as _;
    let mut parts = vec![error.to_string()];
    let mut source = error.source();
    while let Some(e) = source {
        parts.push(e.to_string());
        source = e.source();
    }
    // The innermost text is the system's; the outer ones only say which call failed.
    let reason = parts.last().cloned().unwrap_or_default();
    let reason = [target, path]
        .iter()
        .find_map(|p| reason.strip_prefix(&format!("{}: ", p.display())))
        .unwrap_or(&reason)
        .to_string();
    if parts.len() > 1 {
        format!("{reason} ({})", parts[0])
    } else {
        reason
    }
}

/// What kind of failure a [`CallError`] is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CallErrorKind {
    /// The plugin returned an error.
    Failed,
    /// A parameter was invalid.
    Param {
        /// The key inside the plugin's `params` table.
        key: String,
    },
    /// The plugin refused the host's input as malformed.
    InvalidInput,
    /// The plugin panicked; the panic was caught at the boundary.
    Panicked,
    /// The plugin broke the ABI contract (unknown status, null instance, malformed buffer).
    Protocol,
}

/// An error from a call into a plugin.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CallError {
    /// What kind of failure.
    pub kind: CallErrorKind,
    /// The plugin's message (for panics, the panic message).
    pub message: String,
}

impl CallError {
    fn protocol(message: impl Into<String>) -> Self {
        Self {
            kind: CallErrorKind::Protocol,
            message: message.into(),
        }
    }
}

impl fmt::Display for CallError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.kind {
            CallErrorKind::Panicked => write!(f, "panicked: {}", self.message),
            CallErrorKind::Param { key } => write!(f, "`{key}`: {}", self.message),
            CallErrorKind::Protocol => write!(f, "broke the plugin ABI: {}", self.message),
            CallErrorKind::Failed | CallErrorKind::InvalidInput => f.write_str(&self.message),
        }
    }
}

impl std::error::Error for CallError {}

/// A static slice of the plugin (declaration data); empty when null or misaligned.
///
/// # Safety
/// If non-null and aligned, `ptr` must point at `len` values that live forever.
unsafe fn static_slice<T>(ptr: *const T, len: usize) -> &'static [T] {
    if len == 0 || ptr.is_null() || !ptr.is_aligned() {
        return &[];
    }
    // SAFETY: non-null and aligned; `len` values forever by the contract.
    unsafe { std::slice::from_raw_parts(ptr, len) }
}

/// A static string of the plugin.
///
/// # Safety
/// As for [`static_slice`].
unsafe fn static_str(s: &AbiStr) -> String {
    // SAFETY: forwarded contract.
    String::from_utf8_lossy(unsafe { static_slice(s.ptr, s.len) }).into_owned()
}

/// Copies a plugin-owned string and frees it with the plugin's `free_string`.
///
/// # Safety
/// `s` must be empty or a string this plugin allocated and has not freed.
unsafe fn take_string(decl: &PluginDeclaration, s: AbiString) -> String {
    let text = if s.ptr.is_null() || s.len == 0 {
        String::new()
    } else {
        // SAFETY: a live plugin allocation of `len` bytes (contract).
        let bytes = unsafe { std::slice::from_raw_parts(s.ptr, s.len) };
        String::from_utf8_lossy(bytes).into_owned()
    };
    // SAFETY: giving the allocation back to the library that made it, once.
    unsafe { (decl.free_string)(s) };
    text
}

/// Copies a plugin-owned buffer (checking it) and frees it with `free`.
///
/// # Safety
/// `ptr`/`len` must be empty or a buffer this plugin allocated; `free` releases it once.
unsafe fn take_buf<T: Copy>(
    ptr: *mut T,
    len: usize,
    what: &str,
    free: impl FnOnce(),
) -> Result<Vec<T>, CallError> {
    let copied = if len == 0 {
        Ok(Vec::new())
    } else if ptr.is_null() || !ptr.is_aligned() {
        Err(CallError::protocol(format!(
            "{what}: null or misaligned buffer of length {len}"
        )))
    } else {
        // SAFETY: a live plugin allocation of `len` values (contract), checked non-null and
        // aligned above.
        Ok(unsafe { std::slice::from_raw_parts(ptr, len) }.to_vec())
    };
    free();
    copied
}

/// # Safety
/// As for [`take_buf`], for a buffer of this plugin's `free_f32`.
unsafe fn take_f32(
    decl: &PluginDeclaration,
    buf: AbiF32Buf,
    what: &str,
) -> Result<Vec<f32>, CallError> {
    let (ptr, len) = (buf.ptr, buf.len);
    // SAFETY: forwarded contract; `free_f32` is the allocating library's own.
    unsafe { take_buf(ptr, len, what, || (decl.free_f32)(buf)) }
}

/// Calls into the plugin with a fresh [`AbiError`], turning its status into a `Result` and
/// freeing the error strings.
///
/// # Safety
/// `f` must make a call of `decl`'s library that follows the vtable contracts.
unsafe fn call(
    decl: &PluginDeclaration,
    f: impl FnOnce(*mut AbiError) -> AbiStatus,
) -> Result<(), CallError> {
    let mut error = AbiError::EMPTY;
    let status = f(&mut error);
    // SAFETY: the strings are empty or allocated by the plugin for this call.
    let message = unsafe { take_string(decl, error.message) };
    // SAFETY: as above.
    let key = unsafe { take_string(decl, error.key) };
    let kind = match status {
        AbiStatus::OK => return Ok(()),
        AbiStatus::FAILED => CallErrorKind::Failed,
        AbiStatus::INVALID_PARAM => CallErrorKind::Param { key },
        AbiStatus::INVALID_INPUT => CallErrorKind::InvalidInput,
        AbiStatus::PANICKED => CallErrorKind::Panicked,
        AbiStatus(other) => {
            return Err(CallError::protocol(format!(
                "unknown status {other}: {message}"
            )));
        }
    };
    Err(CallError { kind, message })
}

/// A parameter value to pass to a plugin's `create`.
#[derive(Debug, Clone, PartialEq)]
pub enum HostParam {
    /// A boolean.
    Bool(bool),
    /// An integer.
    Integer(i64),
    /// A float.
    Float(f64),
    /// A string.
    String(String),
    /// An array, table or date as TOML text.
    Other(String),
}

/// The parameters of a `create` call, owned by the host and lent to the plugin.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HostParams {
    toml: String,
    entries: Vec<(String, HostParam)>,
}

impl HostParams {
    /// No parameters.
    pub fn new() -> Self {
        Self::default()
    }
    /// Sets the TOML text of the whole table (what [`crate::Params::toml`] returns).
    pub fn set_toml(&mut self, toml: impl Into<String>) {
        self.toml = toml.into();
    }
    /// Adds a top-level entry.
    pub fn push(&mut self, key: impl Into<String>, value: HostParam) {
        self.entries.push((key.into(), value));
    }
    /// The entries, in order.
    pub fn entries(&self) -> &[(String, HostParam)] {
        &self.entries
    }

    /// The flat entries, borrowing `self`.
    fn abi_entries(&self) -> Vec<AbiParam> {
        self.entries
            .iter()
            .map(|(key, value)| {
                let mut p = AbiParam {
                    key: AbiStr::new(key),
                    kind: AbiParamKind::BOOL,
                    boolean: 0,
                    integer: 0,
                    float: 0.0,
                    text: AbiStr::EMPTY,
                };
                match value {
                    HostParam::Bool(b) => p.boolean = u8::from(*b),
                    HostParam::Integer(i) => {
                        p.kind = AbiParamKind::INTEGER;
                        p.integer = *i;
                    }
                    HostParam::Float(x) => {
                        p.kind = AbiParamKind::FLOAT;
                        p.float = *x;
                    }
                    HostParam::String(s) => {
                        p.kind = AbiParamKind::STRING;
                        p.text = AbiStr::new(s);
                    }
                    HostParam::Other(s) => {
                        p.kind = AbiParamKind::OTHER;
                        p.text = AbiStr::new(s);
                    }
                }
                p
            })
            .collect()
    }
}

/// One parameter doc, copied from the plugin.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamDocInfo {
    /// Key inside the plugin's `params` table.
    pub name: String,
    /// TOML type and unit.
    pub ty: String,
    /// Default as TOML text, or `required`.
    pub default: String,
    /// One line on what it does.
    pub doc: String,
}

/// Name, description and parameters of one exported plugin, copied from its vtable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExportInfo {
    /// The plugin's name.
    pub name: String,
    /// One line on what it does.
    pub description: String,
    /// Its parameters.
    pub params: Vec<ParamDocInfo>,
}

/// # Safety
/// The strings and the doc array must be static data of a never-unloaded library.
unsafe fn export_info(
    name: &AbiStr,
    description: &AbiStr,
    params: *const AbiParamDoc,
    len: usize,
) -> ExportInfo {
    // SAFETY (this block and the calls in the closure): static declaration data, per contract.
    unsafe {
        ExportInfo {
            name: static_str(name),
            description: static_str(description),
            params: static_slice(params, len)
                .iter()
                .map(|d| ParamDocInfo {
                    name: static_str(&d.name),
                    ty: static_str(&d.ty),
                    default: static_str(&d.default),
                    doc: static_str(&d.doc),
                })
                .collect(),
        }
    }
}

/// A loaded, checked plugin library. It is never unloaded, so everything it hands out lives
/// for the rest of the process.
#[derive(Debug, Clone)]
pub struct Library {
    path: PathBuf,
    decl: &'static PluginDeclaration,
}

impl Library {
    /// Opens the shared library at `path`, looks up [`DECLARATION_SYMBOL`] and checks the ABI
    /// version and layout hash. The library is leaked: never unloaded, even when refused after
    /// its declaration was read.
    ///
    /// A path without a folder (`libfoo.so`) means the file in the working directory, not a
    /// search of the system's library path. A missing, empty or non-library file is refused
    /// with the reason the file system or the dynamic loader gives.
    #[cfg(feature = "host")]
    pub fn open(path: impl AsRef<Path>) -> Result<Self, LoadError> {
        type Entry = unsafe extern "C" fn() -> *const PluginDeclaration;
        let path = path.as_ref();
        let open_error = |message: String| LoadError::Open {
            path: path.to_path_buf(),
            message,
        };
        let meta = std::fs::metadata(path).map_err(|e| open_error(e.to_string()))?;
        if meta.is_dir() {
            return Err(open_error("it is a folder, not a shared library".into()));
        }
        if meta.len() == 0 {
            return Err(open_error(
                "the file is empty (0 bytes), not a shared library".into(),
            ));
        }
        // dlopen searches the system's library path for a bare file name; an absolute path
        // makes it open exactly this file.
        let target = std::path::absolute(path).map_err(|e| open_error(e.to_string()))?;
        // SAFETY: loading a library runs its initialisers; naming a plugin library in a spec is
        // trusting its code, as with any native plugin system.
        let lib = unsafe { libloading::Library::new(&target) }
            .map_err(|e| open_error(loader_reason(&e, path, &target)))?;
        // SAFETY: the symbol, when present, is the `extern "C" fn` `export_plugin!` defines
        // with exactly this signature; the fn pointer is copied out of the `Symbol`.
        let entry: Entry = match unsafe { lib.get::<Entry>(DECLARATION_SYMBOL) } {
            Ok(symbol) => *symbol,
            Err(e) => {
                return Err(LoadError::MissingSymbol {
                    path: path.to_path_buf(),
                    symbol: DECLARATION_SYMBOL,
                    message: loader_reason(&e, path, &target),
                });
            }
        };
        // Never unload: code and static data of the library stay valid for the process.
        std::mem::forget(lib);
        // SAFETY: `entry` is the plugin's declaration function (takes nothing, returns a
        // pointer to static data) in a library that is never unloaded.
        let decl = unsafe { entry() };
        // SAFETY: the pointer is the library's static declaration (or null, which is checked).
        unsafe { Self::from_declaration(decl, path) }
    }

    /// Checks a declaration that is already in memory (e.g. exported by this very program) and
    /// wraps it. Reads only the [`DeclarationHeader`] until version and layout hash match.
    ///
    /// # Safety
    /// `decl` must be null or point at a declaration whose header is readable, and — if the
    /// version and hash match — at a valid [`PluginDeclaration`] whose pointers and functions
    /// stay valid for the rest of the process.
    pub unsafe fn from_declaration(
        decl: *const PluginDeclaration,
        path: impl Into<PathBuf>,
    ) -> Result<Self, LoadError> {
        let path = path.into();
        if decl.is_null() || !decl.is_aligned() {
            return Err(LoadError::Invalid {
                path,
                message: format!("`{DECLARATION_SYMBOL}` returned a null or misaligned pointer"),
            });
        }
        // SAFETY: the header is the first field of every declaration of every ABI version
        // (`#[repr(C)]`), so the pointer is valid for a `DeclarationHeader` read.
        let header = unsafe { decl.cast::<DeclarationHeader>().read() };
        if header.abi_version != ABI_VERSION {
            return Err(LoadError::AbiVersion {
                path,
                plugin: header.abi_version,
                host: ABI_VERSION,
            });
        }
        if header.layout_hash != LAYOUT_HASH {
            return Err(LoadError::LayoutHash {
                path,
                plugin: header.layout_hash,
                host: LAYOUT_HASH,
            });
        }
        // SAFETY: same version and layout, so it is a `PluginDeclaration` of this ABI, static
        // in a never-unloaded library (contract).
        let decl = unsafe { &*decl };
        Ok(Self { path, decl })
    }

    /// The path the library was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// The library's name.
    pub fn name(&self) -> String {
        // SAFETY: static declaration data of a never-unloaded library.
        unsafe { static_str(&self.decl.name) }
    }
    /// One line on what the library provides.
    pub fn description(&self) -> String {
        // SAFETY: static declaration data of a never-unloaded library.
        unsafe { static_str(&self.decl.description) }
    }
    /// The plugin crate's version.
    pub fn version(&self) -> String {
        // SAFETY: static declaration data of a never-unloaded library.
        unsafe { static_str(&self.decl.version) }
    }

    /// The feature extractor, if the library exports one.
    pub fn feature_extractor(&self) -> Option<FeatureExtractorFactory> {
        // SAFETY: a null or valid pointer to a static vtable (checked declaration).
        let vtable = unsafe { self.decl.feature_extractor.as_ref() }?;
        Some(FeatureExtractorFactory {
            decl: self.decl,
            vtable,
        })
    }
    /// The keypoint proposer, if the library exports one.
    pub fn keypoint_proposer(&self) -> Option<KeypointProposerFactory> {
        // SAFETY: a null or valid pointer to a static vtable (checked declaration).
        let vtable = unsafe { self.decl.keypoint_proposer.as_ref() }?;
        Some(KeypointProposerFactory {
            decl: self.decl,
            vtable,
        })
    }
    /// The policy, if the library exports one.
    pub fn policy(&self) -> Option<PolicyFactory> {
        // SAFETY: a null or valid pointer to a static vtable (checked declaration).
        let vtable = unsafe { self.decl.policy.as_ref() }?;
        Some(PolicyFactory {
            decl: self.decl,
            vtable,
        })
    }
}

/// Runs a vtable's `create` and returns the non-null handle.
///
/// # Safety
/// `create` must be a `create` function of `decl`'s library.
unsafe fn create_instance(
    decl: &PluginDeclaration,
    create: unsafe extern "C" fn(*const AbiParams, *mut *mut c_void, *mut AbiError) -> AbiStatus,
    params: &HostParams,
) -> Result<NonNull<c_void>, CallError> {
    let entries = params.abi_entries();
    let abi = AbiParams {
        entries: entries.as_ptr(),
        len: entries.len(),
        toml: AbiStr::new(&params.toml),
    };
    let mut handle: *mut c_void = std::ptr::null_mut();
    // SAFETY: `abi`, `entries` and `params` outlive the call; `handle` is writable.
    unsafe { call(decl, |error| create(&abi, &mut handle, error)) }?;
    NonNull::new(handle).ok_or_else(|| CallError::protocol("`create` returned a null instance"))
}

/// Builds feature extractor instances of a loaded library.
#[derive(Debug, Clone, Copy)]
pub struct FeatureExtractorFactory {
    decl: &'static PluginDeclaration,
    vtable: &'static FeatureExtractorVTable,
}

impl FeatureExtractorFactory {
    /// Name, description and parameters.
    pub fn info(&self) -> ExportInfo {
        let v = self.vtable;
        // SAFETY: static vtable data of a never-unloaded library.
        unsafe { export_info(&v.name, &v.description, v.params, v.params_len) }
    }

    /// Creates an instance from `params`, and reads its backbone id and feature dimension.
    pub fn create(&self, params: &HostParams) -> Result<FeatureExtractorInstance, CallError> {
        // SAFETY: the vtable's own `create`.
        let handle = unsafe { create_instance(self.decl, self.vtable.create, params) }?;
        // From here on, dropping `instance` destroys the handle.
        let mut instance = FeatureExtractorInstance {
            decl: self.decl,
            vtable: self.vtable,
            handle,
            model: String::new(),
            weights: String::new(),
            feature_dim: 0,
        };
        let mut info = AbiExtractorInfo {
            model: AbiString::EMPTY,
            weights: AbiString::EMPTY,
            feature_dim: 0,
        };
        let info_fn = self.vtable.info;
        // SAFETY: a live handle of this vtable; `info` is writable.
        let result = unsafe {
            call(self.decl, |error| {
                info_fn(handle.as_ptr(), &mut info, error)
            })
        };
        // SAFETY: the strings are empty or allocated by the plugin in this call.
        instance.model = unsafe { take_string(self.decl, info.model) };
        // SAFETY: as above.
        instance.weights = unsafe { take_string(self.decl, info.weights) };
        result?;
        instance.feature_dim = info.feature_dim;
        Ok(instance)
    }
}

/// A feature map copied out of the plugin.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    /// The shape.
    pub shape: AbiFeatureShape,
    /// Row-major `grid_h × grid_w × dim` values.
    pub data: Vec<f32>,
}

/// A live feature extractor of a plugin library; destroyed on drop.
#[derive(Debug)]
pub struct FeatureExtractorInstance {
    decl: &'static PluginDeclaration,
    vtable: &'static FeatureExtractorVTable,
    handle: NonNull<c_void>,
    model: String,
    weights: String,
    feature_dim: usize,
}

// SAFETY: plugin types implement the `Send` plugin traits, and the `&mut self` methods let one
// call run at a time per instance; the declaration data is immutable.
unsafe impl Send for FeatureExtractorInstance {}

impl FeatureExtractorInstance {
    /// Model name of the backbone.
    pub fn model(&self) -> &str {
        &self.model
    }
    /// Fingerprint of the weights.
    pub fn weights(&self) -> &str {
        &self.weights
    }
    /// Feature dimension D.
    pub fn feature_dim(&self) -> usize {
        self.feature_dim
    }

    /// Extracts the feature map of a `height × width × 3` RGB image.
    pub fn extract(&mut self, width: u32, height: u32, rgb: &[u8]) -> Result<Features, CallError> {
        let image = AbiImage {
            width,
            height,
            data: rgb.as_ptr(),
            len: rgb.len(),
        };
        let mut out = AbiFeatures {
            shape: AbiFeatureShape {
                grid_h: 0,
                grid_w: 0,
                dim: 0,
                patch_size: 0,
                image_width: 0,
                image_height: 0,
            },
            data: AbiF32Buf::EMPTY,
        };
        let extract = self.vtable.extract;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle of this vtable, used by one call at a time (`&mut self`);
        // `image` and `rgb` outlive the call; `out` is writable.
        let result = unsafe { call(self.decl, |error| extract(handle, &image, &mut out, error)) };
        // SAFETY: `out.data` is empty or allocated by the plugin in this call.
        let data = unsafe { take_f32(self.decl, out.data, "feature map") };
        result?;
        Ok(Features {
            shape: out.shape,
            data: data?,
        })
    }
}

impl Drop for FeatureExtractorInstance {
    fn drop(&mut self) {
        // SAFETY: the handle was made by this vtable's `create` and is destroyed once.
        unsafe { (self.vtable.destroy)(self.handle.as_ptr()) }
    }
}

/// A feature map lent to a proposer.
#[derive(Debug, Clone, Copy)]
pub struct FeatureInput<'a> {
    /// The shape.
    pub shape: AbiFeatureShape,
    /// Row-major `grid_h × grid_w × dim` values.
    pub data: &'a [f32],
}

/// A mask lent to a proposer.
#[derive(Debug, Clone, Copy)]
pub struct MaskInput<'a> {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major flags, `width × height`.
    pub data: &'a [bool],
}

/// Builds keypoint proposer instances of a loaded library.
#[derive(Debug, Clone, Copy)]
pub struct KeypointProposerFactory {
    decl: &'static PluginDeclaration,
    vtable: &'static KeypointProposerVTable,
}

impl KeypointProposerFactory {
    /// Name, description and parameters.
    pub fn info(&self) -> ExportInfo {
        let v = self.vtable;
        // SAFETY: static vtable data of a never-unloaded library.
        unsafe { export_info(&v.name, &v.description, v.params, v.params_len) }
    }

    /// Creates an instance from `params`.
    pub fn create(&self, params: &HostParams) -> Result<KeypointProposerInstance, CallError> {
        // SAFETY: the vtable's own `create`.
        let handle = unsafe { create_instance(self.decl, self.vtable.create, params) }?;
        Ok(KeypointProposerInstance {
            decl: self.decl,
            vtable: self.vtable,
            handle,
        })
    }
}

/// A live keypoint proposer of a plugin library; destroyed on drop.
#[derive(Debug)]
pub struct KeypointProposerInstance {
    decl: &'static PluginDeclaration,
    vtable: &'static KeypointProposerVTable,
    handle: NonNull<c_void>,
}

// SAFETY: as for `FeatureExtractorInstance`.
unsafe impl Send for KeypointProposerInstance {}

impl KeypointProposerInstance {
    /// Proposes `count` pixels inside `mask` from `features`, seeded by `seed`.
    pub fn propose(
        &mut self,
        features: FeatureInput<'_>,
        mask: MaskInput<'_>,
        count: usize,
        seed: u64,
    ) -> Result<Vec<AbiPixel>, CallError> {
        let view = AbiFeatureView {
            shape: features.shape,
            data: features.data.as_ptr(),
            len: features.data.len(),
        };
        let abi_mask = AbiMask {
            width: mask.width,
            height: mask.height,
            // A `bool` is one byte holding 0 or 1, so the flags read as the ABI's `u8`s.
            data: mask.data.as_ptr().cast::<u8>(),
            len: mask.data.len(),
        };
        let mut out = AbiPixelBuf::EMPTY;
        let propose = self.vtable.propose;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle of this vtable, one call at a time (`&mut self`); the lent
        // buffers outlive the call; `out` is writable.
        let result = unsafe {
            call(self.decl, |error| {
                propose(handle, &view, &abi_mask, count, seed, &mut out, error)
            })
        };
        let (ptr, len) = (out.ptr, out.len);
        let free = self.decl.free_pixels;
        // SAFETY: `out` is empty or allocated by the plugin in this call; freed by its own
        // `free_pixels`, once.
        let pixels = unsafe { take_buf(ptr, len, "pixels", || free(out)) };
        result?;
        pixels
    }
}

impl Drop for KeypointProposerInstance {
    fn drop(&mut self) {
        // SAFETY: the handle was made by this vtable's `create` and is destroyed once.
        unsafe { (self.vtable.destroy)(self.handle.as_ptr()) }
    }
}

/// An observation window lent to a policy, flattened, oldest frame first.
#[derive(Debug, Clone, Copy)]
pub struct ObsInput<'a> {
    /// Number of frames T.
    pub frames: usize,
    /// Length S of each robot state.
    pub state_dim: usize,
    /// Number of keypoints N (0 without descriptors).
    pub keypoints: usize,
    /// `T × S` state values.
    pub state: &'a [f32],
    /// `T × N × (N + 3)` descriptor values.
    pub descriptors: &'a [f32],
    /// `T` stamps in seconds.
    pub stamps: &'a [f64],
}

/// An action chunk copied out of the plugin.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionOutput {
    /// Action dimension A.
    pub dim: usize,
    /// Row-major `steps × dim` values.
    pub data: Vec<f32>,
}

/// Builds policy instances of a loaded library.
#[derive(Debug, Clone, Copy)]
pub struct PolicyFactory {
    decl: &'static PluginDeclaration,
    vtable: &'static PolicyVTable,
}

impl PolicyFactory {
    /// Name, description and parameters.
    pub fn info(&self) -> ExportInfo {
        let v = self.vtable;
        // SAFETY: static vtable data of a never-unloaded library.
        unsafe { export_info(&v.name, &v.description, v.params, v.params_len) }
    }

    /// Creates an instance from `params`, and reads its horizons and dimensions.
    pub fn create(&self, params: &HostParams) -> Result<PolicyInstance, CallError> {
        // SAFETY: the vtable's own `create`.
        let handle = unsafe { create_instance(self.decl, self.vtable.create, params) }?;
        let mut instance = PolicyInstance {
            decl: self.decl,
            vtable: self.vtable,
            handle,
            info: AbiPolicyInfo::default(),
        };
        let mut info = AbiPolicyInfo::default();
        let info_fn = self.vtable.info;
        // SAFETY: a live handle of this vtable; `info` is writable.
        unsafe {
            call(self.decl, |error| {
                info_fn(handle.as_ptr(), &mut info, error)
            })
        }?;
        instance.info = info;
        Ok(instance)
    }
}

/// A live policy of a plugin library; destroyed on drop.
#[derive(Debug)]
pub struct PolicyInstance {
    decl: &'static PluginDeclaration,
    vtable: &'static PolicyVTable,
    handle: NonNull<c_void>,
    info: AbiPolicyInfo,
}

// SAFETY: as for `FeatureExtractorInstance`.
unsafe impl Send for PolicyInstance {}

impl PolicyInstance {
    /// Horizons and dimensions, read at creation.
    pub fn info(&self) -> AbiPolicyInfo {
        self.info
    }

    /// Clears per-episode state.
    pub fn reset(&mut self) -> Result<(), CallError> {
        let reset = self.vtable.reset;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle of this vtable, one call at a time (`&mut self`).
        unsafe { call(self.decl, |error| reset(handle, error)) }
    }

    /// The actions to execute next.
    pub fn act(&mut self, obs: ObsInput<'_>) -> Result<ActionOutput, CallError> {
        let window = AbiObsWindow {
            frames: obs.frames,
            state_dim: obs.state_dim,
            state: obs.state.as_ptr(),
            state_len: obs.state.len(),
            keypoints: obs.keypoints,
            descriptors: obs.descriptors.as_ptr(),
            descriptors_len: obs.descriptors.len(),
            stamps: obs.stamps.as_ptr(),
            stamps_len: obs.stamps.len(),
        };
        let mut out = AbiActionChunk {
            dim: 0,
            data: AbiF32Buf::EMPTY,
        };
        let act = self.vtable.act;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle of this vtable, one call at a time (`&mut self`); the lent
        // buffers outlive the call; `out` is writable.
        let result = unsafe { call(self.decl, |error| act(handle, &window, &mut out, error)) };
        // SAFETY: `out.data` is empty or allocated by the plugin in this call.
        let data = unsafe { take_f32(self.decl, out.data, "action chunk") };
        result?;
        Ok(ActionOutput {
            dim: out.dim,
            data: data?,
        })
    }
}

impl Drop for PolicyInstance {
    fn drop(&mut self) {
        // SAFETY: the handle was made by this vtable's `create` and is destroyed once.
        unsafe { (self.vtable.destroy)(self.handle.as_ptr()) }
    }
}

#[cfg(all(test, feature = "host"))]
mod tests {
    use super::*;

    /// The reason `Library::open` gives for `path`, checking it names the path once.
    fn open_reason(path: &Path) -> String {
        let err = Library::open(path).unwrap_err();
        assert!(matches!(err, LoadError::Open { .. }), "{err:?}");
        assert_eq!(err.path(), path);
        let text = err.to_string();
        assert_eq!(
            text.matches(&path.display().to_string()).count(),
            1,
            "the path once: {text}"
        );
        assert!(text.contains("cannot open the library: "), "{text}");
        err.reason()
    }

    #[test]
    fn a_missing_file_says_so() {
        let dir = tempfile::tempdir().unwrap();
        let reason = open_reason(&dir.path().join("missing.so"));
        assert!(reason.contains("No such file or directory"), "{reason}");
    }

    #[test]
    fn an_empty_file_or_a_folder_says_what_it_is() {
        let dir = tempfile::tempdir().unwrap();
        let empty = dir.path().join("empty.so");
        std::fs::write(&empty, b"").unwrap();
        let reason = open_reason(&empty);
        assert!(reason.contains("empty (0 bytes)"), "{reason}");
        let reason = open_reason(dir.path());
        assert!(reason.contains("folder"), "{reason}");
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_file_that_is_not_a_library_gives_the_loaders_reason() {
        let dir = tempfile::tempdir().unwrap();
        let text = dir.path().join("text.so");
        std::fs::write(&text, "not an ELF file, just text\n".repeat(40)).unwrap();
        let reason = open_reason(&text);
        assert!(reason.contains("invalid ELF header"), "{reason}");
        // A few bytes are "too short" for the loader, which says so.
        let short = dir.path().join("short.so");
        std::fs::write(&short, b"\x7fELF").unwrap();
        let reason = open_reason(&short);
        assert!(reason.contains("too short"), "{reason}");
    }
}
