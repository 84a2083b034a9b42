//! The `extern "C"` functions behind every vtable, generic over the safe plugin traits, and the
//! `const` constructors of the vtables and the declaration that `export_plugin!` calls.
//!
//! Every shim runs the plugin's code inside [`std::panic::catch_unwind`]; a panic becomes
//! [`AbiStatus::PANICKED`] with the panic message, so unwinding never crosses the boundary.

use core::ffi::c_void;
use std::panic::{AssertUnwindSafe, catch_unwind};

use crate::plugin::{
    Error, ErrorKind, FeatureExtractor, FeaturesRef, ImageRef, KeypointProposer, MaskRef, ObsRef,
    Params, Policy,
};
use crate::types::env::EnvironmentVTable;
use crate::types::robot::{AbiF64Buf, RobotVTable};
use crate::types::{
    AbiActionChunk, AbiError, AbiExtractorInfo, AbiF32Buf, AbiFeatureView, AbiFeatures, AbiImage,
    AbiMask, AbiObsWindow, AbiParams, AbiPixel, AbiPixelBuf, AbiPolicyInfo, AbiStatus, AbiStr,
    AbiString, DeclarationHeader, FeatureExtractorVTable, KeypointProposerVTable,
    PluginDeclaration, PolicyVTable,
};

/// Hands a vector to the host as a pointer and length; reclaimed by [`free_boxed`].
pub(crate) fn into_raw_parts<T>(v: Vec<T>) -> (*mut T, usize) {
    if v.is_empty() {
        return (core::ptr::null_mut(), 0);
    }
    let boxed = v.into_boxed_slice();
    let len = boxed.len();
    (Box::into_raw(boxed).cast::<T>(), len)
}

/// Frees a buffer made by [`into_raw_parts`].
///
/// # Safety
/// `ptr`/`len` must come from [`into_raw_parts`] of this library and not have been freed.
pub(crate) unsafe fn free_boxed<T>(ptr: *mut T, len: usize) {
    if ptr.is_null() {
        return;
    }
    // SAFETY: by the contract, `ptr`/`len` are the parts of a `Box<[T]>` allocated here.
    drop(unsafe { Box::from_raw(core::ptr::slice_from_raw_parts_mut(ptr, len)) });
}

impl AbiString {
    /// Moves a string to the host (plugin side).
    pub(crate) fn from_string(s: String) -> Self {
        let (ptr, len) = into_raw_parts(s.into_bytes());
        Self { ptr, len }
    }
}

impl AbiF32Buf {
    /// Moves a buffer to the host (plugin side).
    pub(crate) fn from_vec(v: Vec<f32>) -> Self {
        let (ptr, len) = into_raw_parts(v);
        Self { ptr, len }
    }
}

impl AbiPixelBuf {
    /// Moves a buffer to the host (plugin side).
    pub(crate) fn from_vec(v: Vec<AbiPixel>) -> Self {
        let (ptr, len) = into_raw_parts(v);
        Self { ptr, len }
    }
}

/// Frees a string this plugin allocated.
///
/// # Safety
/// `s` must come from this library and be freed once.
#[doc(hidden)]
pub unsafe extern "C" fn free_string(s: AbiString) {
    // SAFETY: forwarded contract; strings are `Box<[u8]>` made by `into_raw_parts`.
    unsafe { free_boxed(s.ptr, s.len) }
}

/// Frees an `f32` buffer this plugin allocated.
///
/// # Safety
/// `buf` must come from this library and be freed once.
#[doc(hidden)]
pub unsafe extern "C" fn free_f32(buf: AbiF32Buf) {
    // SAFETY: forwarded contract; buffers are `Box<[f32]>` made by `into_raw_parts`.
    unsafe { free_boxed(buf.ptr, buf.len) }
}

/// Frees an `f64` buffer this plugin allocated.
///
/// # Safety
/// `buf` must come from this library and be freed once.
#[doc(hidden)]
pub unsafe extern "C" fn free_f64(buf: AbiF64Buf) {
    // SAFETY: forwarded contract; buffers are `Box<[f64]>` made by `into_raw_parts`.
    unsafe { free_boxed(buf.ptr, buf.len) }
}

