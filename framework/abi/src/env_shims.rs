//! The `extern "C"` functions behind [`EnvironmentVTable`] and [`JointBackendVTable`], generic
//! over the safe [`Environment`] and [`JointBackend`] traits, and their `const` constructors.
//! Like every shim they catch panics at the boundary.

use core::ffi::c_void;

use crate::Environment;
use crate::env::{EpisodeSetup, JointBackend, RobotRef};
use crate::plugin::{Error, lent_slice};
use crate::shims::{create, destroy, free_boxed, guard, instance, into_raw_parts, out_ptr};
use crate::types::env::{
    AbiCameraFrame, AbiEnvRobot, AbiEpisodeSetup, AbiJointBackend, AbiLabelBuf, AbiSegmentLabel,
    AbiTaskStatus, AbiU8Buf, AbiU16Buf, EnvironmentVTable, JointBackendVTable,
};
use crate::types::robot::AbiF64Buf;
use crate::types::{AbiError, AbiF32Buf, AbiParams, AbiStatus, AbiStr, AbiString};

unsafe extern "C" fn en_create<T: Environment>(
    params: *const AbiParams,
    out: *mut *mut c_void,
    error: *mut AbiError,
) -> AbiStatus {
    // SAFETY: forwarded `create` contract.
    unsafe { create::<T>(params, out, error, T::create) }
}

unsafe extern "C" fn en_destroy<T: Environment>(handle: *mut c_void) {
    // SAFETY: forwarded `destroy` contract.
    unsafe { destroy::<T>(handle) }
}

unsafe extern "C" fn en_reset<T: Environment>(
    handle: *mut c_void,
    setup: *const AbiEpisodeSetup,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        // SAFETY: the host lends the setup for the call.
        let setup = unsafe { EpisodeSetup::from_abi(setup) }?;
        this.reset(setup)
    })
}

unsafe extern "C" fn en_render<T: Environment>(
    handle: *mut c_void,
    out: *mut AbiCameraFrame,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        let out = out_ptr(out, "render")?;
        let f = this.render()?;
        let pixels = f.width as usize * f.height as usize;
        let seg_len = f.segmentation.as_ref().map_or(pixels, Vec::len);
        if f.rgb.len() != 3 * pixels || f.depth.len() != pixels || seg_len != pixels {
            return Err(Error::new(format!(
                "a {}×{} frame needs {} RGB bytes and {pixels} depth and segmentation values, \
                 the environment made {}, {} and {seg_len}",
                f.width,
                f.height,
                3 * pixels,
                f.rgb.len(),
                f.depth.len()
            )));
        }
        let (rgb, rgb_len) = into_raw_parts(f.rgb);
        let (seg, seg_len) = into_raw_parts(f.segmentation.unwrap_or_default());
        let has_labels = u8::from(f.labels.is_some());
        let labels: Vec<AbiSegmentLabel> = f
            .labels
            .unwrap_or_default()
            .into_iter()
            .map(|l| AbiSegmentLabel {
                object: AbiString::from_string(l.object),
                part: AbiString::from_string(l.part),
            })
            .collect();
        let (labels, labels_len) = into_raw_parts(labels);
        // SAFETY: `out` is non-null, aligned and writable.
        unsafe {
            out.write(AbiCameraFrame {
                width: f.width,
                height: f.height,
                rgb: AbiU8Buf {
                    ptr: rgb,
                    len: rgb_len,
                },
                depth: AbiF32Buf::from_vec(f.depth),
                segmentation: AbiU16Buf {
                    ptr: seg,
                    len: seg_len,
                },
                has_labels,
                labels: AbiLabelBuf {
                    ptr: labels,
                    len: labels_len,
                },
                intrinsics: f.intrinsics,
                camera_to_base: f.camera_to_base,
                stamp: f.stamp,
            })
        };
        Ok(())
    })
}

/// Frees the buffers of a frame this library's `render` made.
///
/// # Safety
/// `frame` must come from this library's `render` and be freed once.
unsafe extern "C" fn en_free_frame(frame: AbiCameraFrame) {
    // SAFETY: forwarded contract; the buffers are `Box<[_]>` made by `into_raw_parts`.
    unsafe {
        free_boxed(frame.rgb.ptr, frame.rgb.len);
        free_boxed(frame.depth.ptr, frame.depth.len);
        free_boxed(frame.segmentation.ptr, frame.segmentation.len);
        if !frame.labels.ptr.is_null() {
            let labels = core::ptr::slice_from_raw_parts_mut(frame.labels.ptr, frame.labels.len);
            for l in &*labels {
                free_boxed(l.object.ptr, l.object.len);
                free_boxed(l.part.ptr, l.part.len);
            }
            free_boxed(frame.labels.ptr, frame.labels.len);
        }
    }
}

