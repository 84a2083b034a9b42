//! The host side of environment plugins: the factory behind a library's [`EnvironmentVTable`],
//! live instances whose calls copy every plugin-owned buffer (frames, joint vectors, error
//! strings) into host memory and hand it back to the plugin's own free functions, and the
//! joint backend an environment returns from `connect_robot`.

use core::ffi::c_void;
use std::ptr::NonNull;

use super::calls::{call, static_str, take_buf};
use super::error::CallError;
use super::library::{ExportInfo, Library, create_instance, export_info};
use super::params::HostParams;
use super::robot::take_f64;
use crate::env::{CameraFrame, EpisodeSetup, RobotRef, SegmentLabel, Split, TaskStatus};
use crate::types::env::{
    AbiCameraFrame, AbiEnvRobot, AbiEpisodeSetup, AbiJointBackend, AbiSegmentLabel, AbiSplit,
    AbiTaskStatus, EnvironmentVTable, JointBackendVTable,
};
use crate::types::robot::AbiF64Buf;
use crate::types::{AbiStr, AbiString, PluginDeclaration};

impl Library {
    /// The environment, if the library exports one.
    pub fn environment(&self) -> Option<EnvironmentFactory> {
        // SAFETY: a null or valid pointer to a static vtable (checked declaration).
        let vtable = unsafe { self.decl.environment.as_ref() }?;
        Some(EnvironmentFactory {
            decl: self.decl,
            vtable,
        })
    }
}

/// Builds environment instances of a loaded library.
#[derive(Debug, Clone, Copy)]
pub struct EnvironmentFactory {
    decl: &'static PluginDeclaration,
    vtable: &'static EnvironmentVTable,
}

impl EnvironmentFactory {
    /// Name, description and parameters.
    pub fn info(&self) -> ExportInfo {
        let v = self.vtable;
        // SAFETY: static vtable data of a never-unloaded library.
        unsafe { export_info(&v.name, &v.description, v.params, v.params_len) }
    }

    /// Creates an instance from `params`.
    pub fn create(&self, params: &HostParams) -> Result<EnvironmentInstance, CallError> {
        // SAFETY: the vtable's own `create`.
        let handle = unsafe { create_instance(self.decl, self.vtable.create, params) }?;
        Ok(EnvironmentInstance {
            decl: self.decl,
            vtable: self.vtable,
            handle,
        })
    }
}

/// A live environment of a plugin library; destroyed on drop.
#[derive(Debug)]
pub struct EnvironmentInstance {
    decl: &'static PluginDeclaration,
    vtable: &'static EnvironmentVTable,
    handle: NonNull<c_void>,
}

// SAFETY: as for `RobotInstance`: the plugin type is `Send`, and the instance is not `Sync`.
unsafe impl Send for EnvironmentInstance {}

impl EnvironmentInstance {
    /// Builds the scene of a new episode.
    pub fn reset(&mut self, setup: &EpisodeSetup) -> Result<(), CallError> {
        let abi = AbiEpisodeSetup {
            seed: setup.seed,
            split: match setup.split {
                Split::Train => AbiSplit::TRAIN,
                Split::Test => AbiSplit::TEST,
            },
            situation: setup.situation,
            has_instance: u8::from(setup.instance.is_some()),
            instance: setup.instance.unwrap_or(0),
        };
        let f = self.vtable.reset;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle, one call at a time (`&mut self`); `abi` outlives the call.
        unsafe { call(self.decl, |error| f(handle, &abi, error)) }
    }

