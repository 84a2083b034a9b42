//! The `sawyer-sim` action space: MetaWorld's 4-d action mapped to joint targets through IK.

use nalgebra::{Isometry3, Translation3, Vector3};
use skil_core::plugin::{
    ParamDoc, ParamReader, PluginError, PluginResult, Registry, Robot, RobotInfo, kind,
};
use skil_core::types::{
    Command, GripperCommand, RobotDescription, RobotHome, RobotState, TcpTarget,
};
use skil_hal::{LIMIT_SLACK, backend_param, common_param_docs, joint_vector_param, positive_param};
use skil_kinematics::{IkOptions, RobotModel};

use super::{
    ACTION_SCALE, HOME, MAX_WIDTH, NAME, URDF, URDF_PATH, WORKSPACE_MAX, WORKSPACE_MIN,
    hand_rotation,
};

/// The plugin's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SawyerConfig {
    /// Seconds per control tick (MetaWorld: 5 physics steps of 2.5 ms = 0.0125 s).
    pub control_period: f64,
    /// Metres of TCP motion per unit action.
    pub action_scale: f64,
    /// Lower corner of the box the TCP target is clipped to, base frame.
    pub workspace_min: [f64; 3],
    /// Upper corner.
    pub workspace_max: [f64; 3],
    /// Arm configuration at configure and reset.
    pub home: [f64; 7],
}

impl Default for SawyerConfig {
    fn default() -> Self {
        Self {
            control_period: 0.0125,
            action_scale: ACTION_SCALE,
            workspace_min: WORKSPACE_MIN,
            workspace_max: WORKSPACE_MAX,
            home: HOME,
        }
    }
}

fn fail(message: impl std::fmt::Display) -> PluginError {
    PluginError::failed(NAME, message)
}

pub(crate) fn param_docs() -> Vec<ParamDoc> {
    let mut docs = vec![
        ParamDoc::new(
            "action_scale",
            "float, metres",
            "0.01",
            "TCP motion per unit of action[0..3] (MetaWorld: 1/100)",
        ),
        ParamDoc::new(
            "workspace_min",
            "array of 3 floats, metres",
            "[-0.2, 0.5, 0.06]",
            "lower corner of the box the TCP target is clipped to (MetaWorld's)",
        ),
        ParamDoc::new(
            "workspace_max",
            "array of 3 floats, metres",
            "[0.2, 0.7, 0.6]",
            "upper corner of that box",
        ),
        ParamDoc::new(
            "home",
            "array of 7 floats, radians",
            "TCP at (0, 0.6, 0.2), pointing down",
            "arm configuration at configure and reset (within the joint limits)",
        ),
    ];
    docs.extend(common_param_docs());
    // MetaWorld's env step is 5 × 2.5 ms; say so instead of the shared 0.1 s default.
    if let Some(d) = docs.iter_mut().find(|d| d.name == "control_period") {
        d.default = "0.0125".into();
    }
    docs
}

fn corner<'a>(p: &mut ParamReader<'a>, key: &'a str, default: [f64; 3]) -> PluginResult<[f64; 3]> {
    match p.f64_array_opt(key)? {
        None => Ok(default),
        Some(v) => {
            let c: [f64; 3] = v
                .as_slice()
                .try_into()
                .map_err(|_| p.invalid(key, format!("expected 3 numbers, found {}", v.len())))?;
            if c.iter().all(|x| x.is_finite()) {
                Ok(c)
            } else {
                Err(p.invalid(key, "must be finite"))
            }
        }
    }
}

impl SawyerConfig {
    /// Reads `[robot.params]`, checking `home` against `model`'s limits; errors name the key.
    pub fn from_params(params: &toml::Table, model: &RobotModel) -> PluginResult<Self> {
        let d = Self::default();
        let mut p = ParamReader::new(params, "robot.params");
        let control_period = positive_param(&mut p, "control_period", d.control_period)?;
        let action_scale = positive_param(&mut p, "action_scale", d.action_scale)?;
        let workspace_min = corner(&mut p, "workspace_min", d.workspace_min)?;
        let workspace_max = corner(&mut p, "workspace_max", d.workspace_max)?;
        if (0..3).any(|i| workspace_min[i] >= workspace_max[i]) {
            return Err(p.invalid(
                "workspace_max",
                format!("must exceed workspace_min {workspace_min:?} on every axis"),
            ));
        }
        let home = joint_vector_param(&mut p, "home", &d.home, &model.arm_limits())?;
        let home: [f64; 7] = home
            .try_into()
            .map_err(|_| p.invalid("home", "expected 7 joint values"))?;
        backend_param(&mut p)?;
        p.finish()?;
        Ok(Self {
            control_period,
            action_scale,
            workspace_min,
            workspace_max,
            home,
        })
    }
}

