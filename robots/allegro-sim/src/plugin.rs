//! The `allegro-sim` action space: DexArt's 22-d action mapped to arm and hand joint targets.

use nalgebra::{DMatrix, DVector};
use skil_core::plugin::{
    ParamDoc, ParamReader, PluginError, PluginResult, Registry, Robot, RobotInfo, kind,
};
use skil_core::types::{Command, RobotDescription, RobotHome, RobotState, TcpTarget};
use skil_hal::{LIMIT_SLACK, backend_param, common_param_docs, joint_vector_param, positive_param};
use skil_kinematics::{JointLimits, RobotModel};

use super::{HOME, NAME, URDF, URDF_PATH};

/// Damping of the least-squares Jacobian inverse, so a palm velocity near a singularity gives a
/// bounded joint velocity instead of a jump.
const DAMPING: f64 = 0.01;

/// The plugin's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct AllegroConfig {
    /// Seconds per control tick.
    pub control_period: f64,
    /// Palm linear speed at |action| = 1, m/s.
    pub max_palm_speed: f64,
    /// Palm angular speed at |action| = 1, rad/s.
    pub max_palm_angular_speed: f64,
    /// Arm configuration at configure and reset.
    pub home: [f64; 6],
}

impl Default for AllegroConfig {
    fn default() -> Self {
        Self {
            control_period: 0.1,
            max_palm_speed: 0.2,
            max_palm_angular_speed: 0.6,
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
            "max_palm_speed",
            "float, m/s",
            "0.2",
            "palm linear speed at |action[0..3]| = 1",
        ),
        ParamDoc::new(
            "max_palm_angular_speed",
            "float, rad/s",
            "0.6",
            "palm angular speed at |action[3..6]| = 1",
        ),
        ParamDoc::new(
            "home",
            "array of 6 floats, radians",
            "palm at (0.4, 0, 0.45), fingers down",
            "arm configuration at configure and reset (within the joint limits)",
        ),
    ];
    docs.extend(common_param_docs());
    docs
}

impl AllegroConfig {
    /// Reads `[robot.params]`, checking `home` against `model`'s limits; errors name the key.
    pub fn from_params(params: &toml::Table, model: &RobotModel) -> PluginResult<Self> {
        let d = Self::default();
        let mut p = ParamReader::new(params, "robot.params");
        let control_period = positive_param(&mut p, "control_period", d.control_period)?;
        let max_palm_speed = positive_param(&mut p, "max_palm_speed", d.max_palm_speed)?;
        let max_palm_angular_speed =
            positive_param(&mut p, "max_palm_angular_speed", d.max_palm_angular_speed)?;
        let home = joint_vector_param(&mut p, "home", &d.home, &model.arm_limits())?;
        let home: [f64; 6] = home
            .try_into()
            .map_err(|_| p.invalid("home", "expected 6 joint values"))?;
        backend_param(&mut p)?;
        p.finish()?;
        Ok(Self {
            control_period,
            max_palm_speed,
            max_palm_angular_speed,
            home,
        })
    }
}

/// The xArm6 + Allegro action space with DexArt's semantics (the HAL around it is
/// [`skil_hal::Hal`]).
#[derive(Debug)]
pub struct Allegro {
    model: RobotModel,
    config: AllegroConfig,
    hand_limits: Vec<JointLimits>,
    arm_limits: Vec<JointLimits>,
}

impl Allegro {
    /// An xArm6 + Allegro with `config`.
    pub fn new(config: AllegroConfig) -> PluginResult<Self> {
        Ok(Self::with_model(super::model().map_err(fail)?, config))
    }

    /// An xArm6 + Allegro of `model` (its URDF, already loaded) with `config`.
    pub fn with_model(model: RobotModel, config: AllegroConfig) -> Self {
        let hand_limits = model.hand_limits();
        let arm_limits = model.arm_limits();
        Self {
            model,
            config,
            hand_limits,
            arm_limits,
        }
    }

    /// The parameters in use.
    pub fn config(&self) -> &AllegroConfig {
        &self.config
    }

    /// Arm joint velocities for palm twist `twist` (linear, then angular; base frame) at arm
    /// configuration `q`, by damped least squares: q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ v.
    pub fn joint_velocities(&self, q: &[f64], twist: &[f64; 6]) -> PluginResult<Vec<f64>> {
        let j: DMatrix<f64> = self.model.jacobian(q).map_err(fail)?;
        let v = DVector::from_column_slice(twist);
        let jjt = &j * j.transpose() + DMatrix::identity(6, 6) * (DAMPING * DAMPING);
        let y = jjt
            .lu()
            .solve(&v)
            .ok_or_else(|| fail("the damped palm Jacobian is singular"))?;
        Ok((j.transpose() * y).iter().copied().collect())
    }
}

