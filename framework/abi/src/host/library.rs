//! A loaded, checked plugin library ([`Library`]), the name and docs of each export
//! ([`ExportInfo`]), and the `create` call every factory shares.

use core::ffi::c_void;
use std::path::{Path, PathBuf};
use std::ptr::NonNull;

use super::calls::{call, static_slice, static_str};
#[cfg(feature = "host")]
use super::error::loader_reason;
use super::error::{CallError, LoadError};
use super::params::{HostParams, ParamDocInfo};
use crate::types::{
    AbiError, AbiParamDoc, AbiParams, AbiStatus, AbiStr, DeclarationHeader, PluginDeclaration,
};
use crate::{ABI_VERSION, DECLARATION_SYMBOL, LAYOUT_HASH};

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
pub(super) unsafe fn export_info(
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
    pub(super) decl: &'static PluginDeclaration,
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
}

/// Runs a vtable's `create` and returns the non-null handle.
///
/// # Safety
/// `create` must be a `create` function of `decl`'s library.
pub(super) unsafe fn create_instance(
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
