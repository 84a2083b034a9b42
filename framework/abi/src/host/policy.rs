//! The host side of policy plugins: the factory behind a library's [`PolicyVTable`], its live
//! instances, the observation window lent to them and the action chunk copied back.

use core::ffi::c_void;
use std::ptr::NonNull;

use super::calls::{call, take_f32};
use super::error::CallError;
use super::library::{ExportInfo, Library, create_instance, export_info};
use super::params::HostParams;
use crate::types::{
    AbiActionChunk, AbiF32Buf, AbiObsWindow, AbiPolicyInfo, PluginDeclaration, PolicyVTable,
};

impl Library {
    /// The policy, if the library exports one.
    pub fn policy(&self) -> Option<PolicyFactory> {
        // SAFETY: a null or valid pointer to a static vtable (checked declaration).
        let vtable = unsafe { self.decl.policy.as_ref() }?;
        Some(PolicyFactory {
            decl: self.decl,
            vtable,
        })
    }
}

/// An observation window lent to a policy, flattened, oldest frame first.
#[derive(Debug, Clone, Copy)]
pub struct ObsInput<'a> {
    /// Number of frames T.
    pub frames: usize,
    /// Length S of each robot state.
    pub state_dim: usize,
    /// Number of keypoints N (0 without descriptors).
    pub keypoints: usize,
    /// `T × S` state values.
    pub state: &'a [f32],
    /// `T × N × (N + 3)` descriptor values.
    pub descriptors: &'a [f32],
    /// `T` stamps in seconds.
    pub stamps: &'a [f64],
}

/// An action chunk copied out of the plugin.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionOutput {
    /// Action dimension A.
    pub dim: usize,
    /// Row-major `steps × dim` values.
    pub data: Vec<f32>,
}

/// Builds policy instances of a loaded library.
#[derive(Debug, Clone, Copy)]
pub struct PolicyFactory {
    decl: &'static PluginDeclaration,
    vtable: &'static PolicyVTable,
}

impl PolicyFactory {
    /// Name, description and parameters.
    pub fn info(&self) -> ExportInfo {
        let v = self.vtable;
        // SAFETY: static vtable data of a never-unloaded library.
        unsafe { export_info(&v.name, &v.description, v.params, v.params_len) }
    }

    /// Creates an instance from `params`, and reads its horizons and dimensions.
    pub fn create(&self, params: &HostParams) -> Result<PolicyInstance, CallError> {
        // SAFETY: the vtable's own `create`.
        let handle = unsafe { create_instance(self.decl, self.vtable.create, params) }?;
        let mut instance = PolicyInstance {
            decl: self.decl,
            vtable: self.vtable,
            handle,
            info: AbiPolicyInfo::default(),
        };
        let mut info = AbiPolicyInfo::default();
        let info_fn = self.vtable.info;
        // SAFETY: a live handle of this vtable; `info` is writable.
        unsafe {
            call(self.decl, |error| {
                info_fn(handle.as_ptr(), &mut info, error)
            })
        }?;
        instance.info = info;
        Ok(instance)
    }
}

/// A live policy of a plugin library; destroyed on drop.
#[derive(Debug)]
pub struct PolicyInstance {
    decl: &'static PluginDeclaration,
    vtable: &'static PolicyVTable,
    handle: NonNull<c_void>,
    info: AbiPolicyInfo,
}

// SAFETY: as for `FeatureExtractorInstance`.
unsafe impl Send for PolicyInstance {}

impl PolicyInstance {
    /// Horizons and dimensions, read at creation.
    pub fn info(&self) -> AbiPolicyInfo {
        self.info
    }

    /// Clears per-episode state.
    pub fn reset(&mut self) -> Result<(), CallError> {
        let reset = self.vtable.reset;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle of this vtable, one call at a time (`&mut self`).
        unsafe { call(self.decl, |error| reset(handle, error)) }
    }

    /// The actions to execute next.
    pub fn act(&mut self, obs: ObsInput<'_>) -> Result<ActionOutput, CallError> {
        let window = AbiObsWindow {
            frames: obs.frames,
            state_dim: obs.state_dim,
            state: obs.state.as_ptr(),
            state_len: obs.state.len(),
            keypoints: obs.keypoints,
            descriptors: obs.descriptors.as_ptr(),
            descriptors_len: obs.descriptors.len(),
            stamps: obs.stamps.as_ptr(),
            stamps_len: obs.stamps.len(),
        };
        let mut out = AbiActionChunk {
            dim: 0,
            data: AbiF32Buf::EMPTY,
        };
        let act = self.vtable.act;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle of this vtable, one call at a time (`&mut self`); the lent
        // buffers outlive the call; `out` is writable.
        let result = unsafe { call(self.decl, |error| act(handle, &window, &mut out, error)) };
        // SAFETY: `out.data` is empty or allocated by the plugin in this call.
        let data = unsafe { take_f32(self.decl, out.data, "action chunk") };
        result?;
        Ok(ActionOutput {
            dim: out.dim,
            data: data?,
        })
    }
}

impl Drop for PolicyInstance {
    fn drop(&mut self) {
        // SAFETY: the handle was made by this vtable's `create` and is destroyed once.
        unsafe { (self.vtable.destroy)(self.handle.as_ptr()) }
    }
}
