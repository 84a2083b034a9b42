//! Robot state (what the HAL reports) and commands (what it is told to do).
//!
//! As in ros2_control, state interfaces and command interfaces are separate types: a policy's
//! action is mapped by the robot plugin to a [`Command`], which the safety guard checks before the
//! HAL executes it.

use nalgebra::Isometry3;

/// What a robot reports each tick.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    /// Joint positions in URDF order of the actuated joints: radians (revolute) or metres
    /// (prismatic).
    pub joint_positions: Vec<f64>,
    /// Joint velocities in the same order, rad/s or m/s.
    pub joint_velocities: Vec<f64>,
    /// Pose of the tool centre point (TCP) in the robot base frame.
    pub ee_pose: Isometry3<f64>,
    /// Gripper opening in metres between the fingers, for parallel grippers.
    pub gripper_width: Option<f64>,
    /// Hand joint positions (radians) for dexterous hands, empty otherwise.
    pub hand_joints: Vec<f64>,
    /// Time of the reading in seconds since the start of the episode.
    pub stamp: f64,
}

impl RobotState {
    /// A state with `dof` joints at zero and the TCP at the base origin.
    pub fn zeros(dof: usize) -> Self {
        Self {
            joint_positions: vec![0.0; dof],
            joint_velocities: vec![0.0; dof],
            ee_pose: Isometry3::identity(),
            gripper_width: None,
            hand_joints: Vec::new(),
            stamp: 0.0,
        }
    }

    /// The default policy input: TCP position (m), TCP orientation as a unit quaternion
    /// `[x, y, z, w]`, gripper width (if any) and hand joints, as f32.
    pub fn vector(&self) -> Vec<f32> {
        let t = self.ee_pose.translation.vector;
        let q = self.ee_pose.rotation.coords; // [i, j, k, w]
        t.iter()
            .chain(q.iter())
            .copied()
            .chain(self.gripper_width)
            .chain(self.hand_joints.iter().copied())
            .map(|x| x as f32)
            .collect()
    }
}

/// Where a scripted expert (or a teleoperator) wants the tool to be: the robot plugin turns it
/// into one action of its own action space ([`crate::plugin::Robot::action_towards`]), so the
/// expert drives every robot through the same action semantics as a policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TcpTarget {
    /// TCP pose in the base frame. Robots whose actions carry no orientation ignore its rotation.
    pub pose: Isometry3<f64>,
    /// How closed the gripper or hand should be: 0 fully open, 1 fully closed.
    pub grip: f64,
}

/// A gripper command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GripperCommand {
    /// Move the fingers to this opening, metres.
    Width(f64),
    /// A normalised effort in [-1, 1] (MetaWorld's convention: −1 open, +1 close).
    Effort(f64),
}

/// What the HAL is asked to do for one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// Arm joint position targets (radians / metres), URDF order of the actuated arm joints.
    pub joint_targets: Vec<f64>,
    /// Hand joint position targets for dexterous hands, empty otherwise.
    pub hand_targets: Vec<f64>,
    /// The TCP pose the joint targets were solved for, when the command came from a Cartesian
    /// action (kept so the guard can check the workspace box without re-running FK).
    pub ee_target: Option<Isometry3<f64>>,
    /// Gripper command, if the robot has a gripper.
    pub gripper: Option<GripperCommand>,
}

impl Command {
    /// A command that holds the joints of `state` and leaves the gripper as it is.
    pub fn hold(state: &RobotState) -> Self {
        Self {
            joint_targets: state.joint_positions.clone(),
            hand_targets: state.hand_joints.clone(),
            ee_target: Some(state.ee_pose),
            gripper: state.gripper_width.map(GripperCommand::Width),
        }
    }

    /// Whether every number in the command is finite.
    pub fn is_finite(&self) -> bool {
        let pose_ok = self.ee_target.is_none_or(|p| {
            p.translation.vector.iter().all(|x| x.is_finite())
                && p.rotation.coords.iter().all(|x| x.is_finite())
        });
        let grip_ok = match self.gripper {
            Some(GripperCommand::Width(x) | GripperCommand::Effort(x)) => x.is_finite(),
            None => true,
        };
        pose_ok
            && grip_ok
            && self
                .joint_targets
                .iter()
                .chain(&self.hand_targets)
                .all(|x| x.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_vector_layout() {
        let mut s = RobotState::zeros(7);
        s.ee_pose = Isometry3::translation(0.1, 0.2, 0.3);
        s.gripper_width = Some(0.04);
        let v = s.vector();
        assert_eq!(v, vec![0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0, 0.04]);
    }

    #[test]
    fn nan_command_is_not_finite() {
        let mut c = Command::hold(&RobotState::zeros(2));
        assert!(c.is_finite());
        c.joint_targets[1] = f64::NAN;
        assert!(!c.is_finite());
    }
}
