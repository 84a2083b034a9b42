//! The `human-hand` action space: the pinch point's absolute pose and opening, mapped in closed
//! form onto the hand's virtual joints (a floating hand needs no iterative IK).

use std::f64::consts::{PI, TAU};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use skil_core::plugin::{
    ParamDoc, ParamReader, PluginError, PluginResult, Registry, Robot, RobotInfo, kind,
};
use skil_core::types::{
    Command, GripperCommand, RobotDescription, RobotHome, RobotState, TcpTarget,
};
use skil_hal::{
    POSE_ACTION_DIM, backend_param, check_home, common_param_docs, joint_vector_param, pose_action,
    positive_param, read_pose_action,
};
use skil_kinematics::RobotModel;

use super::{HOME, MAX_WIDTH, NAME, URDF, URDF_PATH};

/// The plugin's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct HumanHandConfig {
    /// Seconds per control tick.
    pub control_period: f64,
    /// Virtual joints `[x, y, z, yaw, pitch, roll]` at configure and reset.
    pub home: [f64; 6],
    /// Pinch opening at configure and reset, metres.
    pub home_width: f64,
}

impl Default for HumanHandConfig {
    fn default() -> Self {
        Self {
            control_period: 0.1,
            home: HOME,
            home_width: MAX_WIDTH,
        }
    }
}

fn param_docs() -> Vec<ParamDoc> {
    let mut docs = vec![
        ParamDoc::new(
            "home",
            "array of 6 floats: x y z (m), yaw pitch roll (rad)",
            "[0.30, 0.05, 0.45, 0, 0, 0]",
            "the pinch point's start pose (fingertips down at zero angles)",
        ),
        ParamDoc::new(
            "home_pose",
            "array of 7 floats: x y z (m), qx qy qz qw",
            "none",
            "the pinch point's start pose in the base frame, instead of `home` (the simulator \
             starts the hand where the spec's robot starts its TCP)",
        ),
        ParamDoc::new(
            "home_width",
            "float, metres",
            "0.09",
            "pinch opening at configure and reset",
        ),
    ];
    docs.extend(common_param_docs());
    docs
}

impl HumanHandConfig {
    /// Reads `[robot.params]`, checking `home` against `model`'s limits; errors name the key.
    pub fn from_params(params: &toml::Table, model: &RobotModel) -> PluginResult<Self> {
        let d = Self::default();
        let mut p = ParamReader::new(params, "robot.params");
        let control_period = positive_param(&mut p, "control_period", d.control_period)?;
        let home = joint_vector_param(&mut p, "home", &d.home, &model.arm_limits())?;
        let mut home: [f64; 6] = home
            .try_into()
            .map_err(|_| p.invalid("home", "expected 6 joint values"))?;
        if let Some(pose) = p.f64_array_opt("home_pose")? {
            let [x, y, z, qx, qy, qz, qw] = pose[..] else {
                return Err(p.invalid(
                    "home_pose",
                    format!(
                        "expected 7 values [x, y, z, qx, qy, qz, qw], found {}",
                        pose.len()
                    ),
                ));
            };
            let q = Quaternion::new(qw, qx, qy, qz);
            if !(q.norm() > 1e-6 && pose.iter().all(|v| v.is_finite())) {
                return Err(p.invalid("home_pose", "needs finite values and a non-zero quaternion"));
            }
            let pose = Isometry3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_quaternion(q),
            );
            home = joints_for(&pose, 0.0);
            for (i, (v, l)) in home.iter().zip(model.arm_limits()).enumerate() {
                if !l.contains(*v) {
                    return Err(p.invalid(
                        "home_pose",
                        format!(
                            "needs joint {i} = {v:.3}, outside the hand's limits [{}, {}] (a \
                             pose tilted more than 1.4 rad from fingertips-down?)",
                            l.lower, l.upper
                        ),
                    ));
                }
            }
        }
        let home_width = p.f64("home_width", d.home_width)?;
        if !(0.0..=MAX_WIDTH).contains(&home_width) {
            return Err(p.invalid(
                "home_width",
                format!("must lie in [0, {MAX_WIDTH}] m, got {home_width}"),
            ));
        }
        backend_param(&mut p)?;
        p.finish()?;
        Ok(Self {
            control_period,
            home,
            home_width,
        })
    }
}

