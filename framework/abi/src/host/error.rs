//! Why a library could not be loaded ([`LoadError`]) and why a call into it failed
//! ([`CallError`]).

use std::fmt;
use std::path::{Path, PathBuf};

use crate::ABI_VERSION;
#[cfg(doc)]
use crate::DECLARATION_SYMBOL;
#[cfg(doc)]
use crate::LAYOUT_HASH;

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
pub(super) fn loader_reason(error: &libloading::Error, path: &Path, target: &Path) -> String {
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
    pub(super) fn protocol(message: impl Into<String>) -> Self {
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
