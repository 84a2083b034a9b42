//! The ray-cast RGB-D camera: one ray per pixel against the scene's colliders, through a BVH of
//! their bounding boxes, parallel over image rows.
//!
//! Per pixel it returns the hit body's flat colour shaded by one directional light plus ambient
//! (Lambert), the depth along the optical axis in metres (OpenCV camera frame `z`, not the ray
//! length; 0 where nothing is hit) and the segment id of the part that was hit (0: background).
//! DINOv2 needs no more than flat colour + Lambert + ambient (FACTS.md); unlit renders lose part
//! accuracy, so shading is not optional.

mod noise;
mod png;
mod render;

pub use noise::DepthNoise;
pub use png::{depth_colour_map, save_png, segmentation_colour_map};
pub use render::{RenderItem, RenderScene};

use glam::{Quat, Vec3};
use skil_core::spec::TaskSpec;
use skil_core::types::{CameraExtrinsics, CameraIntrinsics};

use crate::error::{SimError, SimResult};

/// Farthest hit the camera reports, metres.
pub const MAX_RANGE: f32 = 20.0;

/// One directional light plus ambient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lighting {
    /// Ambient term, a fraction of the body colour.
    pub ambient: f32,
    /// Lambert term at normal incidence, a fraction of the body colour.
    pub diffuse: f32,
    /// Direction the light travels in, base frame (normalised on use).
    pub direction: [f32; 3],
}

impl Default for Lighting {
    fn default() -> Self {
        // From above and slightly behind-left of a camera in front of the robot, so the faces a
        // tabletop camera sees get distinct shades.
        Self {
            ambient: 0.35,
            diffuse: 0.65,
            direction: [0.35, 0.25, -1.0],
        }
    }
}

/// A pinhole RGB-D camera that renders [`RenderScene`]s.
#[derive(Debug, Clone)]
pub struct RayCamera {
    intrinsics: CameraIntrinsics,
    extrinsics: CameraExtrinsics,
    lighting: Lighting,
    noise: Option<DepthNoise>,
    /// Unit ray direction of every pixel in the camera frame, row-major.
    dirs: Vec<Vec3>,
}

impl RayCamera {
    /// A camera with these intrinsics and pose, default lighting and no depth noise.
    pub fn new(intrinsics: CameraIntrinsics, extrinsics: CameraExtrinsics) -> Self {
        let (w, h) = (intrinsics.width as usize, intrinsics.height as usize);
        let mut dirs = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let d = intrinsics.ray_direction(u as f64, v as f64);
                dirs.push(Vec3::new(d.x as f32, d.y as f32, d.z as f32));
            }
        }
        Self {
            intrinsics,
            extrinsics,
            lighting: Lighting::default(),
            noise: None,
            dirs,
        }
    }

    /// The camera of the spec's `[camera]` section, with its depth noise.
    pub fn from_spec(spec: &TaskSpec) -> SimResult<Self> {
        if spec.camera.is_none() {
            return Err(SimError::spec(
                "camera",
                "the simulator needs a [camera] section",
            ));
        }
        let (k, e) = spec.camera_model().ok_or_else(|| {
            SimError::spec(
                "camera",
                "the camera pose is degenerate (it looks at its own position or along `up`)",
            )
        })?;
        let mut cam = Self::new(k, e);
        if let Some(n) = spec.camera.as_ref().and_then(|c| c.depth_noise) {
            cam.noise = Some(DepthNoise {
                std: n.std as f32,
                dropout: n.dropout as f32,
            });
        }
        Ok(cam)
    }

    /// Replaces the lighting.
    pub fn with_lighting(mut self, lighting: Lighting) -> Self {
        self.lighting = lighting;
        self
    }

    /// Sets (or clears) the depth corruption.
    pub fn with_depth_noise(mut self, noise: Option<DepthNoise>) -> Self {
        self.noise = noise;
        self
    }

    /// The intrinsics.
    pub fn intrinsics(&self) -> &CameraIntrinsics {
        &self.intrinsics
    }

    /// The pose in the base frame.
    pub fn extrinsics(&self) -> &CameraExtrinsics {
        &self.extrinsics
    }

    /// The lighting.
    pub fn lighting(&self) -> &Lighting {
        &self.lighting
    }

    /// The depth corruption, if any.
    pub fn depth_noise(&self) -> Option<&DepthNoise> {
        self.noise.as_ref()
    }

    /// Camera origin and orientation in the base frame, f32.
    fn pose_f32(&self) -> (Vec3, Quat) {
        let t = self.extrinsics.camera_to_base.translation.vector;
        let q = self.extrinsics.camera_to_base.rotation.coords; // [i, j, k, w]
        (
            Vec3::new(t.x as f32, t.y as f32, t.z as f32),
            Quat::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
        )
    }
}

#[cfg(test)]
mod tests;
