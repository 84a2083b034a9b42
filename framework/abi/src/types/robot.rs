//! The `#[repr(C)]` types of robot plugins: poses, robot states, commands, TCP targets, the
//! robot's description and its vtable. A robot crosses the boundary as its URDF (static text of
//! the plugin), its TCP and gripper layout, its defaults and its action space; the host builds
//! the HAL, the kinematic model and the safety guard from them.

use core::ffi::c_void;

use crate::types::{AbiError, AbiF32Buf, AbiParamDoc, AbiParams, AbiStatus, AbiStr};

abi_code! {
    /// Which gripper command an [`AbiCommand`] carries.
    pub struct AbiGripperMode {
        /// No gripper command: the gripper stays as it is.
        const NONE = 0;
        /// [`AbiCommand::gripper_value`] is an opening in metres.
        const WIDTH = 1;
        /// [`AbiCommand::gripper_value`] is a normalised effort in [-1, 1] (−1 open, +1 closed).
        const EFFORT = 2;
    }
}

abi_struct! {
    /// A buffer of `f64` allocated by the plugin, freed by
    /// [`PluginDeclaration::free_f64`](crate::PluginDeclaration::free_f64).
    #[derive(Debug)]
    pub struct AbiF64Buf {
        /// First element (from a `Box<[f64]>` of the plugin); null when empty.
        pub ptr: *mut f64,
        /// Number of elements.
        pub len: usize,
    }
}

abi_struct! {
    /// A pose in the robot base frame: position in metres and a unit quaternion `[x, y, z, w]`.
    #[derive(Clone, Copy, Debug, PartialEq, Default)]
    pub struct AbiPose {
        /// Position, metres.
        pub position: [f64; 3],
        /// Orientation quaternion `[x, y, z, w]`.
        pub rotation: [f64; 4],
    }
}

abi_struct! {
    /// How one finger joint follows the gripper opening: `offset + per_width · width`
    /// (static data of the plugin).
    #[derive(Clone, Copy, Debug)]
    pub struct AbiFingerLayout {
        /// The URDF joint name.
        pub joint: AbiStr,
        /// Joint position at width 0.
        pub offset: f64,
        /// Joint position per metre of opening.
        pub per_width: f64,
    }
}

abi_struct! {
    /// What a robot instance reports about itself once, after `create`: dimensions, control
    /// period and home configuration. The buffers go back through `free_f64`.
    #[derive(Debug)]
    pub struct AbiRobotDescription {
        /// Length of the state vector a policy sees.
        pub state_dim: usize,
        /// Length of the robot's actions.
        pub action_dim: usize,
        /// Seconds per control tick.
        pub control_period: f64,
        /// Home arm joint positions, root first.
        pub home_arm: AbiF64Buf,
        /// Home hand joint positions (joints that are neither arm nor finger), URDF order.
        pub home_hand: AbiF64Buf,
        /// 1 when [`AbiRobotDescription::home_width`] holds the home gripper opening.
        pub has_home_width: u8,
        /// Home gripper opening, metres.
        pub home_width: f64,
    }
}

abi_struct! {
    /// A robot state lent by the host.
    #[derive(Clone, Copy, Debug)]
    pub struct AbiRobotState {
        /// Arm joint positions, root first.
        pub joint_positions: *const f64,
        /// Number of values at `joint_positions`.
        pub joint_positions_len: usize,
        /// Arm joint velocities.
        pub joint_velocities: *const f64,
        /// Number of values at `joint_velocities`.
        pub joint_velocities_len: usize,
        /// Hand joint positions.
        pub hand_joints: *const f64,
        /// Number of values at `hand_joints`.
        pub hand_joints_len: usize,
        /// TCP pose in the base frame.
        pub ee_pose: AbiPose,
        /// 1 when the robot has a gripper and `gripper_width` holds its opening.
        pub has_gripper: u8,
        /// Gripper opening, metres.
        pub gripper_width: f64,
        /// Seconds since the episode start.
        pub stamp: f64,
    }
}

