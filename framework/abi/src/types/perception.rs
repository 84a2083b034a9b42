//! The types of feature extractors and keypoint proposers: images, masks, feature maps and
//! their shape, the extractor's info, and the two vtables.

use core::ffi::c_void;

#[cfg(doc)]
use super::PluginDeclaration;
use super::common::{
    AbiError, AbiF32Buf, AbiParamDoc, AbiParams, AbiPixelBuf, AbiStatus, AbiStr, AbiString,
};

abi_struct! {
    /// An 8-bit RGB image lent by the host: `height × width × 3` bytes, row-major.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiImage {
        /// Width in pixels.
        pub width: u32,
        /// Height in pixels.
        pub height: u32,
        /// First byte.
        pub data: *const u8,
        /// Number of bytes (`width × height × 3`).
        pub len: usize,
    }
}

abi_struct! {
    /// A binary mask lent by the host: `height × width` bytes, row-major, non-zero = selected.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiMask {
        /// Width in pixels.
        pub width: u32,
        /// Height in pixels.
        pub height: u32,
        /// First byte.
        pub data: *const u8,
        /// Number of bytes (`width × height`).
        pub len: usize,
    }
}

abi_struct! {
    /// Shape of a feature map: a `grid_h × grid_w × dim` grid of `patch_size`-pixel patches
    /// describing an `image_width × image_height` image.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub struct AbiFeatureShape {
        /// Rows of the patch grid.
        pub grid_h: usize,
        /// Columns of the patch grid.
        pub grid_w: usize,
        /// Feature dimension D.
        pub dim: usize,
        /// Patch size in input pixels.
        pub patch_size: u32,
        /// Width of the image the map describes.
        pub image_width: u32,
        /// Height of the image the map describes.
        pub image_height: u32,
    }
}

abi_struct! {
    /// A feature map lent by the host (input of a keypoint proposer).
    #[derive(Clone, Copy, Debug)]
    pub struct AbiFeatureView {
        /// The shape.
        pub shape: AbiFeatureShape,
        /// First value of the row-major `grid_h × grid_w × dim` buffer.
        pub data: *const f32,
        /// Number of values.
        pub len: usize,
    }
}

abi_struct! {
    /// A feature map produced by the plugin (output of a feature extractor); `data` goes back
    /// through [`PluginDeclaration::free_f32`].
    #[derive(Debug)]
    pub struct AbiFeatures {
        /// The shape.
        pub shape: AbiFeatureShape,
        /// The row-major `grid_h × grid_w × dim` values.
        pub data: AbiF32Buf,
    }
}

abi_struct! {
    /// Static facts about a feature extractor instance; the strings go back through
    /// [`PluginDeclaration::free_string`].
    #[derive(Debug)]
    pub struct AbiExtractorInfo {
        /// Model name.
        pub model: AbiString,
        /// Fingerprint of the weights.
        pub weights: AbiString,
        /// Feature dimension D.
        pub feature_dim: usize,
    }
}

abi_struct! {
    /// The vtable of a feature extractor. Instances are opaque handles made by `create` and
    /// released by `destroy`.
    #[derive(Debug)]
    pub struct FeatureExtractorVTable {
        /// Name shown by `skil plugins`.
        pub name: AbiStr,
        /// One line on what it does.
        pub description: AbiStr,
        /// First parameter doc.
        pub params: *const AbiParamDoc,
        /// Number of parameter docs.
        pub params_len: usize,
        /// Builds an instance from its parameters into `*out`.
        pub create: unsafe extern "C" fn(
            params: *const AbiParams,
            out: *mut *mut c_void,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Releases an instance.
        pub destroy: unsafe extern "C" fn(instance: *mut c_void),
        /// Writes the instance's backbone id and feature dimension into `*out`.
        pub info: unsafe extern "C" fn(
            instance: *mut c_void,
            out: *mut AbiExtractorInfo,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Extracts the feature map of `*image` into `*out`.
        pub extract: unsafe extern "C" fn(
            instance: *mut c_void,
            image: *const AbiImage,
            out: *mut AbiFeatures,
            error: *mut AbiError,
        ) -> AbiStatus,
    }
}

abi_struct! {
    /// The vtable of a keypoint proposer.
    #[derive(Debug)]
    pub struct KeypointProposerVTable {
        /// Name shown by `skil plugins`.
        pub name: AbiStr,
        /// One line on what it does.
        pub description: AbiStr,
        /// First parameter doc.
        pub params: *const AbiParamDoc,
        /// Number of parameter docs.
        pub params_len: usize,
        /// Builds an instance from its parameters into `*out`.
        pub create: unsafe extern "C" fn(
            params: *const AbiParams,
            out: *mut *mut c_void,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Releases an instance.
        pub destroy: unsafe extern "C" fn(instance: *mut c_void),
        /// Proposes `count` pixels inside `*mask` from `*features`, seeded by `seed`, into `*out`.
        pub propose: unsafe extern "C" fn(
            instance: *mut c_void,
            features: *const AbiFeatureView,
            mask: *const AbiMask,
            count: usize,
            seed: u64,
            out: *mut AbiPixelBuf,
            error: *mut AbiError,
        ) -> AbiStatus,
    }
}

impl AbiFeatureShape {
    /// `grid_h × grid_w × dim`, or `None` on overflow.
    pub fn values(&self) -> Option<usize> {
        self.grid_h.checked_mul(self.grid_w)?.checked_mul(self.dim)
    }
}
