//! [`PluginContext`]: what a factory is given to build a plugin — its `params` table and the
//! typed, already parsed values of the run it is built for (the task spec, a checkpoint), so a
//! plugin never re-reads a file whose path was slipped into its parameters.

use std::ops::Deref;
use std::path::Path;

use toml::Table;

use crate::spec::TaskSpec;

/// The input of a plugin factory.
///
/// A context dereferences to its params table, so a factory that needs only its parameters
/// reads them as a table (`ParamReader::new(ctx, "policy.params")`); factories that need more
/// ask for it by name ([`PluginContext::spec`], [`PluginContext::checkpoint`]) and fail with an
/// error naming what is missing.
#[derive(Debug, Clone, Copy)]
pub struct PluginContext<'a> {
    params: &'a Table,
    spec: Option<&'a TaskSpec>,
    checkpoint: Option<&'a Path>,
}

impl<'a> PluginContext<'a> {
    /// A context of `params` only (no spec, no checkpoint).
    pub fn new(params: &'a Table) -> Self {
        Self {
            params,
            spec: None,
            checkpoint: None,
        }
    }

    /// The same context for a plugin of the task `spec` (its sections, and its folder for
    /// relative paths through [`TaskSpec::resolve_path`]).
    pub fn with_spec(mut self, spec: &'a TaskSpec) -> Self {
        self.spec = Some(spec);
        self
    }

    /// The same context with the trained weights a policy loads.
    pub fn with_checkpoint(mut self, checkpoint: &'a Path) -> Self {
        self.checkpoint = Some(checkpoint);
        self
    }

    /// The plugin's `params` table.
    pub fn params(&self) -> &'a Table {
        self.params
    }

    /// The task spec the plugin is built for, when built from one.
    pub fn spec(&self) -> Option<&'a TaskSpec> {
        self.spec
    }

    /// The checkpoint the caller asks a policy to load, when one was given.
    pub fn checkpoint(&self) -> Option<&'a Path> {
        self.checkpoint
    }
}

impl Deref for PluginContext<'_> {
    type Target = Table;

    fn deref(&self) -> &Table {
        self.params
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plugin::ParamReader;

    #[test]
    fn reads_params_through_the_context_and_carries_typed_values() {
        let t: Table = "k = 3".parse().unwrap();
        let ckpt = Path::new("runs/x/best.safetensors");
        let ctx = PluginContext::new(&t).with_checkpoint(ckpt);
        let mut p = ParamReader::new(&ctx, "policy.params");
        assert_eq!(p.usize("k", 1).unwrap(), 3);
        p.finish().unwrap();
        assert_eq!(ctx.checkpoint(), Some(ckpt));
        assert!(ctx.spec().is_none());
        assert!(PluginContext::new(&t).checkpoint().is_none());
    }
}
