//! The one hardware abstraction layer every robot runs behind: a robot plugin's action space
//! ([`Robot`]) and the kinematic model of its URDF, the ros2_control-like lifecycle, the state
//! interfaces (arm joints, TCP pose, gripper opening, hand joints), command validation against
//! the model, and the [`JointBackend`] that executes commands.
//!
//! A robot plugin only describes its body ([`Robot::description`]) and maps actions to
//! commands; [`Hal::new`] builds the rest. The HAL starts on a [`KinematicBackend`] at the home
//! configuration; an environment may replace it ([`Hal::set_backend`], e.g. with the simulator's
//! joints).

mod backend;
mod params;
mod pose_action;

pub use backend::KinematicBackend;
pub use params::{
    backend_param, check_home, common_param_docs, joint_vector_param, positive_param,
};
pub use pose_action::{POSE_ACTION_DIM, POSE_ACTION_LAYOUT, pose_action, read_pose_action};

use skil_core::plugin::{JointBackend, Lifecycle, PluginError, PluginResult, Robot, RobotInfo};
use skil_core::types::{Command, GripperCommand, RobotDescription, RobotState, TcpTarget};
use skil_kinematics::RobotModel;

/// Slack allowed on joint limits and ranges before a command is an error (rounding of f32
/// actions and of IK).
pub const LIMIT_SLACK: f64 = 1e-6;

/// A robot plugin with its model, lifecycle and joint backend.
pub struct Hal {
    robot: Box<dyn Robot>,
    name: String,
    description: RobotDescription,
    model: RobotModel,
    backend: Box<dyn JointBackend>,
    lifecycle: Lifecycle,
    home: Vec<f64>,
    stamp: f64,
}

impl std::fmt::Debug for Hal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hal")
            .field("plugin", &self.name)
            .field("robot", &self.model.name())
            .field("backend", &self.backend.name())
            .field("lifecycle", &self.lifecycle)
            .finish()
    }
}

impl Hal {
    /// The HAL of `robot` on a [`KinematicBackend`] at its home configuration, Unconfigured.
    pub fn new(robot: Box<dyn Robot>) -> PluginResult<Self> {
        Self::build(robot, |home| Box::new(KinematicBackend::new(home.to_vec())))
    }

    /// The HAL of `robot` on `backend`, Unconfigured. Fails when the description's URDF does not
    /// load, its home does not fit the model, or its control period is not > 0.
    pub fn with_backend(
        robot: Box<dyn Robot>,
        backend: Box<dyn JointBackend>,
    ) -> PluginResult<Self> {
        Self::build(robot, |_| backend)
    }

    fn build(
        robot: Box<dyn Robot>,
        backend: impl FnOnce(&[f64]) -> Box<dyn JointBackend>,
    ) -> PluginResult<Self> {
        let name = robot.info().name;
        let description = robot.description();
        let fail = |m: String| PluginError::failed(&name, m);
        let model = RobotModel::from_description(&description)
            .map_err(|e| fail(format!("robot model: {e}")))?;
        let home = model
            .home_configuration(&description.home)
            .map_err(|e| fail(format!("home configuration: {e}")))?;
        if home.iter().any(|x| !x.is_finite()) {
            return Err(fail(format!(
                "home configuration needs finite values, got {home:?}"
            )));
        }
        let period = description.control_period;
        if !(period.is_finite() && period > 0.0) {
            return Err(fail(format!("control period must be > 0 s, got {period}")));
        }
        Ok(Self {
            backend: backend(&home),
            robot,
            name,
            description,
            model,
            lifecycle: Lifecycle::Unconfigured,
            home,
            stamp: 0.0,
        })
    }

    /// Replaces the backend, resetting it to the home configuration; the lifecycle is kept.
    pub fn set_backend(&mut self, mut backend: Box<dyn JointBackend>) -> PluginResult<()> {
        backend.reset(&self.home)?;
        self.backend = backend;
        Ok(())
    }

    /// The plugin's name and dimensions.
    pub fn info(&self) -> RobotInfo {
        self.robot.info()
    }

    /// The robot plugin (its action space).
    pub fn plugin(&self) -> &dyn Robot {
        self.robot.as_ref()
    }

    /// What the plugin described: URDF, layout, home, control period.
    pub fn description(&self) -> &RobotDescription {
        &self.description
    }

    /// The kinematic and collision model of the plugin's URDF.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Names of the arm joints, in command order.
    pub fn joint_names(&self) -> Vec<String> {
        self.model.arm_joint_names()
    }

    /// Seconds per control tick.
    pub fn control_period(&self) -> f64 {
        self.description.control_period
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
        PluginError::failed(&self.name, message)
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

    /// Active → Inactive (stops motion).
    pub fn deactivate(&mut self) -> PluginResult<()> {
        self.transition(Lifecycle::Active, Lifecycle::Inactive, "deactivate")
    }

    /// Back to the home configuration for a new episode (Inactive or Active).
    pub fn reset(&mut self) -> PluginResult<()> {
        if !matches!(self.lifecycle, Lifecycle::Inactive | Lifecycle::Active) {
            return Err(self.fail(format!(
                "reset needs a configured robot, it is {:?}",
                self.lifecycle
            )));
        }
        self.stamp = 0.0;
        self.backend.reset(&self.home)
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

    /// Maps one action of the plugin's action space to a command, given the current state.
    pub fn action_to_command(
        &mut self,
        action: &[f32],
        state: &RobotState,
    ) -> PluginResult<Command> {
        self.robot.action_to_command(action, state)
    }

    /// The plugin's action towards `target` from `state` (see [`Robot::action_towards`]).
    pub fn action_towards(&self, state: &RobotState, target: &TcpTarget) -> PluginResult<Vec<f32>> {
        self.robot.action_towards(state, target)
    }

    /// The plugin's action that executes `command` from `state`: the action towards its TCP
    /// target and gripper (effort −1 open … +1 closed, or a width of the gripper's range). For
    /// environments that take actions rather than joints, when the guard changed a command.
    /// Fails for a command without a TCP target and for robots without
    /// [`Robot::action_towards`].
    pub fn command_action(&self, state: &RobotState, command: &Command) -> PluginResult<Vec<f32>> {
        let pose = command.ee_target.ok_or_else(|| {
            self.fail("the command has no TCP target to turn back into an action")
        })?;
        let grip = match (command.gripper, self.model.gripper()) {
            (Some(GripperCommand::Effort(e)), _) => (e.clamp(-1.0, 1.0) + 1.0) / 2.0,
            (Some(GripperCommand::Width(w)), Some(g)) if g.max_width > 0.0 => {
                1.0 - (w / g.max_width).clamp(0.0, 1.0)
            }
            _ => 0.0,
        };
        self.robot.action_towards(state, &TcpTarget { pose, grip })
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
        let period = self.description.control_period;
        if let Err(e) = self.backend.write(&targets, period) {
            self.lifecycle = Lifecycle::Failed;
            return Err(e);
        }
        self.stamp += period;
        Ok(())
    }
}