impl AbiF64Buf {
    /// Moves a buffer to the host (plugin side).
    pub(crate) fn from_vec(v: Vec<f64>) -> Self {
        let (ptr, len) = into_raw_parts(v);
        Self { ptr, len }
    }
}

/// Frees a pixel buffer this plugin allocated.
///
/// # Safety
/// `buf` must come from this library and be freed once.
#[doc(hidden)]
pub unsafe extern "C" fn free_pixels(buf: AbiPixelBuf) {
    // SAFETY: forwarded contract; buffers are `Box<[AbiPixel]>` made by `into_raw_parts`.
    unsafe { free_boxed(buf.ptr, buf.len) }
}

/// The message of a panic payload.
pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic with a non-string payload".to_string()
    }
}

/// Runs `f`, catching panics, and reports its failure through `error`.
pub(crate) fn guard(error: *mut AbiError, f: impl FnOnce() -> Result<(), Error>) -> AbiStatus {
    let (status, message, key) = match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => return AbiStatus::OK,
        Ok(Err(e)) => {
            let (kind, message) = e.into_parts();
            match kind {
                ErrorKind::Failed => (AbiStatus::FAILED, message, String::new()),
                ErrorKind::Param { key } => (AbiStatus::INVALID_PARAM, message, key),
                ErrorKind::InvalidInput => (AbiStatus::INVALID_INPUT, message, String::new()),
            }
        }
        Err(payload) => {
            let message = panic_message(&*payload);
            // Dropping a payload may itself panic; that panic must not escape either.
            let _ = catch_unwind(AssertUnwindSafe(move || drop(payload)));
            (AbiStatus::PANICKED, message, String::new())
        }
    };
    if !error.is_null() && error.is_aligned() {
        // SAFETY: non-null and aligned; the host passes a writable `AbiError` (vtable contract).
        // `write` does not read or drop the previous (empty) contents.
        unsafe {
            error.write(AbiError {
                message: AbiString::from_string(message),
                key: AbiString::from_string(key),
            })
        };
    }
    status
}

/// Checks an output pointer of the host.
pub(crate) fn out_ptr<T>(out: *mut T, what: &str) -> Result<*mut T, Error> {
    if out.is_null() || !out.is_aligned() {
        return Err(Error::invalid_input(format!(
            "{what}: null or misaligned output pointer"
        )));
    }
    Ok(out)
}

/// The plugin object behind an instance handle.
///
/// # Safety
/// `instance` must be null or a handle made by [`create`] for this `T`, not yet destroyed, and
/// not used by another call at the same time.
pub(crate) unsafe fn instance<'a, T>(instance: *mut c_void) -> Result<&'a mut T, Error> {
    if instance.is_null() {
        return Err(Error::invalid_input("null instance handle"));
    }
    // SAFETY: by the contract, the handle is a live `Box<T>` this library leaked in `create`.
    Ok(unsafe { &mut *instance.cast::<T>() })
}

/// Shared body of every `create`: reads the params, builds `T`, leaks it into `*out`.
///
/// # Safety
/// The `create` contract: `params` lent for the call, `out` and `error` writable.
pub(crate) unsafe fn create<T>(
    params: *const AbiParams,
    out: *mut *mut c_void,
    error: *mut AbiError,
    build: fn(Params<'_>) -> Result<T, Error>,
) -> AbiStatus {
    guard(error, || {
        let out = out_ptr(out, "create")?;
        // SAFETY: the host lends `params` for this call.
        let params = unsafe { Params::from_abi(params) }?;
        let object = build(params)?;
        // SAFETY: `out` is non-null, aligned and writable (checked and by contract).
        unsafe { out.write(Box::into_raw(Box::new(object)).cast::<c_void>()) };
        Ok(())
    })
}

/// Shared body of every `destroy`.
///
/// # Safety
/// `handle` must be null or a live handle made by `create` for this `T`, destroyed once.
pub(crate) unsafe fn destroy<T>(handle: *mut c_void) {
    if handle.is_null() {
        return;
    }
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: by the contract the handle is a `Box<T>` leaked by `create`, freed once.
        drop(unsafe { Box::from_raw(handle.cast::<T>()) });
    }));
    if let Err(payload) = result {
        // Nothing to return the error to: report it and carry on.
        eprintln!(
            "skil plugin: panic while destroying an instance: {}",
            panic_message(&*payload)
        );
        let _ = catch_unwind(AssertUnwindSafe(move || drop(payload)));
    }
}

