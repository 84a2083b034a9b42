//! The adapter from a shared library's robot (the ABI's `RobotVTable`) to [`Robot`]: its URDF
//! and layout become the [`RobotDescription`] the host builds the HAL, the model and the safety
//! guard from; states and commands cross as the ABI's flat values.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use skil_abi::host::{RobotBody, RobotInstance};
use skil_abi::{AbiPose, AbiTcpTarget, StateRef};

use super::call_error;
use crate::plugin::{PluginError, PluginKind, PluginResult, Robot, RobotInfo};
use crate::types::{
    Command, FingerLayout, GripperCommand, GripperLayout, ModelLayout, RobotDescription, RobotHome,
    RobotState, TcpTarget,
};

/// A robot of a shared library.
pub(super) struct DynRobot {
    info: RobotInfo,
    description: RobotDescription,
    instance: RobotInstance,
}

impl DynRobot {
    /// The robot `instance` of plugin `name`, whose library declares `body`.
    pub(super) fn new(name: String, body: &RobotBody, instance: RobotInstance) -> Self {
        let d = instance.defaults();
        let gripper = (!body.fingers.is_empty()).then(|| GripperLayout {
            fingers: body
                .fingers
                .iter()
                .map(|f| FingerLayout {
                    joint: f.joint.clone(),
                    offset: f.offset,
                    per_width: f.per_width,
                })
                .collect(),
            max_width: body.max_width,
        });
        let description = RobotDescription {
            urdf: body.urdf.clone(),
            urdf_source: if body.urdf_source.is_empty() {
                format!("<{name}>")
            } else {
                body.urdf_source.clone()
            },
            layout: ModelLayout {
                tcp_link: (!body.tcp_link.is_empty()).then(|| body.tcp_link.clone()),
                gripper,
            },
            home: RobotHome {
                arm: d.home_arm.clone(),
                gripper_width: d.home_width,
                hand: d.home_hand.clone(),
            },
            control_period: d.control_period,
        };
        let info = RobotInfo {
            name,
            state_dim: d.state_dim,
            action_dim: d.action_dim,
        };
        Self {
            info,
            description,
            instance,
        }
    }

    fn fail(&self, message: impl std::fmt::Display) -> PluginError {
        PluginError::failed(&self.info.name, message)
    }
}

pub(super) fn abi_pose(p: &Isometry3<f64>) -> AbiPose {
    let t = p.translation.vector;
    let q = p.rotation.coords; // [i, j, k, w]
    AbiPose::new([t.x, t.y, t.z], [q[0], q[1], q[2], q[3]])
}

/// The pose of an ABI pose; its quaternion is normalised (a zero one gives NaN, which the HAL
/// and the guard refuse as non-finite).
pub(super) fn pose(p: &AbiPose) -> Isometry3<f64> {
    let [x, y, z, w] = p.rotation;
    Isometry3::from_parts(
        Translation3::new(p.position[0], p.position[1], p.position[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    )
}

fn state_ref(state: &RobotState) -> StateRef<'_> {
    StateRef {
        joint_positions: &state.joint_positions,
        joint_velocities: &state.joint_velocities,
        hand_joints: &state.hand_joints,
        ee_pose: abi_pose(&state.ee_pose),
        gripper_width: state.gripper_width,
        stamp: state.stamp,
    }
}

impl Robot for DynRobot {
    fn info(&self) -> RobotInfo {
        self.info.clone()
    }

    fn description(&self) -> RobotDescription {
        self.description.clone()
    }

    fn action_to_command(&mut self, action: &[f32], state: &RobotState) -> PluginResult<Command> {
        if action.len() != self.info.action_dim {
            return Err(self.fail(format!(
                "action has {} values, the robot declares action dimension {}",
                action.len(),
                self.info.action_dim
            )));
        }
        let c = self
            .instance
            .action_to_command(action, &state_ref(state))
            .map_err(|e| call_error(&self.info.name, PluginKind::Robot, e))?;
        Ok(Command {
            joint_targets: c.joint_targets,
            hand_targets: c.hand_targets,
            ee_target: c.ee_target.as_ref().map(pose),
            gripper: c.gripper.map(|g| match g {
                skil_abi::GripperCommand::Width(w) => GripperCommand::Width(w),
                skil_abi::GripperCommand::Effort(e) => GripperCommand::Effort(e),
            }),
        })
    }

    fn action_towards(&self, state: &RobotState, target: &TcpTarget) -> PluginResult<Vec<f32>> {
        let target = AbiTcpTarget {
            pose: abi_pose(&target.pose),
            grip: target.grip,
        };
        let action = self
            .instance
            .action_towards(&state_ref(state), &target)
            .map_err(|e| call_error(&self.info.name, PluginKind::Robot, e))?;
        if action.len() != self.info.action_dim {
            return Err(self.fail(format!(
                "returned an action of {} values, the robot declares action dimension {}",
                action.len(),
                self.info.action_dim
            )));
        }
        Ok(action)
    }
}
