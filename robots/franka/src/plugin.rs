//! The `franka` action space: absolute or delta TCP poses mapped to joint targets through IK.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use skil_core::plugin::{
    ParamDoc, ParamReader, PluginError, PluginResult, Registry, Robot, RobotInfo, kind,
};
use skil_core::types::{
    Command, GripperCommand, RobotDescription, RobotHome, RobotState, TcpTarget,
};
use skil_hal::{
    LIMIT_SLACK, POSE_ACTION_DIM, backend_param, check_home, common_param_docs, joint_vector_param,
    pose_action, positive_param, read_pose_action,
};
use skil_kinematics::{IkOptions, RobotModel};

use super::{HOME, MAX_WIDTH, NAME, URDF, URDF_PATH};

/// How an action is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionMode {
    /// `[x, y, z, qx, qy, qz, qw, width]`: the TCP pose in the base frame (metres, a quaternion
    /// that is normalised here) and the gripper opening in metres — the layout of
    /// [`RobotState::vector`], so a policy can predict future states directly.
    Absolute,
    /// `[dx, dy, dz, rx, ry, rz, grip]` in [-1, 1]: a TCP translation (× `delta_translation`
    /// metres) and rotation (scaled axis × `delta_rotation` radians) in the base frame, relative
    /// to the current TCP pose, and a gripper effort (−1 open, +1 closed).
    Delta,
}

/// The plugin's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct FrankaConfig {
    /// How actions are read.
    pub mode: ActionMode,
    /// Seconds per control tick.
    pub control_period: f64,
    /// Metres of TCP motion per unit of a delta action.
    pub delta_translation: f64,
    /// Radians of TCP rotation per unit of a delta action.
    pub delta_rotation: f64,
    /// Arm configuration at configure and reset.
    pub home: [f64; 7],
    /// Gripper opening at configure and reset, metres.
    pub home_width: f64,
}

impl Default for FrankaConfig {
    fn default() -> Self {
        Self {
            mode: ActionMode::Absolute,
            control_period: 0.1,
            delta_translation: 0.01,
            delta_rotation: 0.05,
            home: HOME,
            home_width: MAX_WIDTH,
        }
    }
}

/// The parameter documentation `skil plugins` shows.
pub(crate) fn param_docs() -> Vec<ParamDoc> {
    let mut docs = vec![
        ParamDoc::new(
            "mode",
            "string: absolute | delta",
            "\"absolute\"",
            "absolute: [x y z qx qy qz qw width]; delta: [dx dy dz rx ry rz grip] in [-1, 1]",
        ),
        ParamDoc::new(
            "delta_translation",
            "float, metres",
            "0.01",
            "TCP translation per unit of a delta action",
        ),
        ParamDoc::new(
            "delta_rotation",
            "float, radians",
            "0.05",
            "TCP rotation per unit of a delta action",
        ),
        ParamDoc::new(
            "home",
            "array of 7 floats, radians",
            "[0, -π/4, 0, -3π/4, 0, π/2, π/4]",
            "arm configuration at configure and reset (within the joint limits)",
        ),
        ParamDoc::new(
            "home_width",
            "float, metres",
            "0.08",
            "gripper opening at configure and reset",
        ),
    ];
    docs.extend(common_param_docs());
    docs
}

impl FrankaConfig {
    /// Reads `[robot.params]`, checking `home` against `model`'s limits; errors name the key.
    pub fn from_params(params: &toml::Table, model: &RobotModel) -> PluginResult<Self> {
        let d = Self::default();
        let mut p = ParamReader::new(params, "robot.params");
        let mode = match p.str("mode", "absolute")? {
            "absolute" => ActionMode::Absolute,
            "delta" => ActionMode::Delta,
            other => {
                return Err(p.invalid(
                    "mode",
                    format!("expected \"absolute\" or \"delta\", found \"{other}\""),
                ));
            }
        };
        let control_period = positive_param(&mut p, "control_period", d.control_period)?;
        let delta_translation = positive_param(&mut p, "delta_translation", d.delta_translation)?;
        let delta_rotation = positive_param(&mut p, "delta_rotation", d.delta_rotation)?;
        let home = joint_vector_param(&mut p, "home", &d.home, &model.arm_limits())?;
        let home: [f64; 7] = home
            .try_into()
            .map_err(|_| p.invalid("home", "expected 7 joint values"))?;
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
            mode,
            control_period,
            delta_translation,
            delta_rotation,
            home,
            home_width,
        })
    }
}

/// The Panda's action space (the HAL around it is [`skil_hal::Hal`]).
#[derive(Debug)]
pub struct Franka {
    model: RobotModel,
    config: FrankaConfig,
    ik: IkOptions,
}

fn fail(message: impl std::fmt::Display) -> PluginError {
    PluginError::failed(NAME, message)
}

/// Checks an action's length and numbers; `range` bounds every value when given.
fn check_action(
    action: &[f32],
    expected: usize,
    layout: &str,
    range: Option<f64>,
) -> PluginResult<()> {
    if action.len() != expected {
        return Err(fail(format!(
            "action has {} values, expected {expected} ({layout})",
            action.len()
        )));
    }
    for (i, a) in action.iter().enumerate() {
        if !a.is_finite() {
            return Err(fail(format!("action[{i}] is {a}")));
        }
        if let Some(r) = range
            && f64::from(a.abs()) > r + LIMIT_SLACK
        {
            return Err(fail(format!("action[{i}] = {a} is outside [-{r}, {r}]")));
        }
    }
    Ok(())
}

