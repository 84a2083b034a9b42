//! The unsafe helpers under every call: reading the plugin's static data, copying
//! plugin-owned buffers into host memory (and giving them back to the plugin's `free_*`), and
//! turning a call's status and error into a `Result`.

use super::error::{CallError, CallErrorKind};
use crate::types::{AbiError, AbiF32Buf, AbiStatus, AbiStr, AbiString, PluginDeclaration};

/// A static slice of the plugin (declaration data); empty when null or misaligned.
///
/// # Safety
/// If non-null and aligned, `ptr` must point at `len` values that live forever.
pub(super) unsafe fn static_slice<T>(ptr: *const T, len: usize) -> &'static [T] {
    if len == 0 || ptr.is_null() || !ptr.is_aligned() {
        return &[];
    }
    // SAFETY: non-null and aligned; `len` values forever by the contract.
    unsafe { std::slice::from_raw_parts(ptr, len) }
}

/// A static string of the plugin.
///
/// # Safety
/// As for [`static_slice`].
pub(super) unsafe fn static_str(s: &AbiStr) -> String {
    // SAFETY: forwarded contract.
    String::from_utf8_lossy(unsafe { static_slice(s.ptr, s.len) }).into_owned()
}

/// Copies a plugin-owned string and frees it with the plugin's `free_string`.
///
/// # Safety
/// `s` must be empty or a string this plugin allocated and has not freed.
pub(super) unsafe fn take_string(decl: &PluginDeclaration, s: AbiString) -> String {
    let text = if s.ptr.is_null() || s.len == 0 {
        String::new()
    } else {
        // SAFETY: a live plugin allocation of `len` bytes (contract).
        let bytes = unsafe { std::slice::from_raw_parts(s.ptr, s.len) };
        String::from_utf8_lossy(bytes).into_owned()
    };
    // SAFETY: giving the allocation back to the library that made it, once.
    unsafe { (decl.free_string)(s) };
    text
}

/// Copies a plugin-owned buffer (checking it) and frees it with `free`.
///
/// # Safety
/// `ptr`/`len` must be empty or a buffer this plugin allocated; `free` releases it once.
pub(super) unsafe fn take_buf<T: Copy>(
    ptr: *mut T,
    len: usize,
    what: &str,
    free: impl FnOnce(),
) -> Result<Vec<T>, CallError> {
    let copied = if len == 0 {
        Ok(Vec::new())
    } else if ptr.is_null() || !ptr.is_aligned() {
        Err(CallError::protocol(format!(
            "{what}: null or misaligned buffer of length {len}"
        )))
    } else {
        // SAFETY: a live plugin allocation of `len` values (contract), checked non-null and
        // aligned above.
        Ok(unsafe { std::slice::from_raw_parts(ptr, len) }.to_vec())
    };
    free();
    copied
}

/// # Safety
/// As for [`take_buf`], for a buffer of this plugin's `free_f32`.
pub(super) unsafe fn take_f32(
    decl: &PluginDeclaration,
    buf: AbiF32Buf,
    what: &str,
) -> Result<Vec<f32>, CallError> {
    let (ptr, len) = (buf.ptr, buf.len);
    // SAFETY: forwarded contract; `free_f32` is the allocating library's own.
    unsafe { take_buf(ptr, len, what, || (decl.free_f32)(buf)) }
}

/// Calls into the plugin with a fresh [`AbiError`], turning its status into a `Result` and
/// freeing the error strings.
///
/// # Safety
/// `f` must make a call of `decl`'s library that follows the vtable contracts.
pub(super) unsafe fn call(
    decl: &PluginDeclaration,
    f: impl FnOnce(*mut AbiError) -> AbiStatus,
) -> Result<(), CallError> {
    let mut error = AbiError::EMPTY;
    let status = f(&mut error);
    // SAFETY: the strings are empty or allocated by the plugin for this call.
    let message = unsafe { take_string(decl, error.message) };
    // SAFETY: as above.
    let key = unsafe { take_string(decl, error.key) };
    let kind = match status {
        AbiStatus::OK => return Ok(()),
        AbiStatus::FAILED => CallErrorKind::Failed,
        AbiStatus::INVALID_PARAM => CallErrorKind::Param { key },
        AbiStatus::INVALID_INPUT => CallErrorKind::InvalidInput,
        AbiStatus::PANICKED => CallErrorKind::Panicked,
        AbiStatus(other) => {
            return Err(CallError::protocol(format!(
                "unknown status {other}: {message}"
            )));
        }
    };
    Err(CallError { kind, message })
}