unsafe extern "C" fn en_step<T: Environment>(
    handle: *mut c_void,
    dt: f64,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        this.step(dt)
    })
}

unsafe extern "C" fn en_status<T: Environment>(
    handle: *mut c_void,
    out: *mut AbiTaskStatus,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        let out = out_ptr(out, "status")?;
        let s = this.status()?;
        // SAFETY: `out` is non-null, aligned and writable.
        unsafe {
            out.write(AbiTaskStatus {
                success: u8::from(s.success),
                failed: u8::from(s.failed),
            })
        };
        Ok(())
    })
}

unsafe extern "C" fn en_connect_robot<T: Environment>(
    handle: *mut c_void,
    robot: *const AbiEnvRobot,
    out: *mut AbiJointBackend,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        let out = out_ptr(out, "connect_robot")?;
        // SAFETY: the host lends the robot for the call.
        let robot = unsafe { RobotRef::from_abi(robot) }?;
        let backend = this.connect_robot(robot)?;
        let handle = backend.map_or(core::ptr::null_mut(), |b| {
            Box::into_raw(Box::new(b)).cast::<c_void>()
        });
        // SAFETY: `out` is non-null, aligned and writable.
        unsafe {
            out.write(AbiJointBackend {
                handle,
                vtable: &<BackendOf<T::Backend>>::VTABLE,
            })
        };
        Ok(())
    })
}

/// Holds the static vtable of backend type `B` (a generic `static` is not allowed).
struct BackendOf<B>(core::marker::PhantomData<B>);

impl<B: JointBackend> BackendOf<B> {
    const VTABLE: JointBackendVTable = JointBackendVTable::of::<B>();
}

unsafe extern "C" fn jb_destroy<B: JointBackend>(handle: *mut c_void) {
    // SAFETY: forwarded `destroy` contract: the handle is a `Box<B>` leaked by
    // `connect_robot`.
    unsafe { destroy::<B>(handle) }
}

unsafe extern "C" fn jb_read<B: JointBackend>(
    handle: *mut c_void,
    positions: *mut AbiF64Buf,
    velocities: *mut AbiF64Buf,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live backend of this vtable, one call at a time.
        let this = unsafe { instance::<B>(handle) }?;
        let positions = out_ptr(positions, "read positions")?;
        let velocities = out_ptr(velocities, "read velocities")?;
        let (q, qd) = this.read()?;
        // SAFETY: both are non-null, aligned and writable.
        unsafe {
            positions.write(AbiF64Buf::from_vec(q));
            velocities.write(AbiF64Buf::from_vec(qd));
        }
        Ok(())
    })
}

unsafe extern "C" fn jb_write<B: JointBackend>(
    handle: *mut c_void,
    targets: *const f64,
    len: usize,
    dt: f64,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live backend of this vtable, one call at a time.
        let this = unsafe { instance::<B>(handle) }?;
        // SAFETY: the host lends `len` values at `targets` for the call.
        let targets = unsafe { lent_slice(targets, len, "targets") }?;
        this.write(targets, dt)
    })
}

unsafe extern "C" fn jb_reset<B: JointBackend>(
    handle: *mut c_void,
    positions: *const f64,
    len: usize,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live backend of this vtable, one call at a time.
        let this = unsafe { instance::<B>(handle) }?;
        // SAFETY: the host lends `len` values at `positions` for the call.
        let positions = unsafe { lent_slice(positions, len, "positions") }?;
        this.reset(positions)
    })
}

impl JointBackendVTable {
    /// The vtable of joint backend `B`.
    pub const fn of<B: JointBackend>() -> Self {
        Self {
            name: AbiStr::new(B::NAME),
            destroy: jb_destroy::<B>,
            read: jb_read::<B>,
            write: jb_write::<B>,
            reset: jb_reset::<B>,
        }
    }
}

impl EnvironmentVTable {
    /// The vtable of environment `T` (used by [`export_plugin!`](crate::export_plugin)).
    pub const fn of<T: Environment>() -> Self {
        Self {
            name: AbiStr::new(T::NAME),
            description: AbiStr::new(T::DESCRIPTION),
            params: T::PARAMS.as_ptr(),
            params_len: T::PARAMS.len(),
            create: en_create::<T>,
            destroy: en_destroy::<T>,
            reset: en_reset::<T>,
            render: en_render::<T>,
            free_frame: en_free_frame,
            step: en_step::<T>,
            status: en_status::<T>,
            connect_robot: en_connect_robot::<T>,
        }
    }
}