impl Franka {
    /// A Panda with `config`; its home must lie within the joint limits.
    pub fn new(config: FrankaConfig) -> PluginResult<Self> {
        Self::with_model(super::model().map_err(fail)?, config)
    }

    /// A Panda of `model` (its URDF, already loaded) with `config`.
    pub fn with_model(model: RobotModel, config: FrankaConfig) -> PluginResult<Self> {
        check_home(&config.home, &model.arm_limits())?;
        Ok(Self {
            model,
            config,
            ik: IkOptions::default(),
        })
    }

    /// The parameters in use.
    pub fn config(&self) -> &FrankaConfig {
        &self.config
    }

    fn action_dim(&self) -> usize {
        match self.config.mode {
            ActionMode::Absolute => POSE_ACTION_DIM,
            ActionMode::Delta => 7,
        }
    }

    /// The TCP pose and gripper command an action asks for.
    fn target(
        &self,
        action: &[f32],
        state: &RobotState,
    ) -> PluginResult<(Isometry3<f64>, GripperCommand)> {
        let a: Vec<f64> = action.iter().map(|x| f64::from(*x)).collect();
        match self.config.mode {
            ActionMode::Absolute => {
                let (pose, width) = read_pose_action(NAME, action, MAX_WIDTH)?;
                Ok((pose, GripperCommand::Width(width)))
            }
            ActionMode::Delta => {
                check_action(
                    action,
                    7,
                    "[dx, dy, dz, rx, ry, rz, grip] in [-1, 1]",
                    Some(1.0),
                )?;
                let c = |x: f64| x.clamp(-1.0, 1.0);
                let dt = Vector3::new(c(a[0]), c(a[1]), c(a[2])) * self.config.delta_translation;
                let dr = Vector3::new(c(a[3]), c(a[4]), c(a[5])) * self.config.delta_rotation;
                let current = state.ee_pose;
                let pose = Isometry3::from_parts(
                    Translation3::from(current.translation.vector + dt),
                    UnitQuaternion::from_scaled_axis(dr) * current.rotation,
                );
                Ok((pose, GripperCommand::Effort(c(a[6]))))
            }
        }
    }
}

impl Robot for Franka {
    fn info(&self) -> RobotInfo {
        RobotInfo {
            name: NAME.into(),
            // TCP position (3) + quaternion (4) + gripper width (1).
            state_dim: 8,
            action_dim: self.action_dim(),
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

    /// Solves IK from the current configuration. When IK fails the command holds the joints but
    /// keeps the requested `ee_target`, so the safety guard rejects it as an IK failure (and the
    /// robot stays put) instead of the run stopping on an error.
    fn action_to_command(&mut self, action: &[f32], state: &RobotState) -> PluginResult<Command> {
        let model = &self.model;
        if state.joint_positions.len() != model.arm_dof() {
            return Err(fail(format!(
                "state has {} joint positions, the arm has {}",
                state.joint_positions.len(),
                model.arm_dof()
            )));
        }
        let (target, gripper) = self.target(action, state)?;
        let joint_targets = match model.solve_ik(&target, &state.joint_positions, &self.ik) {
            Ok(solution) => solution.joints,
            Err(_) => state.joint_positions.clone(),
        };
        Ok(Command {
            joint_targets,
            hand_targets: Vec::new(),
            ee_target: Some(target),
            gripper: Some(gripper),
        })
    }

    /// Absolute mode: the target pose and `width = (1 − grip) × 0.08 m`. Delta mode: the
    /// translation and rotation towards the target, clipped to one action's reach, and
    /// `grip` as an effort (`2·grip − 1`).
    fn action_towards(&self, state: &RobotState, target: &TcpTarget) -> PluginResult<Vec<f32>> {
        let grip = target.grip.clamp(0.0, 1.0);
        let p = target.pose.translation.vector;
        match self.config.mode {
            ActionMode::Absolute => Ok(pose_action(target, MAX_WIDTH)),
            ActionMode::Delta => {
                let dp = (p - state.ee_pose.translation.vector) / self.config.delta_translation;
                let dr = (target.pose.rotation * state.ee_pose.rotation.inverse()).scaled_axis()
                    / self.config.delta_rotation;
                let c = |x: f64| x.clamp(-1.0, 1.0) as f32;
                Ok(vec![
                    c(dp.x),
                    c(dp.y),
                    c(dp.z),
                    c(dr.x),
                    c(dr.y),
                    c(dr.z),
                    c(2.0 * grip - 1.0),
                ])
            }
        }
    }
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::RobotKind>(
        NAME,
        "Franka Emika Panda + Franka Hand: absolute or delta TCP pose actions through IK",
        param_docs(),
        |params| {
            let model = super::model().map_err(fail)?;
            let config = FrankaConfig::from_params(params, &model)?;
            Ok(Box::new(Franka::with_model(model, config)?))
        },
    )
}