    /// Captures this tick's frame; the buffers are copied and freed by the plugin.
    pub fn render(&mut self) -> Result<CameraFrame, CallError> {
        let mut out = AbiCameraFrame::EMPTY;
        let f = self.vtable.render;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle, one call at a time; `out` is writable.
        let result = unsafe { call(self.decl, |error| f(handle, &mut out, error)) };
        let (rgb, depth, seg) = (&out.rgb, &out.depth, &out.segmentation);
        let (rgb, depth, seg) = (
            (rgb.ptr, rgb.len),
            (depth.ptr, depth.len),
            (seg.ptr, seg.len),
        );
        let (width, height, intrinsics, camera_to_base, stamp) = (
            out.width,
            out.height,
            out.intrinsics,
            out.camera_to_base,
            out.stamp,
        );
        let labels = (out.has_labels != 0).then_some((out.labels.ptr, out.labels.len));
        // SAFETY: the labels are empty or allocated by the plugin in this call, and freed
        // with the frame below.
        let labels = labels.map(|(ptr, len)| unsafe { copy_labels(ptr, len) });
        let free_frame = self.vtable.free_frame;
        // SAFETY: the buffers are empty or allocated by the plugin in this call; each copy
        // frees nothing, the frame is freed once, below, by the library that made it.
        let copied = unsafe {
            (
                take_buf(rgb.0, rgb.1, "frame rgb", || ()),
                take_buf(depth.0, depth.1, "frame depth", || ()),
                take_buf(seg.0, seg.1, "frame segmentation", || ()),
            )
        };
        // SAFETY: the frame `render` wrote (or the empty one), freed once.
        unsafe { free_frame(out) };
        result?;
        let (rgb, depth, seg) = (copied.0?, copied.1?, copied.2?);
        let labels = labels.transpose()?;
        let pixels = width as usize * height as usize;
        if pixels == 0
            || rgb.len() != 3 * pixels
            || depth.len() != pixels
            || !(seg.is_empty() || seg.len() == pixels)
        {
            return Err(CallError::protocol(format!(
                "a {width}×{height} frame came with {} RGB bytes, {} depth and {} segmentation \
                 values (expected {}, {pixels} and 0 or {pixels}, with width, height > 0)",
                rgb.len(),
                depth.len(),
                seg.len(),
                3 * pixels
            )));
        }
        Ok(CameraFrame {
            width,
            height,
            rgb,
            depth,
            segmentation: (!seg.is_empty()).then_some(seg),
            labels,
            intrinsics,
            camera_to_base,
            stamp,
        })
    }

    /// Advances the world by `dt` seconds.
    pub fn step(&mut self, dt: f64) -> Result<(), CallError> {
        let f = self.vtable.step;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle, one call at a time.
        unsafe { call(self.decl, |error| f(handle, dt, error)) }
    }

    /// Evaluates the task's success predicate.
    pub fn status(&mut self) -> Result<TaskStatus, CallError> {
        let mut out = AbiTaskStatus::default();
        let f = self.vtable.status;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle, one call at a time; `out` is writable.
        unsafe { call(self.decl, |error| f(handle, &mut out, error)) }?;
        Ok(TaskStatus {
            success: out.success != 0,
            failed: out.failed != 0,
        })
    }

    /// Puts `robot` into the world; the joint backend it hands back, if any.
    pub fn connect_robot(
        &mut self,
        robot: &RobotRef<'_>,
    ) -> Result<Option<BackendInstance>, CallError> {
        let abi = AbiEnvRobot {
            urdf: AbiStr::new(robot.urdf),
            urdf_source: AbiStr::new(robot.urdf_source),
            tcp_link: AbiStr::new(robot.tcp_link),
            home_arm: robot.home_arm.as_ptr(),
            home_arm_len: robot.home_arm.len(),
            home_hand: robot.home_hand.as_ptr(),
            home_hand_len: robot.home_hand.len(),
            has_home_width: u8::from(robot.home_width.is_some()),
            home_width: robot.home_width.unwrap_or(0.0),
            control_period: robot.control_period,
        };
        let mut out = AbiJointBackend {
            handle: core::ptr::null_mut(),
            vtable: core::ptr::null(),
        };
        let f = self.vtable.connect_robot;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle, one call at a time; `abi` and its buffers outlive the call;
        // `out` is writable.
        unsafe { call(self.decl, |error| f(handle, &abi, &mut out, error)) }?;
        let Some(backend) = NonNull::new(out.handle) else {
            return Ok(None);
        };
        // SAFETY: a null or valid pointer to a static vtable of the library.
        let Some(vtable) = (unsafe { out.vtable.as_ref() }) else {
            return Err(CallError::protocol(
                "`connect_robot` returned a backend without a vtable",
            ));
        };
        Ok(Some(BackendInstance {
            decl: self.decl,
            vtable,
            handle: backend,
        }))
    }
}

