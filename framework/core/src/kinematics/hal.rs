//! The parts of a robot plugin (HAL) that do not depend on the robot: the ros2_control-like
//! lifecycle, command validation, state assembly, and the joint-level backend that executes
//! commands.
//!
//! [`KinematicBackend`] applies every command exactly (the joints are where they were told to be
//! one tick later); skil-sim's `SimJointBackend` drives the joints of its rapier physics behind
//! the same [`JointBackend`] trait, and a real robot's driver would be one more.

use crate::plugin::{Lifecycle, ParamDoc, ParamReader, PluginError, PluginResult};
use crate::types::{Command, GripperCommand, RobotState};

use super::model::RobotModel;
use super::urdf::JointLimits;

/// Joint-level I/O of one robot, in full-configuration order (see [`RobotModel`]).
pub trait JointBackend: Send {
    /// A short name for messages, e.g. `kinematic`.
    fn name(&self) -> &str;
    /// Current joint positions and velocities.
    fn read(&mut self) -> PluginResult<(Vec<f64>, Vec<f64>)>;
    /// Drives the joints towards `targets` for one control tick of `dt` seconds.
    fn write(&mut self, targets: &[f64], dt: f64) -> PluginResult<()>;
    /// Puts the joints at `positions` at rest (a new episode).
    fn reset(&mut self, positions: &[f64]) -> PluginResult<()>;
}

/// A backend that applies targets exactly: after `write`, the positions are the targets and the
/// velocities are the change divided by the tick.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicBackend {
    positions: Vec<f64>,
    velocities: Vec<f64>,
}

impl KinematicBackend {
    /// A backend at rest at `positions`.
    pub fn new(positions: Vec<f64>) -> Self {
        let velocities = vec![0.0; positions.len()];
        Self {
            positions,
            velocities,
        }
    }
}

impl JointBackend for KinematicBackend {
    fn name(&self) -> &str {
        "kinematic"
    }

    fn read(&mut self) -> PluginResult<(Vec<f64>, Vec<f64>)> {
        Ok((self.positions.clone(), self.velocities.clone()))
    }

    fn write(&mut self, targets: &[f64], dt: f64) -> PluginResult<()> {
        if targets.len() != self.positions.len() {
            return Err(PluginError::failed(
                "kinematic backend",
                format!(
                    "{} targets for {} joints",
                    targets.len(),
                    self.positions.len()
                ),
            ));
        }
        for ((p, v), t) in self
            .positions
            .iter_mut()
            .zip(&mut self.velocities)
            .zip(targets)
        {
            *v = if dt > 0.0 { (t - *p) / dt } else { 0.0 };
            *p = *t;
        }
        Ok(())
    }

    fn reset(&mut self, positions: &[f64]) -> PluginResult<()> {
        self.positions = positions.to_vec();
        self.velocities = vec![0.0; positions.len()];
        Ok(())
    }
}

/// Slack allowed on joint limits and ranges before a command is an error (rounding of f32
/// actions and of IK).
pub const LIMIT_SLACK: f64 = 1e-6;

/// Lifecycle, validation and state shared by the in-tree robot plugins.
pub struct HalCore {
    plugin: String,
    model: RobotModel,
    backend: Box<dyn JointBackend>,
    lifecycle: Lifecycle,
    home: Vec<f64>,
    control_period: f64,
    stamp: f64,
}

impl std::fmt::Debug for HalCore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HalCore")
            .field("plugin", &self.plugin)
            .field("robot", &self.model.name())
            .field("backend", &self.backend.name())
            .field("lifecycle", &self.lifecycle)
            .finish()
    }
}

impl HalCore {
    /// A HAL for `model` named `plugin`, at `home` (full configuration) on `backend`, ticking every
    /// `control_period` seconds. Starts [`Lifecycle::Unconfigured`].
    pub fn new(
        plugin: &str,
        model: RobotModel,
        backend: Box<dyn JointBackend>,
        home: Vec<f64>,
        control_period: f64,
    ) -> PluginResult<Self> {
        if home.len() != model.full_dof() || home.iter().any(|x| !x.is_finite()) {
            return Err(PluginError::failed(
                plugin,
                format!(
                    "home configuration needs {} finite values, got {:?}",
                    model.full_dof(),
                    home
                ),
            ));
        }
        if !(control_period.is_finite() && control_period > 0.0) {
            return Err(PluginError::failed(
                plugin,
                format!("control period must be > 0 s, got {control_period}"),
            ));
        }
        Ok(Self {
            plugin: plugin.to_owned(),
            model,
            backend,
            lifecycle: Lifecycle::Unconfigured,
            home,
            control_period,
            stamp: 0.0,
        })
    }

    /// Replaces the backend, resetting it to the home configuration; the lifecycle is kept.
    pub fn set_backend(&mut self, mut backend: Box<dyn JointBackend>) -> PluginResult<()> {
        backend.reset(&self.home)?;
        self.backend = backend;
        Ok(())
    }

