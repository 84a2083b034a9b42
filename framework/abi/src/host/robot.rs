//! The host side of robot plugins: the factory behind a library's [`RobotVTable`], with the
//! static URDF and layout it declares, and live instances whose calls copy every plugin-owned
//! buffer into host memory and free it with the plugin's own `free_*` functions.

use core::ffi::c_void;
use std::ptr::NonNull;

use super::calls::{call, static_slice, static_str, take_buf, take_f32};
use super::error::CallError;
use super::library::{ExportInfo, Library, create_instance, export_info};
use super::params::HostParams;
use crate::robot::{GripperCommand, RobotCommand, RobotDefaults, StateRef};
use crate::types::robot::{
    AbiCommand, AbiF64Buf, AbiGripperMode, AbiPose, AbiRobotDescription, AbiRobotState,
    AbiTcpTarget, RobotVTable,
};
use crate::types::{AbiF32Buf, PluginDeclaration};

impl Library {
    /// The robot, if the library exports one.
    pub fn robot(&self) -> Option<RobotFactory> {
        // SAFETY: a null or valid pointer to a static vtable (checked declaration).
        let vtable = unsafe { self.decl.robot.as_ref() }?;
        Some(RobotFactory {
            decl: self.decl,
            vtable,
        })
    }
}

/// # Safety
/// As for `take_buf`, for a buffer of this plugin's `free_f64`.
pub(super) unsafe fn take_f64(
    decl: &PluginDeclaration,
    buf: AbiF64Buf,
    what: &str,
) -> Result<Vec<f64>, CallError> {
    let (ptr, len) = (buf.ptr, buf.len);
    // SAFETY: forwarded contract; `free_f64` is the allocating library's own.
    unsafe { take_buf(ptr, len, what, || (decl.free_f64)(buf)) }
}

/// One finger of the robot's gripper, copied from the vtable.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerInfo {
    /// The URDF joint name.
    pub joint: String,
    /// Joint position at width 0.
    pub offset: f64,
    /// Joint position per metre of opening.
    pub per_width: f64,
}

/// The robot's body as the library declares it: URDF text and layout.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotBody {
    /// The URDF document.
    pub urdf: String,
    /// Where the URDF came from, for messages.
    pub urdf_source: String,
    /// The TCP link; empty: the end of the longest chain.
    pub tcp_link: String,
    /// The gripper's fingers (empty: no gripper).
    pub fingers: Vec<FingerInfo>,
    /// Largest gripper opening, metres.
    pub max_width: f64,
}

/// Builds robot instances of a loaded library.
#[derive(Debug, Clone, Copy)]
pub struct RobotFactory {
    decl: &'static PluginDeclaration,
    vtable: &'static RobotVTable,
}

impl RobotFactory {
    /// Name, description and parameters.
    pub fn info(&self) -> ExportInfo {
        let v = self.vtable;
        // SAFETY: static vtable data of a never-unloaded library.
        unsafe { export_info(&v.name, &v.description, v.params, v.params_len) }
    }

    /// The URDF and layout the vtable declares.
    pub fn body(&self) -> RobotBody {
        let v = self.vtable;
        // SAFETY: static vtable data of a never-unloaded library.
        unsafe {
            RobotBody {
                urdf: static_str(&v.urdf),
                urdf_source: static_str(&v.urdf_source),
                tcp_link: static_str(&v.tcp_link),
                fingers: static_slice(v.fingers, v.fingers_len)
                    .iter()
                    .map(|f| FingerInfo {
                        joint: static_str(&f.joint),
                        offset: f.offset,
                        per_width: f.per_width,
                    })
                    .collect(),
                max_width: v.max_width,
            }
        }
    }

    /// Creates an instance from `params`, and reads its dimensions and defaults.
    pub fn create(&self, params: &HostParams) -> Result<RobotInstance, CallError> {
        // SAFETY: the vtable's own `create`.
        let handle = unsafe { create_instance(self.decl, self.vtable.create, params) }?;
        // From here on, dropping `instance` destroys the handle.
        let mut instance = RobotInstance {
            decl: self.decl,
            vtable: self.vtable,
            handle,
            defaults: RobotDefaults {
                state_dim: 0,
                action_dim: 0,
                control_period: 0.0,
                home_arm: Vec::new(),
                home_width: None,
                home_hand: Vec::new(),
            },
        };
        let mut out = AbiRobotDescription {
            state_dim: 0,
            action_dim: 0,
            control_period: 0.0,
            home_arm: AbiF64Buf::EMPTY,
            home_hand: AbiF64Buf::EMPTY,
            has_home_width: 0,
            home_width: 0.0,
        };
        let describe = self.vtable.describe;
        // SAFETY: a live handle of this vtable; `out` is writable.
        let result = unsafe {
            call(self.decl, |error| {
                describe(handle.as_ptr(), &mut out, error)
            })
        };
        // SAFETY: the buffers are empty or allocated by the plugin in this call.
        let home_arm = unsafe { take_f64(self.decl, out.home_arm, "home arm") };
        // SAFETY: as above.
        let home_hand = unsafe { take_f64(self.decl, out.home_hand, "home hand") };
        result?;
        instance.defaults = RobotDefaults {
            state_dim: out.state_dim,
            action_dim: out.action_dim,
            control_period: out.control_period,
            home_arm: home_arm?,
            home_width: (out.has_home_width != 0).then_some(out.home_width),
            home_hand: home_hand?,
        };
        Ok(instance)
    }
}