abi_struct! {
    /// A command produced by the plugin; the buffers go back through `free_f64`.
    #[derive(Debug)]
    pub struct AbiCommand {
        /// Arm joint targets, root first.
        pub joint_targets: AbiF64Buf,
        /// Hand joint targets (empty: hold the hand).
        pub hand_targets: AbiF64Buf,
        /// 1 when `ee_target` holds the TCP pose the joint targets were solved for.
        pub has_ee_target: u8,
        /// The TCP pose the joint targets were solved for.
        pub ee_target: AbiPose,
        /// Which gripper command `gripper_value` is.
        pub gripper: AbiGripperMode,
        /// The gripper command's value.
        pub gripper_value: f64,
    }
}

abi_struct! {
    /// Where a scripted expert wants the TCP: a pose and a grip (0 open, 1 closed). Lent by the
    /// host.
    #[derive(Clone, Copy, Debug, PartialEq, Default)]
    pub struct AbiTcpTarget {
        /// TCP pose in the base frame.
        pub pose: AbiPose,
        /// How closed the gripper or hand should be, 0 to 1.
        pub grip: f64,
    }
}

abi_struct! {
    /// The vtable of a robot plugin. The URDF and layout are static data; instances are opaque
    /// handles made by `create` and released by `destroy`.
    #[derive(Debug)]
    pub struct RobotVTable {
        /// Name shown by `skil plugins`.
        pub name: AbiStr,
        /// One line on what it does.
        pub description: AbiStr,
        /// First parameter doc.
        pub params: *const AbiParamDoc,
        /// Number of parameter docs.
        pub params_len: usize,
        /// The URDF document.
        pub urdf: AbiStr,
        /// Where the URDF came from, for messages.
        pub urdf_source: AbiStr,
        /// The TCP link; empty: the end of the longest chain.
        pub tcp_link: AbiStr,
        /// First finger of the parallel gripper (none: no gripper).
        pub fingers: *const AbiFingerLayout,
        /// Number of fingers.
        pub fingers_len: usize,
        /// Largest gripper opening, metres.
        pub max_width: f64,
        /// Builds an instance from its parameters into `*out`.
        pub create: unsafe extern "C" fn(
            params: *const AbiParams,
            out: *mut *mut c_void,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Releases an instance.
        pub destroy: unsafe extern "C" fn(instance: *mut c_void),
        /// Writes the instance's dimensions and defaults into `*out`.
        pub describe: unsafe extern "C" fn(
            instance: *mut c_void,
            out: *mut AbiRobotDescription,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// Maps `action_len` action values at `action` to a command from `*state`, into `*out`.
        pub action_to_command: unsafe extern "C" fn(
            instance: *mut c_void,
            action: *const f32,
            action_len: usize,
            state: *const AbiRobotState,
            out: *mut AbiCommand,
            error: *mut AbiError,
        ) -> AbiStatus,
        /// The action that moves from `*state` towards `*target` in one tick, into `*out`.
        pub action_towards: unsafe extern "C" fn(
            instance: *mut c_void,
            state: *const AbiRobotState,
            target: *const AbiTcpTarget,
            out: *mut AbiF32Buf,
            error: *mut AbiError,
        ) -> AbiStatus,
    }
}

// SAFETY: immutable static data of the plugin, as for `PluginDeclaration`.
unsafe impl Sync for RobotVTable {}

impl AbiF64Buf {
    /// The empty buffer (null pointer); freeing it is a no-op.
    pub const EMPTY: Self = Self {
        ptr: core::ptr::null_mut(),
        len: 0,
    };
}

impl AbiFingerLayout {
    /// Finger joint `joint` at `offset + per_width · width`.
    pub const fn new(joint: &'static str, offset: f64, per_width: f64) -> Self {
        Self {
            joint: AbiStr::new(joint),
            offset,
            per_width,
        }
    }
}

impl AbiPose {
    /// A pose at `position` with orientation quaternion `rotation = [x, y, z, w]`.
    pub const fn new(position: [f64; 3], rotation: [f64; 4]) -> Self {
        Self { position, rotation }
    }
}
