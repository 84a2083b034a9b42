//! The plugins compiled into `skil`. Each in-tree plugin crate exposes `register(&Registry)`.

use skil_core::plugin::Registry;

/// A registry with every built-in plugin.
pub fn registry() -> Registry {
    let registry = Registry::new();
    // In-tree plugin crates register here as they are added.
    registry
}
