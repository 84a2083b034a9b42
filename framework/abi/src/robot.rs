//! The plugin side of robot plugins: the safe [`Robot`] trait, the state view its methods
//! receive and the command they return.
//!
//! A robot plugin is its URDF (static text, e.g. `include_str!`), where its TCP and gripper are,
//! its defaults (home configuration, control period) and its action space. The host builds the
//! HAL (lifecycle, state and command interfaces, joint backend), the kinematic model and the
//! safety guard from the URDF, exactly as for the robots compiled into SKIL.

use crate::plugin::{Error, Params, lent_slice};
use crate::types::AbiParamDoc;
use crate::types::robot::{AbiFingerLayout, AbiPose, AbiRobotState, AbiTcpTarget};

/// A pose in the robot base frame: position (metres) and unit quaternion `[x, y, z, w]`.
pub type Pose = AbiPose;

/// Where a scripted expert wants the TCP (see [`Robot::action_towards`]).
pub type TcpTarget = AbiTcpTarget;

/// One finger of a parallel gripper (see [`Robot::FINGERS`]).
pub type FingerLayout = AbiFingerLayout;

/// A robot state lent by the host: what the HAL read this tick.
#[derive(Debug, Clone, Copy)]
pub struct StateRef<'a> {
    /// Arm joint positions, root first.
    pub joint_positions: &'a [f64],
    /// Arm joint velocities.
    pub joint_velocities: &'a [f64],
    /// Hand joint positions (empty without a hand).
    pub hand_joints: &'a [f64],
    /// TCP pose in the base frame.
    pub ee_pose: Pose,
    /// Gripper opening in metres, for robots with a gripper.
    pub gripper_width: Option<f64>,
    /// Seconds since the episode start.
    pub stamp: f64,
}

impl<'a> StateRef<'a> {
    /// # Safety
    /// `state`, if non-null and aligned, must point at an [`AbiRobotState`] whose buffers are
    /// valid for `'a`.
    pub(crate) unsafe fn from_abi(state: *const AbiRobotState) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let s = unsafe { crate::plugin::lent_ref(state, "state") }?;
        // SAFETY: the host lends the buffer with its length for the call.
        let joint_positions =
            unsafe { lent_slice(s.joint_positions, s.joint_positions_len, "state.joints") }?;
        // SAFETY: as above.
        let joint_velocities = unsafe {
            lent_slice(
                s.joint_velocities,
                s.joint_velocities_len,
                "state.velocities",
            )
        }?;
        // SAFETY: as above.
        let hand_joints = unsafe { lent_slice(s.hand_joints, s.hand_joints_len, "state.hand") }?;
        Ok(Self {
            joint_positions,
            joint_velocities,
            hand_joints,
            ee_pose: s.ee_pose,
            gripper_width: (s.has_gripper != 0).then_some(s.gripper_width),
            stamp: s.stamp,
        })
    }
}

/// A gripper command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GripperCommand {
    /// Move the fingers to this opening, metres.
    Width(f64),
    /// A normalised effort in [-1, 1]: −1 open, +1 closed.
    Effort(f64),
}

/// What the robot is asked to do for one tick; the host's HAL and safety guard check it
/// against the URDF before anything moves.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotCommand {
    /// Arm joint targets, root first.
    pub joint_targets: Vec<f64>,
    /// Hand joint targets; empty holds the hand.
    pub hand_targets: Vec<f64>,
    /// The TCP pose the joint targets were solved for, if they came from a Cartesian action.
    pub ee_target: Option<Pose>,
    /// The gripper command, if any.
    pub gripper: Option<GripperCommand>,
}

/// A robot instance's dimensions and defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotDefaults {
    /// Length of the state vector a policy sees (TCP position 3 + quaternion 4, plus the
    /// gripper opening and hand joints when present).
    pub state_dim: usize,
    /// Length of the robot's actions.
    pub action_dim: usize,
    /// Seconds per control tick.
    pub control_period: f64,
    /// Home arm joint positions, root first.
    pub home_arm: Vec<f64>,
    /// Home gripper opening, metres (robots with a gripper).
    pub home_width: Option<f64>,
    /// Home hand joint positions (empty without a hand).
    pub home_hand: Vec<f64>,
}

/// A robot plugin, implemented safely by a plugin and exported with
/// [`export_plugin!`](crate::export_plugin). The host-side `Robot` trait of skil-core wraps it,
/// and the host's HAL runs it.
pub trait Robot: Sized + Send + 'static {
    /// Name shown by `skil plugins`.
    const NAME: &'static str;
    /// One line on what it does.
    const DESCRIPTION: &'static str;
    /// Its parameters.
    const PARAMS: &'static [AbiParamDoc];
    /// The URDF document (the host builds the kinematic model, the collision model of the safety
    /// guard and the simulated robot from it).
    const URDF: &'static str;
    /// Where the URDF came from, for error messages.
    const URDF_SOURCE: &'static str;
    /// The TCP link; empty picks the end of the longest chain.
    const TCP_LINK: &'static str = "";
    /// The finger joints of a parallel gripper; empty without one.
    const FINGERS: &'static [FingerLayout] = &[];
    /// Largest gripper opening, metres (ignored without fingers).
    const MAX_WIDTH: f64 = 0.0;
    /// Builds an instance from its parameters (call [`Params::finish`] to reject unknown keys).
    fn create(params: Params<'_>) -> Result<Self, Error>;
    /// Dimensions, home configuration and control period.
    fn defaults(&self) -> RobotDefaults;
    /// Maps one action to a command, given the current state.
    fn action_to_command(
        &mut self,
        action: &[f32],
        state: StateRef<'_>,
    ) -> Result<RobotCommand, Error>;
    /// The action that moves from `state` towards `target` in one control tick (scripted
    /// experts). Robots without such a mapping refuse, as the default does.
    fn action_towards(&self, state: StateRef<'_>, target: TcpTarget) -> Result<Vec<f32>, Error> {
        let _ = (state, target);
        Err(Error::new(format!(
            "robot `{}` cannot turn a TCP target into an action",
            Self::NAME
        )))
    }
}
