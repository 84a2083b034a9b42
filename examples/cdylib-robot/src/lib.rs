//! # skil-example-cdylib-robot
//!
//! A third-party robot for SKIL built as a shared library that depends on `skil-abi` alone: a
//! small three-joint arm (`urdf/arm3.urdf`: base yaw, shoulder and elbow pitch, no gripper)
//! whose actions are absolute joint targets. A task spec names the library by path,
//! `[robot] plugin = "target/debug/libskil_example_cdylib_robot.so"`; the host builds the HAL,
//! the kinematic model, the simulated arm and the safety guard from the URDF, so actions
//! outside the joint limits or into the table are refused by the guard, not by this crate.
//!
//! `action_towards` (what scripted experts call) solves the arm's position IK in closed form.
//!
//! The library also exports an environment, [`Reach`] (`[task] environment = "<same path>"`):
//! a world of its own that moves the arm's joints through the joint backend it hands the host.

pub mod reach;

pub use reach::{GOAL, KinematicJoints, Reach, pixel_under};

use skil_abi::{
    AbiParamDoc, Error, Params, Robot, RobotCommand, RobotDefaults, StateRef, TcpTarget,
};

/// Height of the shoulder above the base, metres.
pub const SHOULDER_HEIGHT: f64 = 0.1;
/// Shoulder to elbow, metres.
pub const UPPER_ARM: f64 = 0.3;
/// Elbow to tool, metres.
pub const FOREARM: f64 = 0.25;
/// Configuration at configure and reset: the tool about 0.34 m out and 0.4 m up.
pub const HOME: [f64; 3] = [0.0, 0.3, 1.2];
/// Joint limits `[lower, upper]` as in the URDF (IK results are clamped into them).
pub const LIMITS: [[f64; 2]; 3] = [[-2.9, 2.9], [-1.6, 1.6], [-2.5, 2.5]];

/// The arm with its control period.
#[derive(Debug, Clone, PartialEq)]
pub struct Arm3 {
    control_period: f64,
}

/// The tool position of joint configuration `q` (forward kinematics in closed form).
pub fn tool_position(q: &[f64; 3]) -> [f64; 3] {
    let [yaw, a, b] = *q;
    let r = UPPER_ARM * a.sin() + FOREARM * (a + b).sin();
    let z = SHOULDER_HEIGHT + UPPER_ARM * a.cos() + FOREARM * (a + b).cos();
    [r * yaw.cos(), r * yaw.sin(), z]
}

/// Joint positions that put the tool at `p` (or as near as the arm reaches), within the limits.
pub fn joints_for(p: [f64; 3]) -> [f64; 3] {
    let yaw = p[1].atan2(p[0]);
    let r = p[0].hypot(p[1]);
    let dz = p[2] - SHOULDER_HEIGHT;
    let cos_b = ((r * r + dz * dz - UPPER_ARM * UPPER_ARM - FOREARM * FOREARM)
        / (2.0 * UPPER_ARM * FOREARM))
        .clamp(-1.0, 1.0);
    let b = cos_b.acos();
    let a = r.atan2(dz) - (FOREARM * b.sin()).atan2(UPPER_ARM + FOREARM * b.cos());
    let mut q = [yaw, a, b];
    for (x, [lo, hi]) in q.iter_mut().zip(LIMITS) {
        *x = x.clamp(lo, hi);
    }
    q
}

