//! [`SimTask`]: a task spec's simulator with its robot and safety guard, ticked directly.
//!
//! One tick follows the runtime's order — sense (state, camera) → decide (expert or caller) →
//! guard → act → physics step → evaluate — so an expert's demonstration takes exactly the path
//! a policy's actions take under `skil_core::runtime::Runtime`.

use skil_core::hal::Hal;
use skil_core::plugin::{
    Environment, EpisodeSetup, PluginError, PluginResult, Registry, RobotInfo, TaskStatus, kind,
};
use skil_core::safety::{CommandGuard, SafetyConfig, SafetyGuard, Verdict};
use skil_core::spec::{SpecErrors, TaskSpec};
use skil_core::types::{CameraFrame, Command, RobotState};

use crate::env::SimEnvironment;
use crate::expert::{Expert, ExpertStatus};

/// What one tick did.
#[derive(Debug, Clone, PartialEq)]
pub struct TickOutcome {
    /// The state before the action (what a policy would have seen).
    pub state: RobotState,
    /// The action that was sent.
    pub action: Vec<f32>,
    /// Whether the guard changed or refused the command.
    pub guard: GuardOutcome,
}

/// The guard's verdict on a tick's command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GuardOutcome {
    /// Executed as asked.
    Accepted,
    /// Executed after a change (e.g. slowed down).
    Clamped(String),
    /// Refused; the last safe command was held.
    Rejected(String),
}

/// A simulated task: environment, robot (on the simulator's joints) and guard.
pub struct SimTask {
    env: SimEnvironment,
    robot: Hal,
    guard: Box<dyn CommandGuard>,
    last_safe: Option<Command>,
    dt: f64,
    max_steps: u32,
    expert: Option<Expert>,
    robot_plugin: String,
}

impl std::fmt::Debug for SimTask {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimTask")
            .field("env", &self.env)
            .field("robot", &self.robot_plugin)
            .field("dt", &self.dt)
            .finish_non_exhaustive()
    }
}

impl SimTask {
    /// The simulator of `spec` with its robot (created through `registry`, then moved onto the
    /// simulator's joints) and the URDF safety guard of `[safety]`.
    pub fn from_spec(spec: &TaskSpec, registry: &Registry) -> Result<Self, SpecErrors> {
        let mut env = SimEnvironment::from_spec(spec)?;
        let robot_plugin = spec.plugin_name(&spec.robot.plugin);
        let robot = registry
            .create::<kind::RobotKind>(&robot_plugin, &spec.robot.params)
            .map_err(|e| spec.error_at("robot.plugin", e.to_string()))?;
        let mut robot =
            Hal::new(robot).map_err(|e| spec.error_at("robot.plugin", e.to_string()))?;
        if let Some(backend) = env
            .connect_robot(robot.description())
            .map_err(|e| spec.error_at("robot.plugin", e.to_string()))?
        {
            robot
                .set_backend(backend)
                .map_err(|e| spec.error_at("robot.plugin", e.to_string()))?;
        }
        let model = robot.model().clone();
        let guard = SafetyGuard::new(model, SafetyConfig::from_spec(spec))
            .map_err(|e| spec.error_at("safety", e))?;
        let expert = spec
            .expert
            .as_ref()
            .filter(|e| !e.phase.is_empty())
            .map(|e| Expert::new(e, 1.0 / spec.task.control_hz));
        Ok(Self {
            env,
            robot,
            guard: Box::new(guard),
            last_safe: None,
            dt: 1.0 / spec.task.control_hz,
            max_steps: spec.task.max_steps,
            expert,
            robot_plugin,
        })
    }

    /// The environment.
    pub fn env(&self) -> &SimEnvironment {
        &self.env
    }

    /// The environment, mutable.
    pub fn env_mut(&mut self) -> &mut SimEnvironment {
        &mut self.env
    }

    /// The robot (its HAL).
    pub fn robot(&self) -> &Hal {
        &self.robot
    }

    /// The robot's names and dimensions.
    pub fn robot_info(&self) -> RobotInfo {
        self.robot.info()
    }

    /// The robot plugin's name in the spec.
    pub fn robot_plugin(&self) -> &str {
        &self.robot_plugin
    }

    /// Seconds per control tick.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The spec's episode length in ticks.
    pub fn max_steps(&self) -> u32 {
        self.max_steps
    }

    /// Whether the spec has an expert program.
    pub fn has_expert(&self) -> bool {
        self.expert.is_some()
    }

    /// Starts an episode: the scene of `setup`, the robot at home and Active, the expert at its
    /// first phase. Returns the first state.
    pub fn reset(&mut self, setup: &EpisodeSetup) -> PluginResult<RobotState> {
        self.env.reset(setup)?;
        let robot = &mut self.robot;
        if robot.lifecycle() == skil_core::plugin::Lifecycle::Unconfigured {
            robot.configure()?;
        }
        if robot.lifecycle() == skil_core::plugin::Lifecycle::Inactive {
            robot.activate()?;
        }
        robot.reset()?;
        self.last_safe = None;
        if let Some(e) = &mut self.expert {
            e.reset();
        }
        robot.state()
    }

    /// The camera frame of the current state.
    pub fn render(&mut self) -> CameraFrame {
        self.env.render_frame()
    }

    /// The robot's state.
    pub fn state(&mut self) -> PluginResult<RobotState> {
        self.robot.state()
    }

    /// Success and failure now.
    pub fn status(&mut self) -> PluginResult<TaskStatus> {
        self.env.status()
    }

    /// Guard → act → physics for one `action` from `state`.
    pub fn apply(&mut self, state: &RobotState, action: &[f32]) -> PluginResult<GuardOutcome> {
        let command = self.robot.action_to_command(action, state)?;
        let (safe, outcome) = match self.guard.check(state, &command) {
            Verdict::Accept => (command, GuardOutcome::Accepted),
            Verdict::Clamp { command, reason } => (command, GuardOutcome::Clamped(reason)),
            Verdict::Reject { reason } => (
                self.last_safe
                    .clone()
                    .unwrap_or_else(|| Command::hold(state)),
                GuardOutcome::Rejected(reason.to_string()),
            ),
        };
        if !matches!(outcome, GuardOutcome::Rejected(_)) {
            self.last_safe = Some(safe.clone());
        }
        self.robot.command(&safe)?;
        self.env.step(self.dt)?;
        Ok(outcome)
    }

    /// One expert tick from `state`: the expert's action, guarded, executed and stepped.
    pub fn expert_tick(&mut self, state: &RobotState) -> PluginResult<(TickOutcome, ExpertStatus)> {
        let expert = self.expert.as_mut().ok_or_else(|| {
            PluginError::failed("sim", "the task spec has no [[expert.phase]] program")
        })?;
        let step = expert.step(self.env.world(), state);
        let action = self.robot.action_towards(state, &step.target)?;
        let guard = self.apply(state, &action)?;
        Ok((
            TickOutcome {
                state: state.clone(),
                action,
                guard,
            },
            step.status,
        ))
    }
}
