//! Adapters from shared-library plugins (the C ABI of `skil-abi`) to the traits of this crate.

use std::path::Path;

use super::{AnyFactory, PluginError, PluginInfo, PluginResult};

/// Loads the library at `path`, checks its ABI, and returns a factory per exported plugin.
pub(crate) fn load_library(path: &Path) -> PluginResult<Vec<(PluginInfo, AnyFactory)>> {
    Err(PluginError::Library {
        path: path.to_path_buf(),
        message: "dynamic loading is not built yet".into(),
    })
}