unsafe extern "C" fn fe_create<T: FeatureExtractor>(
    params: *const AbiParams,
    out: *mut *mut c_void,
    error: *mut AbiError,
) -> AbiStatus {
    // SAFETY: forwarded `create` contract.
    unsafe { create::<T>(params, out, error, T::create) }
}

unsafe extern "C" fn fe_destroy<T: FeatureExtractor>(handle: *mut c_void) {
    // SAFETY: forwarded `destroy` contract.
    unsafe { destroy::<T>(handle) }
}

unsafe extern "C" fn fe_info<T: FeatureExtractor>(
    handle: *mut c_void,
    out: *mut AbiExtractorInfo,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        let out = out_ptr(out, "info")?;
        let id = this.backbone_id();
        let feature_dim = this.feature_dim();
        // SAFETY: `out` is non-null, aligned and writable.
        unsafe {
            out.write(AbiExtractorInfo {
                model: AbiString::from_string(id.model),
                weights: AbiString::from_string(id.weights),
                feature_dim,
            })
        };
        Ok(())
    })
}

unsafe extern "C" fn fe_extract<T: FeatureExtractor>(
    handle: *mut c_void,
    image: *const AbiImage,
    out: *mut AbiFeatures,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        let out = out_ptr(out, "extract")?;
        // SAFETY: the host lends the image for this call.
        let image = unsafe { ImageRef::from_abi(image) }?;
        let (shape, data) = this.extract(image)?.into_parts();
        // SAFETY: `out` is non-null, aligned and writable.
        unsafe {
            out.write(AbiFeatures {
                shape,
                data: AbiF32Buf::from_vec(data),
            })
        };
        Ok(())
    })
}

unsafe extern "C" fn kp_create<T: KeypointProposer>(
    params: *const AbiParams,
    out: *mut *mut c_void,
    error: *mut AbiError,
) -> AbiStatus {
    // SAFETY: forwarded `create` contract.
    unsafe { create::<T>(params, out, error, T::create) }
}

unsafe extern "C" fn kp_destroy<T: KeypointProposer>(handle: *mut c_void) {
    // SAFETY: forwarded `destroy` contract.
    unsafe { destroy::<T>(handle) }
}

unsafe extern "C" fn kp_propose<T: KeypointProposer>(
    handle: *mut c_void,
    features: *const AbiFeatureView,
    mask: *const AbiMask,
    count: usize,
    seed: u64,
    out: *mut AbiPixelBuf,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        let out = out_ptr(out, "propose")?;
        // SAFETY: the host lends the feature map for this call.
        let features = unsafe { FeaturesRef::from_abi(features) }?;
        // SAFETY: the host lends the mask for this call.
        let mask = unsafe { MaskRef::from_abi(mask) }?;
        let pixels = this.propose(features, mask, count, seed)?;
        // SAFETY: `out` is non-null, aligned and writable.
        unsafe { out.write(AbiPixelBuf::from_vec(pixels)) };
        Ok(())
    })
}

unsafe extern "C" fn po_create<T: Policy>(
    params: *const AbiParams,
    out: *mut *mut c_void,
    error: *mut AbiError,
) -> AbiStatus {
    // SAFETY: forwarded `create` contract.
    unsafe { create::<T>(params, out, error, T::create) }
}