impl Robot for Allegro {
    fn info(&self) -> RobotInfo {
        RobotInfo {
            name: NAME.into(),
            // Palm position (3) + quaternion (4) + 16 hand joints.
            state_dim: 7 + self.hand_limits.len(),
            action_dim: 6 + self.hand_limits.len(),
        }
    }

    /// The arm at `home`, the hand at zero clamped into its limits (fingers straight, thumb at
    /// its lowest abduction).
    fn description(&self) -> RobotDescription {
        RobotDescription {
            urdf: URDF.into(),
            urdf_source: URDF_PATH.into(),
            layout: super::layout(),
            home: RobotHome {
                arm: self.config.home.to_vec(),
                gripper_width: None,
                hand: self.hand_limits.iter().map(|l| l.clamp(0.0)).collect(),
            },
            control_period: self.config.control_period,
        }
    }

    /// DexArt's step: `a[..3] × max_palm_speed` and `a[3..6] × max_palm_angular_speed` are the
    /// palm's twist, turned into arm joint targets `q + J⁺ v · dt` (clamped into the limits);
    /// `a[6..22]` map [-1, 1] linearly onto each hand joint's limits.
    fn action_to_command(&mut self, action: &[f32], state: &RobotState) -> PluginResult<Command> {
        let n_hand = self.hand_limits.len();
        if action.len() != 6 + n_hand {
            return Err(fail(format!(
                "action has {} values, expected {} (6 palm velocities + {n_hand} hand joints, in [-1, 1])",
                action.len(),
                6 + n_hand
            )));
        }
        for (i, a) in action.iter().enumerate() {
            if !a.is_finite() || f64::from(a.abs()) > 1.0 + LIMIT_SLACK {
                return Err(fail(format!("action[{i}] = {a} is outside [-1, 1]")));
            }
        }
        let arm_dof = self.arm_limits.len();
        if state.joint_positions.len() != arm_dof
            || state.joint_positions.iter().any(|x| !x.is_finite())
        {
            return Err(fail(format!(
                "state needs {arm_dof} finite joint positions, got {:?}",
                state.joint_positions
            )));
        }
        let a: Vec<f64> = action
            .iter()
            .map(|x| f64::from(*x).clamp(-1.0, 1.0))
            .collect();
        let (v, w) = (
            self.config.max_palm_speed,
            self.config.max_palm_angular_speed,
        );
        let twist = [a[0] * v, a[1] * v, a[2] * v, a[3] * w, a[4] * w, a[5] * w];
        let qdot = self.joint_velocities(&state.joint_positions, &twist)?;
        let dt = self.config.control_period;
        let joint_targets = state
            .joint_positions
            .iter()
            .zip(&qdot)
            .zip(&self.arm_limits)
            .map(|((q, d), l)| l.clamp(q + d * dt))
            .collect();
        let hand_targets = a[6..]
            .iter()
            .zip(&self.hand_limits)
            .map(|(x, l)| l.lower + (x + 1.0) * 0.5 * (l.upper - l.lower))
            .collect();
        // No ee_target: the Jacobian step is a first-order move, not an IK solve to a pose.
        Ok(Command {
            joint_targets,
            hand_targets,
            ee_target: None,
            gripper: None,
        })
    }

    /// The palm twist that reaches the target in one control period, as a fraction of the
    /// largest palm speeds (clipped to [-1, 1]), and every hand joint at `2·grip − 1` (open at
    /// the lower limits, curled at the upper ones).
    fn action_towards(&self, state: &RobotState, target: &TcpTarget) -> PluginResult<Vec<f32>> {
        let dt = self.config.control_period;
        let v = (target.pose.translation.vector - state.ee_pose.translation.vector)
            / (dt * self.config.max_palm_speed);
        let w = (target.pose.rotation * state.ee_pose.rotation.inverse()).scaled_axis()
            / (dt * self.config.max_palm_angular_speed);
        let c = |x: f64| x.clamp(-1.0, 1.0) as f32;
        let hand = c(2.0 * target.grip.clamp(0.0, 1.0) - 1.0);
        let mut a = vec![c(v.x), c(v.y), c(v.z), c(w.x), c(w.y), c(w.z)];
        a.extend(std::iter::repeat_n(hand, self.hand_limits.len()));
        Ok(a)
    }
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::RobotKind>(
        NAME,
        "xArm6 + 16-DoF Allegro hand with DexArt's 22-d action (palm velocity, hand joint targets)",
        param_docs(),
        |params| {
            let model = super::model().map_err(fail)?;
            let config = AllegroConfig::from_params(params, &model)?;
            Ok(Box::new(Allegro::with_model(model, config)))
        },
    )
}
