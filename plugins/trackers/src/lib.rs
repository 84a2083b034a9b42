//! # skil-trackers
//!
//! Point trackers ([`PointTracker`](skil_core::plugin::PointTracker)): 2-D tracks of query
//! points through a video, with a visibility flag per frame. SKIL-H labels its robot and human
//! videos with the tracks of their first frame's keypoints.
//!
//! - `lucas-kanade`: pyramidal Lucas–Kanade with a forward–backward check, checked and
//!   re-anchored with the backbone's features ([`LucasKanade`]). It needs no downloaded model:
//!   no package registry ships CoTracker or TAPIR weights.
//! - `ground-truth`: the simulator's true tracks ([`GroundTruthTracker`]), for tests and as the
//!   upper bound.
//!
//! Parameters sit in the spec's `[tracker] params`, so errors name them `tracker.params.<key>`.
//!
//! ```
//! let registry = skil_core::plugin::Registry::new();
//! skil_trackers::register(&registry)?;
//! let params: toml::Table = "window = 15\nfeatures = false".parse().unwrap();
//! let tracker = registry.create::<skil_core::plugin::kind::TrackerKind>("lucas-kanade", &params)?;
//! assert!(!tracker.needs_features());
//! # Ok::<(), skil_core::plugin::PluginError>(())
//! ```

mod gray;
mod ground_truth;
mod lucas_kanade;

pub use gray::{Gray, Level, Pyramid};
pub use ground_truth::{GroundTruthTracker, OCCLUSION_MARGIN};
pub use lucas_kanade::{LucasKanade, LucasKanadeConfig};

use skil_core::plugin::{PluginResult, Registry};

/// The prefix of tracker parameters in a task spec.
pub(crate) const PREFIX: &str = "tracker.params";

/// Registers `lucas-kanade` and `ground-truth`.
pub fn register(registry: &Registry) -> PluginResult<()> {
    lucas_kanade::register(registry)?;
    ground_truth::register(registry)
}

#[cfg(test)]
mod tests;