/// The hand's action space (the HAL around it is `skil_hal::Hal`).
#[derive(Debug)]
pub struct HumanHand {
    model: RobotModel,
    config: HumanHandConfig,
}

fn fail(message: impl std::fmt::Display) -> PluginError {
    PluginError::failed(NAME, message)
}

/// The rotation of the `hand` link at zero joint angles: fingertips down (a half turn about x).
fn fingertips_down() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI)
}

/// The virtual joints `[x, y, z, yaw, pitch, roll]` that put the pinch point at `pose`, with
/// the yaw taken on the turn nearest `current_yaw` (so a target crossing ±π does not spin the
/// wrist a full turn). The hand's frame is `Rz(yaw)·Ry(pitch)·Rx(roll)·Rx(π)` at the
/// translation, the joint order of the URDF.
pub fn joints_for(pose: &Isometry3<f64>, current_yaw: f64) -> [f64; 6] {
    let wrist = pose.rotation * fingertips_down().inverse();
    let (roll, pitch, yaw) = wrist.euler_angles();
    let turns = ((current_yaw - yaw) / TAU).round();
    let t = pose.translation.vector;
    [t.x, t.y, t.z, yaw + turns * TAU, pitch, roll]
}

impl HumanHand {
    /// A hand with `config`; its home must lie within the joint limits.
    pub fn new(config: HumanHandConfig) -> PluginResult<Self> {
        Self::with_model(super::model().map_err(fail)?, config)
    }

    /// A hand of `model` (its URDF, already loaded) with `config`.
    pub fn with_model(model: RobotModel, config: HumanHandConfig) -> PluginResult<Self> {
        check_home(&config.home, &model.arm_limits())?;
        Ok(Self { model, config })
    }

    /// The parameters in use.
    pub fn config(&self) -> &HumanHandConfig {
        &self.config
    }
}

impl Robot for HumanHand {
    fn info(&self) -> RobotInfo {
        RobotInfo {
            name: NAME.into(),
            // Pinch point position (3) + quaternion (4) + opening (1).
            state_dim: 8,
            action_dim: POSE_ACTION_DIM,
        }
    }

    fn description(&self) -> RobotDescription {
        RobotDescription {
            urdf: URDF.into(),
            urdf_source: URDF_PATH.into(),
            layout: super::layout(),
            home: RobotHome {
                arm: self.config.home.to_vec(),
                gripper_width: Some(self.config.home_width),
                hand: Vec::new(),
            },
            control_period: self.config.control_period,
        }
    }

    fn action_to_command(&mut self, action: &[f32], state: &RobotState) -> PluginResult<Command> {
        let dof = self.model.arm_dof();
        if state.joint_positions.len() != dof {
            return Err(fail(format!(
                "state has {} joint positions, the hand has {dof} virtual joints",
                state.joint_positions.len()
            )));
        }
        let (target, width) = read_pose_action(NAME, action, MAX_WIDTH)?;
        Ok(Command {
            joint_targets: joints_for(&target, state.joint_positions[3]).to_vec(),
            hand_targets: Vec::new(),
            ee_target: Some(target),
            gripper: Some(GripperCommand::Width(width)),
        })
    }

    /// The target pose and `width = (1 − grip) × 0.09 m`.
    fn action_towards(&self, _state: &RobotState, target: &TcpTarget) -> PluginResult<Vec<f32>> {
        Ok(pose_action(target, MAX_WIDTH))
    }
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::RobotKind>(
        NAME,
        "a floating human hand with a pinch grasp (human demonstrations for SKIL-H)",
        param_docs(),
        |params| {
            let model = super::model().map_err(fail)?;
            let config = HumanHandConfig::from_params(params, &model)?;
            Ok(Box::new(HumanHand::with_model(model, config)?))
        },
    )
}