impl Robot for Arm3 {
    const NAME: &'static str = "arm3";
    const DESCRIPTION: &'static str =
        "a three-joint arm from a shared library: absolute joint-target actions, no gripper";
    const PARAMS: &'static [AbiParamDoc] = &[AbiParamDoc::new(
        "control_period",
        "float, seconds",
        "0.1",
        "time of one control tick",
    )];
    const URDF: &'static str = include_str!("../urdf/arm3.urdf");
    const URDF_SOURCE: &'static str = "examples/cdylib-robot/urdf/arm3.urdf";
    const TCP_LINK: &'static str = "tool";

    fn create(mut params: Params<'_>) -> Result<Self, Error> {
        let control_period = params.f64("control_period", 0.1)?;
        if !(control_period.is_finite() && control_period > 0.0) {
            return Err(Error::param(
                "control_period",
                format!("must be a number > 0, got {control_period}"),
            ));
        }
        params.finish()?;
        Ok(Self { control_period })
    }

    fn defaults(&self) -> RobotDefaults {
        RobotDefaults {
            // TCP position (3) + quaternion (4).
            state_dim: 7,
            action_dim: 3,
            control_period: self.control_period,
            home_arm: HOME.to_vec(),
            home_width: None,
            home_hand: Vec::new(),
        }
    }

    /// `[yaw, shoulder, elbow]` radians become the joint targets as they are: the host's guard
    /// checks them against the URDF.
    fn action_to_command(
        &mut self,
        action: &[f32],
        state: StateRef<'_>,
    ) -> Result<RobotCommand, Error> {
        if action.len() != 3 {
            return Err(Error::new(format!(
                "action has {} values, expected 3 joint targets [yaw, shoulder, elbow]",
                action.len()
            )));
        }
        if state.joint_positions.len() != 3 {
            return Err(Error::invalid_input(format!(
                "state has {} joint positions, the arm has 3",
                state.joint_positions.len()
            )));
        }
        Ok(RobotCommand {
            joint_targets: action.iter().map(|x| f64::from(*x)).collect(),
            ..RobotCommand::default()
        })
    }

    /// The joint targets of the target's position (its orientation and grip are ignored: three
    /// joints place the tool, they cannot also orient it).
    fn action_towards(&self, _: StateRef<'_>, target: TcpTarget) -> Result<Vec<f32>, Error> {
        Ok(joints_for(target.pose.position)
            .iter()
            .map(|x| *x as f32)
            .collect())
    }
}

skil_abi::export_plugin! {
    name: "arm3",
    description: "a three-joint arm and a kinematic world to reach a goal in",
    robot: Arm3,
    environment: Reach,
}

#[cfg(test)]
mod tests {
    use super::*;
    use skil_abi::{AbiPose, ParamValue};

    fn state(q: &[f64]) -> StateRef<'_> {
        StateRef {
            joint_positions: q,
            joint_velocities: &[0.0; 3],
            hand_joints: &[],
            ee_pose: AbiPose::default(),
            gripper_width: None,
            stamp: 0.0,
        }
    }

    #[test]
    fn ik_reaches_reachable_targets() {
        let arm = Arm3::create(Params::from_entries(vec![], "")).unwrap();
        for p in [[0.35, 0.1, 0.3], [0.2, -0.25, 0.15], [0.0, 0.4, 0.45]] {
            let target = TcpTarget {
                pose: AbiPose::new(p, [0.0, 0.0, 0.0, 1.0]),
                grip: 0.0,
            };
            let a = arm.action_towards(state(&HOME), target).unwrap();
            let q = [f64::from(a[0]), f64::from(a[1]), f64::from(a[2])];
            let got = tool_position(&q);
            let err: f64 = (0..3).map(|i| (got[i] - p[i]).powi(2)).sum::<f64>().sqrt();
            assert!(err < 1e-5, "{p:?} → {q:?} → {got:?}");
        }
    }

    #[test]
    fn actions_are_joint_targets_and_params_are_checked() {
        let mut arm = Arm3::create(Params::from_entries(vec![], "")).unwrap();
        let c = arm
            .action_to_command(&[0.5, -0.25, 1.0], state(&HOME))
            .unwrap();
        assert_eq!(c.joint_targets, vec![0.5, -0.25, 1.0]);
        assert!(arm.action_to_command(&[0.5], state(&HOME)).is_err());
        let bad = Params::from_entries(vec![("control_period", ParamValue::Float(-1.0))], "");
        let err = Arm3::create(bad).unwrap_err();
        assert!(err.to_string().contains("`control_period`"), "{err}");
    }
}