impl Drop for EnvironmentInstance {
    fn drop(&mut self) {
        // SAFETY: the handle was made by this vtable's `create` and is destroyed once.
        unsafe { (self.vtable.destroy)(self.handle.as_ptr()) }
    }
}

/// Copies a frame's labels without freeing them (the frame's `free_frame` does).
///
/// # Safety
/// `ptr`/`len` must be empty or labels the plugin allocated for this frame, not yet freed.
unsafe fn copy_labels(
    ptr: *mut AbiSegmentLabel,
    len: usize,
) -> Result<Vec<SegmentLabel>, CallError> {
    if len == 0 {
        return Ok(Vec::new());
    }
    if ptr.is_null() || !ptr.is_aligned() {
        return Err(CallError::protocol(format!(
            "frame labels: null or misaligned buffer of length {len}"
        )));
    }
    // SAFETY: a live plugin allocation of `len` labels (contract), checked non-null and aligned.
    let labels = unsafe { std::slice::from_raw_parts(ptr, len) };
    labels
        .iter()
        .map(|l| {
            // SAFETY: the label strings are live plugin allocations of this frame; nothing is
            // freed here.
            let text = |s: &AbiString, what: &str| unsafe {
                take_buf(s.ptr, s.len, what, || ())
                    .map(|b| String::from_utf8_lossy(&b).into_owned())
            };
            Ok(SegmentLabel {
                object: text(&l.object, "label object")?,
                part: text(&l.part, "label part")?,
            })
        })
        .collect()
}

/// A joint backend an environment plugin handed back; destroyed on drop.
#[derive(Debug)]
pub struct BackendInstance {
    decl: &'static PluginDeclaration,
    vtable: &'static JointBackendVTable,
    handle: NonNull<c_void>,
}

// SAFETY: the plugin's backend type is `Send` (trait bound), and the instance is not `Sync`.
unsafe impl Send for BackendInstance {}

impl BackendInstance {
    /// The backend's name, for messages.
    pub fn name(&self) -> String {
        // SAFETY: static vtable data of a never-unloaded library.
        unsafe { static_str(&self.vtable.name) }
    }

    /// Current joint positions and velocities.
    pub fn read(&mut self) -> Result<(Vec<f64>, Vec<f64>), CallError> {
        let (mut q, mut qd) = (AbiF64Buf::EMPTY, AbiF64Buf::EMPTY);
        let f = self.vtable.read;
        let handle = self.handle.as_ptr();
        // SAFETY: a live backend, one call at a time; both outputs are writable.
        let result = unsafe { call(self.decl, |error| f(handle, &mut q, &mut qd, error)) };
        // SAFETY: the buffers are empty or allocated by the plugin in this call.
        let q = unsafe { take_f64(self.decl, q, "joint positions") };
        // SAFETY: as above.
        let qd = unsafe { take_f64(self.decl, qd, "joint velocities") };
        result?;
        Ok((q?, qd?))
    }

    /// Drives the joints towards `targets` for `dt` seconds.
    pub fn write(&mut self, targets: &[f64], dt: f64) -> Result<(), CallError> {
        let f = self.vtable.write;
        let handle = self.handle.as_ptr();
        // SAFETY: a live backend, one call at a time; `targets` outlives the call.
        unsafe {
            call(self.decl, |error| {
                f(handle, targets.as_ptr(), targets.len(), dt, error)
            })
        }
    }

    /// Puts the joints at `positions`, at rest.
    pub fn reset(&mut self, positions: &[f64]) -> Result<(), CallError> {
        let f = self.vtable.reset;
        let handle = self.handle.as_ptr();
        // SAFETY: a live backend, one call at a time; `positions` outlives the call.
        unsafe {
            call(self.decl, |error| {
                f(handle, positions.as_ptr(), positions.len(), error)
            })
        }
    }
}

impl Drop for BackendInstance {
    fn drop(&mut self) {
        // SAFETY: the handle was made by this library's `connect_robot` and is destroyed once.
        unsafe { (self.vtable.destroy)(self.handle.as_ptr()) }
    }
}
