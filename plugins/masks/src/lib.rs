//! # skil-masks
//!
//! Mask sources: which pixels of the reference image belong to the task's objects (the paper uses
//! SAM; no registry ships SAM weights, so these are the in-tree alternatives):
//!
//! - `file`: a PNG beside the spec, non-zero colour = selected;
//! - `depth-plane`: a RANSAC fit of the table plane to the back-projected depth, the pixels more
//!   than a threshold above it, and the largest connected components of those;
//! - `sim-segmentation`: the simulator camera's segmentation ids.
//!
//! Parameters sit beside `source` in the spec's `[keypoints] mask = { source = "...", ... }`, so
//! errors name them `keypoints.mask.<key>`.
//!
//! ```
//! let registry = skil_core::plugin::Registry::new();
//! skil_masks::register(&registry)?;
//! let params: toml::Table = "ids = [3, 4]".parse().unwrap();
//! let _seg = registry.create::<skil_core::plugin::kind::Mask>("sim-segmentation", &params)?;
//! # Ok::<(), skil_core::plugin::PluginError>(())
//! ```

mod depth_plane;
mod file;
mod segmentation;

pub use depth_plane::{DepthPlane, Plane};
pub use file::FileMask;
pub use segmentation::SimSegmentation;

use skil_core::plugin::{PluginResult, Registry};

/// The prefix of mask parameters in a task spec.
pub(crate) const PREFIX: &str = "keypoints.mask";

/// Registers `file`, `depth-plane` and `sim-segmentation`.
pub fn register(registry: &Registry) -> PluginResult<()> {
    file::register(registry)?;
    depth_plane::register(registry)?;
    segmentation::register(registry)
}

#[cfg(test)]
pub(crate) mod test_util {
    use skil_core::types::{
        CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, RgbImage, SegmentationImage,
    };

    /// A frame of `w × h` with the given depth and segmentation and a default camera.
    pub fn frame(w: u32, h: u32, depth: DepthImage, seg: Option<SegmentationImage>) -> CameraFrame {
        CameraFrame {
            rgb: RgbImage::filled(w, h, 0),
            depth,
            segmentation: seg,
            labels: None,
            segment_poses: None,
            intrinsics: CameraIntrinsics::from_fov_y(w, h, 60.0),
            extrinsics: CameraExtrinsics {
                camera_to_base: nalgebra::Isometry3::identity(),
            },
            stamp: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skil_core::plugin::PluginKind;

    #[test]
    fn every_source_is_registered_with_documented_params() {
        let r = Registry::new();
        register(&r).unwrap();
        for name in ["file", "depth-plane", "sim-segmentation"] {
            let info = r
                .plugins()
                .into_iter()
                .find(|p| p.name == name && p.kind == PluginKind::MaskSource)
                .unwrap_or_else(|| panic!("{name} not registered"));
            assert!(!info.params.is_empty(), "{name} documents no params");
        }
    }
}
