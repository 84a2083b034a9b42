//! The host side of keypoint proposer plugins: the factory behind a library's
//! [`KeypointProposerVTable`], its live instances, and the feature map and mask lent to them.

use core::ffi::c_void;
use std::ptr::NonNull;

use super::calls::{call, take_buf};
use super::error::CallError;
use super::library::{ExportInfo, Library, create_instance, export_info};
use super::params::HostParams;
use crate::types::{
    AbiFeatureShape, AbiFeatureView, AbiMask, AbiPixel, AbiPixelBuf, KeypointProposerVTable,
    PluginDeclaration,
};

impl Library {
    /// The keypoint proposer, if the library exports one.
    pub fn keypoint_proposer(&self) -> Option<KeypointProposerFactory> {
        // SAFETY: a null or valid pointer to a static vtable (checked declaration).
        let vtable = unsafe { self.decl.keypoint_proposer.as_ref() }?;
        Some(KeypointProposerFactory {
            decl: self.decl,
            vtable,
        })
    }
}

/// A feature map lent to a proposer.
#[derive(Debug, Clone, Copy)]
pub struct FeatureInput<'a> {
    /// The shape.
    pub shape: AbiFeatureShape,
    /// Row-major `grid_h × grid_w × dim` values.
    pub data: &'a [f32],
}

/// A mask lent to a proposer.
#[derive(Debug, Clone, Copy)]
pub struct MaskInput<'a> {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major flags, `width × height`.
    pub data: &'a [bool],
}

/// Builds keypoint proposer instances of a loaded library.
#[derive(Debug, Clone, Copy)]
pub struct KeypointProposerFactory {
    decl: &'static PluginDeclaration,
    vtable: &'static KeypointProposerVTable,
}

impl KeypointProposerFactory {
    /// Name, description and parameters.
    pub fn info(&self) -> ExportInfo {
        let v = self.vtable;
        // SAFETY: static vtable data of a never-unloaded library.
        unsafe { export_info(&v.name, &v.description, v.params, v.params_len) }
    }

    /// Creates an instance from `params`.
    pub fn create(&self, params: &HostParams) -> Result<KeypointProposerInstance, CallError> {
        // SAFETY: the vtable's own `create`.
        let handle = unsafe { create_instance(self.decl, self.vtable.create, params) }?;
        Ok(KeypointProposerInstance {
            decl: self.decl,
            vtable: self.vtable,
            handle,
        })
    }
}

/// A live keypoint proposer of a plugin library; destroyed on drop.
#[derive(Debug)]
pub struct KeypointProposerInstance {
    decl: &'static PluginDeclaration,
    vtable: &'static KeypointProposerVTable,
    handle: NonNull<c_void>,
}

// SAFETY: as for `FeatureExtractorInstance`.
unsafe impl Send for KeypointProposerInstance {}

impl KeypointProposerInstance {
    /// Proposes `count` pixels inside `mask` from `features`, seeded by `seed`.
    pub fn propose(
        &mut self,
        features: FeatureInput<'_>,
        mask: MaskInput<'_>,
        count: usize,
        seed: u64,
    ) -> Result<Vec<AbiPixel>, CallError> {
        let view = AbiFeatureView {
            shape: features.shape,
            data: features.data.as_ptr(),
            len: features.data.len(),
        };
        let abi_mask = AbiMask {
            width: mask.width,
            height: mask.height,
            // A `bool` is one byte holding 0 or 1, so the flags read as the ABI's `u8`s.
            data: mask.data.as_ptr().cast::<u8>(),
            len: mask.data.len(),
        };
        let mut out = AbiPixelBuf::EMPTY;
        let propose = self.vtable.propose;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle of this vtable, one call at a time (`&mut self`); the lent
        // buffers outlive the call; `out` is writable.
        let result = unsafe {
            call(self.decl, |error| {
                propose(handle, &view, &abi_mask, count, seed, &mut out, error)
            })
        };
        let (ptr, len) = (out.ptr, out.len);
        let free = self.decl.free_pixels;
        // SAFETY: `out` is empty or allocated by the plugin in this call; freed by its own
        // `free_pixels`, once.
        let pixels = unsafe { take_buf(ptr, len, "pixels", || free(out)) };
        result?;
        pixels
    }
}

impl Drop for KeypointProposerInstance {
    fn drop(&mut self) {
        // SAFETY: the handle was made by this vtable's `create` and is destroyed once.
        unsafe { (self.vtable.destroy)(self.handle.as_ptr()) }
    }
}
