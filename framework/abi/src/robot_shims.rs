//! The `extern "C"` functions behind [`RobotVTable`], generic over the safe [`Robot`] trait,
//! and its `const` constructor. Like every shim they catch panics at the boundary.

use core::ffi::c_void;

use crate::plugin::lent_slice;
use crate::robot::{GripperCommand, Robot, StateRef};
use crate::shims::{create, destroy, guard, instance, out_ptr};
use crate::types::robot::{
    AbiCommand, AbiF64Buf, AbiGripperMode, AbiRobotDescription, AbiRobotState, AbiTcpTarget,
    RobotVTable,
};
use crate::types::{AbiError, AbiF32Buf, AbiParams, AbiStatus, AbiStr};

unsafe extern "C" fn ro_create<T: Robot>(
    params: *const AbiParams,
    out: *mut *mut c_void,
    error: *mut AbiError,
) -> AbiStatus {
    // SAFETY: forwarded `create` contract.
    unsafe { create::<T>(params, out, error, T::create) }
}

unsafe extern "C" fn ro_destroy<T: Robot>(handle: *mut c_void) {
    // SAFETY: forwarded `destroy` contract.
    unsafe { destroy::<T>(handle) }
}

unsafe extern "C" fn ro_describe<T: Robot>(
    handle: *mut c_void,
    out: *mut AbiRobotDescription,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        let out = out_ptr(out, "describe")?;
        let d = this.defaults();
        // SAFETY: `out` is non-null, aligned and writable.
        unsafe {
            out.write(AbiRobotDescription {
                state_dim: d.state_dim,
                action_dim: d.action_dim,
                control_period: d.control_period,
                home_arm: AbiF64Buf::from_vec(d.home_arm),
                home_hand: AbiF64Buf::from_vec(d.home_hand),
                has_home_width: u8::from(d.home_width.is_some()),
                home_width: d.home_width.unwrap_or(0.0),
            })
        };
        Ok(())
    })
}

unsafe extern "C" fn ro_action_to_command<T: Robot>(
    handle: *mut c_void,
    action: *const f32,
    action_len: usize,
    state: *const AbiRobotState,
    out: *mut AbiCommand,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        let out = out_ptr(out, "action_to_command")?;
        // SAFETY: the host lends `action_len` values at `action` for the call.
        let action = unsafe { lent_slice(action, action_len, "action") }?;
        // SAFETY: the host lends the state for the call.
        let state = unsafe { StateRef::from_abi(state) }?;
        let c = this.action_to_command(action, state)?;
        let (gripper, gripper_value) = match c.gripper {
            None => (AbiGripperMode::NONE, 0.0),
            Some(GripperCommand::Width(w)) => (AbiGripperMode::WIDTH, w),
            Some(GripperCommand::Effort(e)) => (AbiGripperMode::EFFORT, e),
        };
        // SAFETY: `out` is non-null, aligned and writable.
        unsafe {
            out.write(AbiCommand {
                joint_targets: AbiF64Buf::from_vec(c.joint_targets),
                hand_targets: AbiF64Buf::from_vec(c.hand_targets),
                has_ee_target: u8::from(c.ee_target.is_some()),
                ee_target: c.ee_target.unwrap_or_default(),
                gripper,
                gripper_value,
            })
        };
        Ok(())
    })
}

unsafe extern "C" fn ro_action_towards<T: Robot>(
    handle: *mut c_void,
    state: *const AbiRobotState,
    target: *const AbiTcpTarget,
    out: *mut AbiF32Buf,
    error: *mut AbiError,
) -> AbiStatus {
    guard(error, || {
        // SAFETY: the host passes a live handle of this vtable, one call at a time.
        let this = unsafe { instance::<T>(handle) }?;
        let out = out_ptr(out, "action_towards")?;
        // SAFETY: the host lends the state for the call.
        let state = unsafe { StateRef::from_abi(state) }?;
        // SAFETY: the host lends the target for the call.
        let target = *unsafe { crate::plugin::lent_ref(target, "target") }?;
        let action = this.action_towards(state, target)?;
        // SAFETY: `out` is non-null, aligned and writable.
        unsafe { out.write(AbiF32Buf::from_vec(action)) };
        Ok(())
    })
}

impl RobotVTable {
    /// The vtable of robot `T` (used by [`export_plugin!`](crate::export_plugin)).
    pub const fn of<T: Robot>() -> Self {
        Self {
            name: AbiStr::new(T::NAME),
            description: AbiStr::new(T::DESCRIPTION),
            params: T::PARAMS.as_ptr(),
            params_len: T::PARAMS.len(),
            urdf: AbiStr::new(T::URDF),
            urdf_source: AbiStr::new(T::URDF_SOURCE),
            tcp_link: AbiStr::new(T::TCP_LINK),
            fingers: T::FINGERS.as_ptr(),
            fingers_len: T::FINGERS.len(),
            max_width: T::MAX_WIDTH,
            create: ro_create::<T>,
            destroy: ro_destroy::<T>,
            describe: ro_describe::<T>,
            action_to_command: ro_action_to_command::<T>,
            action_towards: ro_action_towards::<T>,
        }
    }
}
