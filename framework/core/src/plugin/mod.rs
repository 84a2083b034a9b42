//! The plugin API: one trait per plugin kind, typed parameter access for factories, and the
//! registry that maps the names in a task spec (or paths to shared libraries) to factories.
//!
//! An in-tree plugin registers a factory:
//!
//! ```
//! use skil_core::plugin::{kind, KeypointProposer, ParamDoc, ParamReader, PluginResult, Registry};
//! use skil_core::types::{FeatureMap, Mask, Pixel};
//!
//! struct Corners { margin: usize }
//! impl KeypointProposer for Corners {
//!     fn propose(&mut self, _: &FeatureMap, mask: &Mask, n: usize, _: u64) -> PluginResult<Vec<Pixel>> {
//!         Ok(mask.pixels().skip(self.margin).take(n).collect())
//!     }
//! }
//!
//! let registry = Registry::new();
//! registry.register::<kind::Proposer>(
//!     "corners",
//!     "the first masked pixels after a margin",
//!     vec![ParamDoc::new("margin", "integer ≥ 0", "0", "pixels to skip")],
//!     |ctx| {
//!         // The context holds the params table (and, from a spec, the parsed spec).
//!         let mut p = ParamReader::new(ctx, "keypoints.params");
//!         let margin = p.usize("margin", 0)?;
//!         p.finish()?;
//!         Ok(Box::new(Corners { margin }))
//!     },
//! )?;
//! let params: toml::Table = "margin = 2".parse().unwrap();
//! let mut proposer = registry.create::<kind::Proposer>("corners", &params)?;
//! # Ok::<(), skil_core::plugin::PluginError>(())
//! ```

mod context;
mod dynamic;
mod error;
mod kinds;
mod params;
mod registry;
mod spec_check;

/// Re-exported: plugin names in specs are checked against it.
pub use crate::spec::is_library_path;
pub use context::PluginContext;
pub use error::{PluginError, PluginResult};
pub use kinds::{
    BackboneId, Environment, EnvironmentCamera, EpisodeSetup, FeatureExtractor, JointBackend,
    KeypointProposer, Lifecycle, MaskSource, PointTracker, Policy, PolicyInfo, Robot, RobotInfo,
    Split, TaskStatus,
};
pub use params::{ParamDoc, ParamReader};
pub use registry::{
    AnyFactory, Factory, Kind, PluginInfo, PluginKind, PluginOrigin, Registry, kind,
};