/// A live robot of a plugin library; destroyed on drop.
#[derive(Debug)]
pub struct RobotInstance {
    decl: &'static PluginDeclaration,
    vtable: &'static RobotVTable,
    handle: NonNull<c_void>,
    defaults: RobotDefaults,
}

// SAFETY: as for `FeatureExtractorInstance`: the plugin type is `Send`, and the instance is not
// `Sync`, so its calls (also the `&self` ones) never run concurrently.
unsafe impl Send for RobotInstance {}

/// The ABI form of a state, borrowing its buffers.
fn abi_state(state: &StateRef<'_>) -> AbiRobotState {
    AbiRobotState {
        joint_positions: state.joint_positions.as_ptr(),
        joint_positions_len: state.joint_positions.len(),
        joint_velocities: state.joint_velocities.as_ptr(),
        joint_velocities_len: state.joint_velocities.len(),
        hand_joints: state.hand_joints.as_ptr(),
        hand_joints_len: state.hand_joints.len(),
        ee_pose: state.ee_pose,
        has_gripper: u8::from(state.gripper_width.is_some()),
        gripper_width: state.gripper_width.unwrap_or(0.0),
        stamp: state.stamp,
    }
}

impl RobotInstance {
    /// Dimensions, home configuration and control period, read at creation.
    pub fn defaults(&self) -> &RobotDefaults {
        &self.defaults
    }

    /// Maps one action to a command from `state`.
    pub fn action_to_command(
        &mut self,
        action: &[f32],
        state: &StateRef<'_>,
    ) -> Result<RobotCommand, CallError> {
        let abi = abi_state(state);
        let mut out = AbiCommand {
            joint_targets: AbiF64Buf::EMPTY,
            hand_targets: AbiF64Buf::EMPTY,
            has_ee_target: 0,
            ee_target: AbiPose::default(),
            gripper: AbiGripperMode::NONE,
            gripper_value: 0.0,
        };
        let f = self.vtable.action_to_command;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle of this vtable, one call at a time (`&mut self`); the lent
        // buffers outlive the call; `out` is writable.
        let result = unsafe {
            call(self.decl, |error| {
                f(handle, action.as_ptr(), action.len(), &abi, &mut out, error)
            })
        };
        // SAFETY: the buffers are empty or allocated by the plugin in this call.
        let joint_targets = unsafe { take_f64(self.decl, out.joint_targets, "joint targets") };
        // SAFETY: as above.
        let hand_targets = unsafe { take_f64(self.decl, out.hand_targets, "hand targets") };
        result?;
        let gripper = match out.gripper {
            AbiGripperMode::NONE => None,
            AbiGripperMode::WIDTH => Some(GripperCommand::Width(out.gripper_value)),
            AbiGripperMode::EFFORT => Some(GripperCommand::Effort(out.gripper_value)),
            AbiGripperMode(other) => {
                return Err(CallError::protocol(format!(
                    "unknown gripper mode {other} in a command"
                )));
            }
        };
        Ok(RobotCommand {
            joint_targets: joint_targets?,
            hand_targets: hand_targets?,
            ee_target: (out.has_ee_target != 0).then_some(out.ee_target),
            gripper,
        })
    }

    /// The action that moves from `state` towards `target` in one tick.
    pub fn action_towards(
        &self,
        state: &StateRef<'_>,
        target: &AbiTcpTarget,
    ) -> Result<Vec<f32>, CallError> {
        let abi = abi_state(state);
        let mut out = AbiF32Buf::EMPTY;
        let f = self.vtable.action_towards;
        let handle = self.handle.as_ptr();
        // SAFETY: a live handle of this vtable; the instance is not `Sync`, so no other call
        // runs at the same time; the lent values outlive the call; `out` is writable.
        let result = unsafe { call(self.decl, |error| f(handle, &abi, target, &mut out, error)) };
        // SAFETY: `out` is empty or allocated by the plugin in this call.
        let action = unsafe { take_f32(self.decl, out, "action") };
        result?;
        action
    }
}

impl Drop for RobotInstance {
    fn drop(&mut self) {
        // SAFETY: the handle was made by this vtable's `create` and is destroyed once.
        unsafe { (self.vtable.destroy)(self.handle.as_ptr()) }
    }
}