/// The Sawyer's action space with MetaWorld's semantics (the HAL around it is
/// [`skil_hal::Hal`]).
#[derive(Debug)]
pub struct Sawyer {
    model: RobotModel,
    config: SawyerConfig,
    ik: IkOptions,
}

impl Sawyer {
    /// A Sawyer with `config`.
    pub fn new(config: SawyerConfig) -> PluginResult<Self> {
        Ok(Self::with_model(super::model().map_err(fail)?, config))
    }

    /// A Sawyer of `model` (its URDF, already loaded) with `config`.
    pub fn with_model(model: RobotModel, config: SawyerConfig) -> Self {
        Self {
            model,
            config,
            ik: IkOptions::default(),
        }
    }

    /// The parameters in use.
    pub fn config(&self) -> &SawyerConfig {
        &self.config
    }

    /// The TCP target of `action` from TCP position `tcp`: moved by `action[..3] × scale`, clipped
    /// to the workspace, with the fixed downward hand orientation.
    pub fn target(&self, action: &[f64; 3], tcp: &Vector3<f64>) -> Isometry3<f64> {
        let c = &self.config;
        let p = Vector3::from_fn(|i, _| {
            (tcp[i] + action[i] * c.action_scale).clamp(c.workspace_min[i], c.workspace_max[i])
        });
        Isometry3::from_parts(Translation3::from(p), hand_rotation())
    }
}

impl Robot for Sawyer {
    fn info(&self) -> RobotInfo {
        RobotInfo {
            name: NAME.into(),
            // TCP position (3) + quaternion (4) + gripper opening (1).
            state_dim: 8,
            action_dim: 4,
        }
    }

    /// MetaWorld's hand starts open.
    fn description(&self) -> RobotDescription {
        RobotDescription {
            urdf: URDF.into(),
            urdf_source: URDF_PATH.into(),
            layout: super::layout(),
            home: RobotHome {
                arm: self.config.home.to_vec(),
                gripper_width: Some(MAX_WIDTH),
                hand: Vec::new(),
            },
            control_period: self.config.control_period,
        }
    }

    /// MetaWorld's step: `a[..3] × 0.01 m` moves the TCP target (clipped to the workspace),
    /// `a[3]` is the gripper effort (−1 open, +1 closed: the fingers follow `(a, −a)`). When IK
    /// fails the command holds the joints with the requested `ee_target`, which the guard rejects.
    fn action_to_command(&mut self, action: &[f32], state: &RobotState) -> PluginResult<Command> {
        if action.len() != 4 {
            return Err(fail(format!(
                "action has {} values, expected 4 ([dx, dy, dz, grip] in [-1, 1])",
                action.len()
            )));
        }
        for (i, a) in action.iter().enumerate() {
            if !a.is_finite() || f64::from(a.abs()) > 1.0 + LIMIT_SLACK {
                return Err(fail(format!("action[{i}] = {a} is outside [-1, 1]")));
            }
        }
        let model = &self.model;
        if state.joint_positions.len() != model.arm_dof() {
            return Err(fail(format!(
                "state has {} joint positions, the arm has {}",
                state.joint_positions.len(),
                model.arm_dof()
            )));
        }
        let a: Vec<f64> = action
            .iter()
            .map(|x| f64::from(*x).clamp(-1.0, 1.0))
            .collect();
        let target = self.target(&[a[0], a[1], a[2]], &state.ee_pose.translation.vector);
        let joint_targets = match model.solve_ik(&target, &state.joint_positions, &self.ik) {
            Ok(solution) => solution.joints,
            Err(_) => state.joint_positions.clone(),
        };
        Ok(Command {
            joint_targets,
            hand_targets: Vec::new(),
            ee_target: Some(target),
            gripper: Some(GripperCommand::Effort(a[3])),
        })
    }

    /// `[dx, dy, dz]` towards the target position in units of `action_scale`, clipped to
    /// [-1, 1] (MetaWorld's hand orientation is fixed, so the target's rotation is ignored), and
    /// the grip as an effort `2·grip − 1`.
    fn action_towards(&self, state: &RobotState, target: &TcpTarget) -> PluginResult<Vec<f32>> {
        let d = (target.pose.translation.vector - state.ee_pose.translation.vector)
            / self.config.action_scale;
        let c = |x: f64| x.clamp(-1.0, 1.0) as f32;
        Ok(vec![
            c(d.x),
            c(d.y),
            c(d.z),
            c(2.0 * target.grip.clamp(0.0, 1.0) - 1.0),
        ])
    }
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::RobotKind>(
        NAME,
        "Rethink Sawyer + two-finger gripper with MetaWorld's 4-d action (TCP moves, gripper effort)",
        param_docs(),
        |params| {
            let model = super::model().map_err(fail)?;
            let config = SawyerConfig::from_params(params, &model)?;
            Ok(Box::new(Sawyer::with_model(model, config)))
        },
    )
}
