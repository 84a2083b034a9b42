//! The adapter from a shared library's environment (the ABI's `EnvironmentVTable`) to
//! [`Environment`], and from the joint backend it hands back to [`JointBackend`]. Frames are
//! checked by the host side of the ABI and turned into this crate's images here, so a frame of
//! the wrong size is an error naming the plugin, never a panic downstream.

use std::sync::Arc;

use skil_abi::host::{BackendInstance, EnvironmentInstance};

use super::call_error;
use super::robot::pose;
use crate::plugin::{
    Environment, EpisodeSetup, JointBackend, PluginError, PluginKind, PluginResult, Split,
    TaskStatus,
};
use crate::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, RgbImage, RobotDescription,
    SegmentLabel, SegmentLabels, SegmentationImage,
};

/// An environment of a shared library.
pub(super) struct DynEnvironment {
    name: String,
    instance: EnvironmentInstance,
}

impl DynEnvironment {
    /// The environment `instance` of plugin `name`.
    pub(super) fn new(name: String, instance: EnvironmentInstance) -> Self {
        Self { name, instance }
    }

    fn error(&self, e: skil_abi::host::CallError) -> PluginError {
        call_error(&self.name, PluginKind::Environment, e)
    }

    fn malformed(&self, e: crate::types::ShapeError) -> PluginError {
        PluginError::failed(&self.name, format!("rendered a malformed frame: {e}"))
    }
}

impl Environment for DynEnvironment {
    fn reset(&mut self, setup: &EpisodeSetup) -> PluginResult<()> {
        let setup = skil_abi::EpisodeSetup {
            seed: setup.seed,
            split: match setup.split {
                Split::Train => skil_abi::Split::Train,
                Split::Test => skil_abi::Split::Test,
            },
            situation: setup.situation,
            instance: setup.instance.map(|i| i as u64),
        };
        self.instance.reset(&setup).map_err(|e| self.error(e))
    }

    fn render(&mut self) -> PluginResult<CameraFrame> {
        let f = self.instance.render().map_err(|e| self.error(e))?;
        let (w, h) = (f.width, f.height);
        let rgb = RgbImage::from_raw(w, h, f.rgb).map_err(|e| self.malformed(e))?;
        let depth = DepthImage::from_raw(w, h, f.depth).map_err(|e| self.malformed(e))?;
        let segmentation = f
            .segmentation
            .map(|s| SegmentationImage::from_raw(w, h, s))
            .transpose()
            .map_err(|e| self.malformed(e))?;
        let k = f.intrinsics;
        let frame = CameraFrame {
            rgb,
            depth,
            segmentation,
            labels: f.labels.map(|labels| {
                Arc::new(SegmentLabels::new(
                    labels
                        .into_iter()
                        .map(|l| SegmentLabel {
                            object: l.object,
                            part: l.part,
                        })
                        .collect(),
                ))
            }),
            segment_poses: None,
            intrinsics: CameraIntrinsics {
                fx: k.fx,
                fy: k.fy,
                cx: k.cx,
                cy: k.cy,
                width: w,
                height: h,
            },
            extrinsics: CameraExtrinsics {
                camera_to_base: pose(&f.camera_to_base),
            },
            stamp: f.stamp,
        };
        frame.check().map_err(|e| self.malformed(e))?;
        Ok(frame)
    }

    fn step(&mut self, dt: f64) -> PluginResult<()> {
        self.instance.step(dt).map_err(|e| self.error(e))
    }

    fn status(&mut self) -> PluginResult<TaskStatus> {
        let s = self.instance.status().map_err(|e| self.error(e))?;
        Ok(TaskStatus {
            success: s.success,
            failed: s.failed,
        })
    }

    fn connect_robot(
        &mut self,
        robot: &RobotDescription,
    ) -> PluginResult<Option<Box<dyn JointBackend>>> {
        let r = skil_abi::RobotRef {
            urdf: &robot.urdf,
            urdf_source: &robot.urdf_source,
            tcp_link: robot.layout.tcp_link.as_deref().unwrap_or(""),
            home_arm: &robot.home.arm,
            home_hand: &robot.home.hand,
            home_width: robot.home.gripper_width,
            control_period: robot.control_period,
        };
        let backend = self.instance.connect_robot(&r).map_err(|e| self.error(e))?;
        Ok(backend.map(|instance| {
            Box::new(DynJointBackend {
                plugin: self.name.clone(),
                name: instance.name(),
                instance,
            }) as Box<dyn JointBackend>
        }))
    }
}

/// A joint backend handed back by an environment of a shared library.
struct DynJointBackend {
    plugin: String,
    name: String,
    instance: BackendInstance,
}

impl DynJointBackend {
    fn error(&self, e: skil_abi::host::CallError) -> PluginError {
        PluginError::failed(
            format!("{} (joint backend `{}`)", self.plugin, self.name),
            e,
        )
    }
}

impl JointBackend for DynJointBackend {
    fn name(&self) -> &str {
        &self.name
    }

    fn read(&mut self) -> PluginResult<(Vec<f64>, Vec<f64>)> {
        self.instance.read().map_err(|e| self.error(e))
    }

    fn write(&mut self, targets: &[f64], dt: f64) -> PluginResult<()> {
        self.instance.write(targets, dt).map_err(|e| self.error(e))
    }

    fn reset(&mut self, positions: &[f64]) -> PluginResult<()> {
        self.instance.reset(positions).map_err(|e| self.error(e))
    }
}

#[cfg(test)]
mod tests {
    use super::super::robot::abi_pose;
    use super::*;

    #[test]
    fn poses_cross_unchanged() {
        let p = nalgebra::Isometry3::new(
            nalgebra::Vector3::new(0.1, -0.2, 0.3),
            nalgebra::Vector3::new(0.0, 0.4, 0.2),
        );
        let back = pose(&abi_pose(&p));
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-12);
        assert!(back.rotation.angle_to(&p.rotation) < 1e-12);
    }
}
