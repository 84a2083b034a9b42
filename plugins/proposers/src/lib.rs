//! # skil-proposers
//!
//! Keypoint proposers for SKIL's one-time reference (paper, "One-time Reference Features
//! Generation" and the proposal-strategy ablation):
//!
//! - `kmeans`: cluster the masked, upsampled features into N clusters; each cluster's keypoint is
//!   its member pixel whose feature is nearest the centroid (the paper's default);
//! - `random`: N pixels drawn uniformly inside the mask, at least a minimum distance apart;
//! - `manual`: pixels (or normalised coordinates) given in the task spec.
//!
//! Every proposer refuses a mask of another size than the feature map's image, an empty mask and
//! more keypoints than the mask has pixels.
//!
//! ```
//! let registry = skil_core::plugin::Registry::new();
//! skil_proposers::register(&registry)?;
//! let params: toml::Table = "max_iterations = 50".parse().unwrap();
//! let _kmeans = registry.create::<skil_core::plugin::kind::Proposer>("kmeans", &params)?;
//! # Ok::<(), skil_core::plugin::PluginError>(())
//! ```

mod kmeans;
mod manual;
mod random;

pub use kmeans::KMeans;
pub use manual::{Manual, ManualPoints};
pub use random::RandomProposer;

use skil_core::plugin::{PluginError, PluginResult, Registry};
use skil_core::types::{FeatureMap, Mask, ShapeError};

/// The prefix of proposer parameters in a task spec.
pub(crate) const PREFIX: &str = "keypoints.params";

/// Registers `kmeans`, `random` and `manual`.
pub fn register(registry: &Registry) -> PluginResult<()> {
    kmeans::register(registry)?;
    random::register(registry)?;
    manual::register(registry)
}

/// The checks every proposer makes: the mask covers the feature map's image, is not empty, and
/// has at least `count ≥ 1` pixels.
pub(crate) fn check_inputs(
    plugin: &str,
    features: &FeatureMap,
    mask: &Mask,
    count: usize,
) -> PluginResult<()> {
    let (w, h) = features.image_size();
    if (mask.width(), mask.height()) != (w, h) {
        return Err(ShapeError {
            what: format!("{plugin} proposer mask"),
            expected: format!("{w}×{h} (the feature map's image size)"),
            actual: format!("{}×{}", mask.width(), mask.height()),
        }
        .into());
    }
    if count == 0 {
        return Err(PluginError::failed(
            plugin,
            "asked for 0 keypoints (keypoints.count must be ≥ 1)",
        ));
    }
    let selected = mask.count();
    if selected == 0 {
        return Err(PluginError::failed(
            plugin,
            "the mask selects no pixel: check the mask source (are the objects in view?)",
        ));
    }
    if count > selected {
        return Err(PluginError::failed(
            plugin,
            format!("asked for N = {count} keypoints but the mask selects only {selected} pixels"),
        ));
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod test_util {
    use skil_core::types::{FeatureMap, Mask};

    /// A `w × h` mask selecting the pixels for which `f(u, v)` holds.
    pub fn mask(w: u32, h: u32, f: impl Fn(u32, u32) -> bool) -> Mask {
        let data = (0..h)
            .flat_map(|v| (0..w).map(move |u| (u, v)))
            .map(|(u, v)| f(u, v))
            .collect();
        Mask::from_raw(w, h, data).unwrap()
    }

    /// A constant one-dimensional feature map over a `w × h` image.
    pub fn flat_features(w: u32, h: u32) -> FeatureMap {
        FeatureMap::new(1, 1, 1, 14, (w, h), vec![1.0]).unwrap()
    }
}

#[cfg(test)]
mod tests {
    use super::test_util::{flat_features, mask};
    use super::*;
    use skil_core::plugin::kind;

    #[test]
    fn every_proposer_is_registered_with_documented_params() {
        let r = Registry::new();
        register(&r).unwrap();
        for name in ["kmeans", "random", "manual"] {
            let info = r
                .plugins()
                .into_iter()
                .find(|p| p.name == name)
                .unwrap_or_else(|| panic!("{name} not registered"));
            assert!(!info.params.is_empty(), "{name} documents no params");
        }
        let err = r
            .create::<kind::Proposer>("kmeans", &"max_iteration = 3".parse().unwrap())
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("keypoints.params.max_iteration"), "{err}");
    }

    #[test]
    fn bad_masks_are_errors_for_every_proposer() {
        let r = Registry::new();
        register(&r).unwrap();
        let f = flat_features(8, 8);
        let manual: toml::Table = "pixels = [[1, 1]]".parse().unwrap();
        for (name, params) in [
            ("kmeans", toml::Table::new()),
            ("random", toml::Table::new()),
            ("manual", manual),
        ] {
            let mut p = r.create::<kind::Proposer>(name, &params).unwrap();
            let empty = mask(8, 8, |_, _| false);
            let e = p.propose(&f, &empty, 1, 0).unwrap_err().to_string();
            assert!(e.contains("selects no pixel"), "{name}: {e}");
            let small = mask(8, 8, |u, v| u < 2 && v < 2);
            let e = p.propose(&f, &small, 5, 0).unwrap_err().to_string();
            assert!(
                e.contains("N = 5") && e.contains("only 4 pixels"),
                "{name}: {e}"
            );
            let e = p
                .propose(&f, &mask(4, 8, |_, _| true), 1, 0)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("8×8 (the feature map's image size)") && e.contains("4×8"),
                "{name}: {e}"
            );
        }
    }
}
