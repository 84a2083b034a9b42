//! The host side of feature extractor plugins: the factory behind a library's
//! [`FeatureExtractorVTable`] and its live instances.

use core::ffi::c_void;
use std::ptr::NonNull;

use super::calls::{call, take_f32, take_string};
use super::error::CallError;
use super::library::{ExportInfo, Library, create_instance, export_info};
use super::params::HostParams;
use crate::types::{
    AbiExtractorInfo, AbiF32Buf, AbiFeatureShape, AbiFeatures, AbiImage, AbiString,
    FeatureExtractorVTable, PluginDeclaration,
};

impl Library {
    /// The feature extractor, if the library exports one.
    pub fn feature_extractor(&self) -> Option<FeatureExtractorFactory> {
        // SAFETY: a null or valid pointer to a static vtable (checked declaration).
        let vtable = unsafe { self.decl.feature_extractor.as_ref() }?;
        Some(FeatureExtractorFactory {
            decl: self.decl,
            vtable,
        })
    }
}

/// Builds feature extractor instances of a loaded library.
#[derive(Debug, Clone, Copy)]
pub struct FeatureExtractorFactory {
    decl: &'static PluginDeclaration,
    vtable: &'static FeatureExtractorVTable,
}

impl FeatureExtractorFactory {
    /// Name, description and parameters.
    pub fn info(&self) -> ExportInfo {
        let v = self.vtable;
        // SAFETY: static vtable data of a never-unloaded library.
        unsafe { export_info(&v.name, &v.description, v.params, v.params_len) }
    }

    /// Creates an instance from `params`, and reads its backbone id and feature dimension.
    pub fn create(&self, params: &HostParams) -> Result<FeatureExtractorInstance, CallError> {
        // SAFETY: the vtable's own `create`.
        let handle = unsafe { create_instance(self.decl, self.vtable.create, params) }?;
        // From here on, dropping `instance` destroys the handle.
        let mut instance = FeatureExtractorInstance {
            decl: self.decl,
            vtable: self.vtable,
            handle,
            model: String::new(),
            weights: String::new(),
            feature_dim: 0,
        };
        let mut info = AbiExtractorInfo {
            model: AbiString::EMPTY,
            weights: AbiString::EMPTY,
            feature_dim: 0,
        };
        let info_fn = self.vtable.info;
        // SAFETY: a live handle of this vtable; `info` is writable.
        let result = unsafe {
            call(self.decl, |error| {
                info_fn(handle.as_ptr(), &mut info, error)
            })
        };
        // SAFETY: the strings are empty or allocated by the plugin in this call.
        instance.model = unsafe { take_string(self.decl, info.model) };
        // SAFETY: as above.
        instance.weights = unsafe { take_string(self.decl, info.weights) };
        result?;
        instance.feature_dim = info.feature_dim;
        Ok(instance)
    }
}

/// A feature map copied out of the plugin.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    /// The shape.
    pub shape: AbiFeatureShape,
    /// Row-major `grid_h × grid_w × dim` values.
    pub data: Vec<f32>,
}

/// A live feature extractor of a plugin library; destroyed on drop.
#[derive(Debug)]
pub struct FeatureExtractorInstance {
    decl: &'static PluginDeclaration,
    vtable: &'static FeatureExtractorVTable,
    handle: NonNull<c_void>,
    model: String,
    weights: String,
    feature_dim: usize,
}

// SAFETY: plugin types implement the `Send` plugin traits, and the `&mut self` methods let one
// call run at a time per instance; the declaration data is immutable.
unsafe impl Send for FeatureExtractorInstance {}

impl FeatureExtractorInstance {
    /// Model name of the backbone.
    pub fn model(&self) -> &str {
        &self.model
    }
    /// Fingerprint of the weights.
    pub fn weights(&self) -> &str {
        &self.weights
    }
    /// Feature dimension D.
    pub fn feature_dim(&self) -> usize {
        self.feature_dim
    }

    /// Extracts the feature map of a `height × width × 3` RGB image.
    pub fn extract(&mut self, width: u32, height: u32, rgb: &[u8]) -> Result<Features, CallError> {
        let image = AbiImage {
            width,
            height,
            data: rgb.as_ptr(),
            len: rgb.len(),
        };
        let mut out = AbiFeatures {
            shape: AbiFeatureShape {
                grid_h: 0,
                grid_w: 0,
                dim: 0,
                patch_size: 0,
                image_width: 0,
                image_height: 0,
            },
            data: AbiF32Buf::EMPTY,
        };
        let extract = self.vtable.extract;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle of this vtable, used by one call at a time (`&mut self`);
        // `image` and `rgb` outlive the call; `out` is writable.
        let result = unsafe { call(self.decl, |error| extract(handle, &image, &mut out, error)) };
        // SAFETY: `out.data` is empty or allocated by the plugin in this call.
        let data = unsafe { take_f32(self.decl, out.data, "feature map") };
        result?;
        Ok(Features {
            shape: out.shape,
            data: data?,
        })
    }
}

impl Drop for FeatureExtractorInstance {
    fn drop(&mut self) {
        // SAFETY: the handle was made by this vtable's `create` and is destroyed once.
        unsafe { (self.vtable.destroy)(self.handle.as_ptr()) }
    }
}