unsafe extern "C" fn po_destroy<T: Policy>(handle: *mut c_void) {
    // SAFETY: forwarded `destroy` contract.
    unsafe { destroy::<T>(handle) }
}

unsafe extern "C" fn po_info<T: Policy>(
    handle: *mut c_void,
    out: *mut AbiPolicyInfo,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        let out = out_ptr(out, "info")?;
        let info = this.info();
        // SAFETY: `out` is non-null, aligned and writable.
        unsafe { out.write(info) };
        Ok(())
    })
}

unsafe extern "C" fn po_reset<T: Policy>(handle: *mut c_void, error: *mut AbiError) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        this.reset()
    })
}

unsafe extern "C" fn po_act<T: Policy>(
    handle: *mut c_void,
    obs: *const AbiObsWindow,
    out: *mut AbiActionChunk,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        let out = out_ptr(out, "act")?;
        // SAFETY: the host lends the observation window for this call.
        let obs = unsafe { ObsRef::from_abi(obs) }?;
        let (dim, data) = this.act(obs)?.into_parts();
        // SAFETY: `out` is non-null, aligned and writable.
        unsafe {
            out.write(AbiActionChunk {
                dim,
                data: AbiF32Buf::from_vec(data),
            })
        };
        Ok(())
    })
}

impl FeatureExtractorVTable {
    /// The vtable of feature extractor `T` (used by [`export_plugin!`](crate::export_plugin)).
    pub const fn of<T: FeatureExtractor>() -> Self {
        Self {
            name: AbiStr::new(T::NAME),
            description: AbiStr::new(T::DESCRIPTION),
            params: T::PARAMS.as_ptr(),
            params_len: T::PARAMS.len(),
            create: fe_create::<T>,
            destroy: fe_destroy::<T>,
            info: fe_info::<T>,
            extract: fe_extract::<T>,
        }
    }
}

impl KeypointProposerVTable {
    /// The vtable of keypoint proposer `T` (used by [`export_plugin!`](crate::export_plugin)).
    pub const fn of<T: KeypointProposer>() -> Self {
        Self {
            name: AbiStr::new(T::NAME),
            description: AbiStr::new(T::DESCRIPTION),
            params: T::PARAMS.as_ptr(),
            params_len: T::PARAMS.len(),
            create: kp_create::<T>,
            destroy: kp_destroy::<T>,
            propose: kp_propose::<T>,
        }
    }
}

impl PolicyVTable {
    /// The vtable of policy `T` (used by [`export_plugin!`](crate::export_plugin)).
    pub const fn of<T: Policy>() -> Self {
        Self {
            name: AbiStr::new(T::NAME),
            description: AbiStr::new(T::DESCRIPTION),
            params: T::PARAMS.as_ptr(),
            params_len: T::PARAMS.len(),
            create: po_create::<T>,
            destroy: po_destroy::<T>,
            info: po_info::<T>,
            reset: po_reset::<T>,
            act: po_act::<T>,
        }
    }
}

impl PluginDeclaration {
    /// A declaration of this ABI version and layout with this library's `free_*` functions and
    /// the given vtables (null for kinds not exported). Used by
    /// [`export_plugin!`](crate::export_plugin).
    // One pointer per plugin kind, filled positionally by the export macro.
    #[allow(clippy::too_many_arguments)]
    pub const fn new(
        name: &'static str,
        description: &'static str,
        version: &'static str,
        feature_extractor: *const FeatureExtractorVTable,
        keypoint_proposer: *const KeypointProposerVTable,
        policy: *const PolicyVTable,
        robot: *const RobotVTable,
        environment: *const EnvironmentVTable,
    ) -> Self {
        Self {
            header: DeclarationHeader {
                abi_version: crate::ABI_VERSION,
                layout_hash: crate::LAYOUT_HASH,
            },
            name: AbiStr::new(name),
            description: AbiStr::new(description),
            version: AbiStr::new(version),
            free_string,
            free_f32,
            free_pixels,
            free_f64,
            feature_extractor,
            keypoint_proposer,
            policy,
            robot,
            environment,
        }
    }
}