    /// The model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The plugin name used in errors.
    pub fn plugin(&self) -> &str {
        &self.plugin
    }

    /// Seconds per control tick.
    pub fn control_period(&self) -> f64 {
        self.control_period
    }

    /// The home configuration (full order).
    pub fn home(&self) -> &[f64] {
        &self.home
    }

    /// The lifecycle state.
    pub fn lifecycle(&self) -> Lifecycle {
        self.lifecycle
    }

    fn fail(&self, message: impl std::fmt::Display) -> PluginError {
        PluginError::failed(&self.plugin, message)
    }

    fn transition(&mut self, from: Lifecycle, to: Lifecycle, what: &str) -> PluginResult<()> {
        if self.lifecycle != from {
            return Err(self.fail(format!(
                "{what} needs the {from:?} state, the robot is {:?}",
                self.lifecycle
            )));
        }
        self.lifecycle = to;
        Ok(())
    }

    /// Unconfigured (or Failed) → Inactive; the backend is put at home.
    pub fn configure(&mut self) -> PluginResult<()> {
        if self.lifecycle == Lifecycle::Failed {
            self.lifecycle = Lifecycle::Unconfigured;
        }
        self.transition(Lifecycle::Unconfigured, Lifecycle::Inactive, "configure")?;
        if let Err(e) = self.backend.reset(&self.home) {
            self.lifecycle = Lifecycle::Failed;
            return Err(e);
        }
        self.stamp = 0.0;
        Ok(())
    }

    /// Inactive → Active.
    pub fn activate(&mut self) -> PluginResult<()> {
        self.transition(Lifecycle::Inactive, Lifecycle::Active, "activate")
    }

    /// Active → Inactive.
    pub fn deactivate(&mut self) -> PluginResult<()> {
        self.transition(Lifecycle::Active, Lifecycle::Inactive, "deactivate")
    }

    /// Back to the home configuration (Inactive or Active).
    pub fn reset(&mut self) -> PluginResult<()> {
        if !matches!(self.lifecycle, Lifecycle::Inactive | Lifecycle::Active) {
            return Err(self.fail(format!(
                "reset needs a configured robot, it is {:?}",
                self.lifecycle
            )));
        }
        self.stamp = 0.0;
        let home = self.home.clone();
        self.backend.reset(&home)
    }

    /// The full configuration and its velocities, from the backend.
    pub fn read_full(&mut self) -> PluginResult<(Vec<f64>, Vec<f64>)> {
        if matches!(self.lifecycle, Lifecycle::Unconfigured | Lifecycle::Failed) {
            return Err(self.fail(format!(
                "state needs a configured robot, it is {:?}",
                self.lifecycle
            )));
        }
        let (q, v) = self.backend.read()?;
        if q.len() != self.model.full_dof() || v.len() != q.len() {
            self.lifecycle = Lifecycle::Failed;
            return Err(self.fail(format!(
                "backend `{}` reported {} positions for {} joints",
                self.backend.name(),
                q.len(),
                self.model.full_dof()
            )));
        }
        Ok((q, v))
    }

    /// The state interfaces: arm positions and velocities, TCP pose, gripper opening, hand joints.
    pub fn state(&mut self) -> PluginResult<RobotState> {
        let (q, v) = self.read_full()?;
        let n = self.model.arm_dof();
        let (arm, fingers, hand) = self.model.split_configuration(&q);
        let ee_pose = self
            .model
            .tcp_pose(arm)
            .map_err(|e| self.fail(format!("forward kinematics: {e}")))?;
        Ok(RobotState {
            joint_positions: arm.to_vec(),
            joint_velocities: v[..n].to_vec(),
            ee_pose,
            gripper_width: self.model.gripper().map(|g| g.width(fingers)),
            hand_joints: hand.to_vec(),
            stamp: self.stamp,
        })
    }

