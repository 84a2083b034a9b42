//! Errors that plugins and the registry return.

use std::path::PathBuf;

/// What went wrong inside or around a plugin.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PluginError {
    /// A `params` key has the wrong type or value, or is not known to the plugin.
    #[error("`{key}`: {message}")]
    Param {
        /// Full key path, e.g. `keypoints.params.max_iterations`.
        key: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// No plugin of this kind is registered under this name.
    #[error("no {kind} plugin named `{name}` (registered: {known})")]
    Unknown {
        /// The plugin kind that was asked for.
        kind: super::PluginKind,
        /// The name that was asked for.
        name: String,
        /// Comma-separated registered names of that kind.
        known: String,
    },
    /// A shared library could not be loaded or did not provide the kind asked for.
    #[error("plugin library {}: {message}", path.display())]
    Library {
        /// Path of the library.
        path: PathBuf,
        /// What was wrong (ABI version, missing symbol, wrong kind...).
        message: String,
    },
    /// Input data had the wrong shape.
    #[error(transparent)]
    Shape(#[from] crate::types::ShapeError),
    /// The plugin failed while running (for dynamic plugins, a panic caught at the boundary
    /// arrives here too).
    #[error("plugin `{plugin}` failed: {message}")]
    Failed {
        /// Name of the plugin.
        plugin: String,
        /// Its error message.
        message: String,
    },
}

impl PluginError {
    /// A failure of plugin `plugin` with a message.
    pub fn failed(plugin: impl Into<String>, message: impl std::fmt::Display) -> Self {
        Self::Failed {
            plugin: plugin.into(),
            message: message.to_string(),
        }
    }
}

/// Result of plugin calls.
pub type PluginResult<T> = Result<T, PluginError>;