    /// Checks `command` against the model (finite numbers, lengths, joint limits, gripper range)
    /// and returns the full-configuration targets it means; `current` fills what it leaves out
    /// (hand targets when empty, the gripper when `None`).
    pub fn command_targets(&self, command: &Command, current: &[f64]) -> PluginResult<Vec<f64>> {
        if !command.is_finite() {
            return Err(self.fail("command contains NaN or infinite values"));
        }
        let m = &self.model;
        if command.joint_targets.len() != m.arm_dof() {
            return Err(self.fail(format!(
                "command has {} joint targets, the arm has {} joints",
                command.joint_targets.len(),
                m.arm_dof()
            )));
        }
        let n_hand = m.hand_joints().len();
        if !command.hand_targets.is_empty() && command.hand_targets.len() != n_hand {
            return Err(self.fail(format!(
                "command has {} hand targets, the hand has {} joints",
                command.hand_targets.len(),
                n_hand
            )));
        }
        let (_, current_fingers, current_hand) = m.split_configuration(current);
        let hand: &[f64] = if command.hand_targets.is_empty() {
            current_hand
        } else {
            &command.hand_targets
        };
        let width = match (command.gripper, m.gripper()) {
            (None, Some(g)) => Some(g.width(current_fingers)),
            (None, None) => None,
            (Some(_), None) => {
                return Err(self.fail(format!("robot `{}` has no gripper", m.name())));
            }
            (Some(GripperCommand::Width(w)), Some(g)) => {
                if !(-LIMIT_SLACK..=g.max_width + LIMIT_SLACK).contains(&w) {
                    return Err(self.fail(format!(
                        "gripper width {w} m is outside [0, {}]",
                        g.max_width
                    )));
                }
                Some(w)
            }
            (Some(GripperCommand::Effort(e)), Some(g)) => {
                if !(-1.0 - LIMIT_SLACK..=1.0 + LIMIT_SLACK).contains(&e) {
                    return Err(self.fail(format!("gripper effort {e} is outside [-1, 1]")));
                }
                Some(g.width_for_effort(e))
            }
        };
        let full = m
            .full_configuration(&command.joint_targets, width, hand)
            .map_err(|e| self.fail(e))?;
        let limits = m.full_limits();
        for (i, (&j, l)) in m.movable_joints().iter().zip(&limits).enumerate() {
            if full[i] < l.lower - LIMIT_SLACK || full[i] > l.upper + LIMIT_SLACK {
                return Err(self.fail(format!(
                    "joint `{}` target {:.6} is outside its limits [{}, {}]",
                    m.joints()[j].name,
                    full[i],
                    l.lower,
                    l.upper
                )));
            }
        }
        Ok(full.iter().zip(&limits).map(|(x, l)| l.clamp(*x)).collect())
    }

    /// Writes `command` to the backend (only when Active).
    pub fn command(&mut self, command: &Command) -> PluginResult<()> {
        if self.lifecycle != Lifecycle::Active {
            return Err(self.fail(format!(
                "commands need the Active state, the robot is {:?}",
                self.lifecycle
            )));
        }
        let (current, _) = self.read_full()?;
        let targets = self.command_targets(command, &current)?;
        if let Err(e) = self.backend.write(&targets, self.control_period) {
            self.lifecycle = Lifecycle::Failed;
            return Err(e);
        }
        self.stamp += self.control_period;
        Ok(())
    }
}

/// Reads float parameter `key` (default `default`), which must be finite and > 0.
pub fn positive_param<'a>(
    p: &mut ParamReader<'a>,
    key: &'a str,
    default: f64,
) -> PluginResult<f64> {
    let x = p.f64(key, default)?;
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(p.invalid(key, format!("must be a number > 0, got {x}")))
    }
}

/// Reads joint-vector parameter `key`: one value per entry of `limits`, each within its limits
/// (errors name the element, e.g. `robot.params.home[3]`).
pub fn joint_vector_param<'a>(
    p: &mut ParamReader<'a>,
    key: &'a str,
    default: &[f64],
    limits: &[JointLimits],
) -> PluginResult<Vec<f64>> {
    let Some(v) = p.f64_array_opt(key)? else {
        return Ok(default.to_vec());
    };
    if v.len() != limits.len() {
        return Err(p.invalid(
            key,
            format!("expected {} joint values, found {}", limits.len(), v.len()),
        ));
    }
    for (i, (x, l)) in v.iter().zip(limits).enumerate() {
        if !l.contains(*x) {
            return Err(p.invalid(
                &format!("{key}[{i}]"),
                format!("{x} is outside the joint limits [{}, {}]", l.lower, l.upper),
            ));
        }
    }
    Ok(v)
}

/// Reads the `backend` parameter and builds the backend at `home`; only `kinematic` exists so far
/// (the simulator adds `sim`).
pub fn backend_param(p: &mut ParamReader<'_>, home: &[f64]) -> PluginResult<Box<dyn JointBackend>> {
    match p.str("backend", "kinematic")? {
        "kinematic" => Ok(Box::new(KinematicBackend::new(home.to_vec()))),
        other => Err(p.invalid(
            "backend",
            format!("only \"kinematic\" is available, found \"{other}\""),
        )),
    }
}

/// Documentation of the parameters every in-tree robot reads: `control_period` and `backend`.
pub fn common_param_docs() -> Vec<ParamDoc> {
    vec![
        ParamDoc::new(
            "control_period",
            "float, seconds",
            "0.1",
            "time of one control tick",
        ),
        ParamDoc::new(
            "backend",
            "string: kinematic",
            "\"kinematic\"",
            "what executes commands (kinematic: exactly, for tests and dry runs)",
        ),
    ]
}
