//! [`SimRun`]: a task spec's simulator driven by the framework's `Runtime` — the robot on the
//! simulator's joints behind the spec's safety guard, and, when the spec has an
//! `[[expert.phase]]` program, the scripted expert as the runtime's policy. Demonstrations,
//! renders and evaluations of the expert therefore take the one control path a learned policy
//! takes.

use std::sync::MutexGuard;

use skil_core::plugin::{EpisodeSetup, Policy, Registry, RobotInfo, kind};
use skil_core::spec::{SpecErrors, TaskSpec};
use skil_core::types::{CameraFrame, RobotDescription};
use skil_kinematics::RobotModel;
use skil_runtime::{Runtime, RuntimeError, Supplied};

use crate::embodiment::{Embodiment, HUMAN_HAND_PLUGIN, human_spec};
use crate::env::SimEnvironment;
use crate::expert::Expert;
use crate::expert_policy::{ExpertPolicy, ExpertProgress};
use crate::shared::SimHandle;
use crate::spec::SimSpec;

/// A simulated task under the runtime.
pub struct SimRun {
    runtime: Runtime,
    scene: SimHandle,
    expert: Option<ExpertProgress>,
    robot_plugin: String,
    robot_info: RobotInfo,
    embodiment: Embodiment,
    dt: f64,
    max_steps: u32,
}

impl std::fmt::Debug for SimRun {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimRun")
            .field("robot", &self.robot_plugin)
            .field("dt", &self.dt)
            .field("expert", &self.expert.is_some())
            .finish_non_exhaustive()
    }
}

impl SimRun {
    /// The simulator of `spec` with its robot (created through `registry`) and the URDF
    /// safety guard of `[safety]`, and the scripted expert as policy when the spec has one.
    /// Errors are located in the spec's files.
    pub fn from_spec(spec: &TaskSpec, registry: &Registry) -> Result<Self, SpecErrors> {
        Self::build(spec, registry, None, Embodiment::Robot)
    }

    /// The simulator of `spec` with its expert performed by `embodiment`: for
    /// [`Embodiment::Human`] the `human-hand` plugin (which `registry` must hold) stands in for
    /// the spec's robot and moves in a human style, and [`SimRun::robot_info`] stays the spec
    /// robot's, whose dataset its videos join.
    pub fn for_embodiment(
        spec: &TaskSpec,
        registry: &Registry,
        embodiment: Embodiment,
    ) -> Result<Self, SpecErrors> {
        Self::build(spec, registry, None, embodiment)
    }

    /// The simulator of `spec` with its robot and guard, driven by `policy` instead of the
    /// expert (e.g. a trained policy under evaluation).
    pub fn with_policy(
        spec: &TaskSpec,
        registry: &Registry,
        policy: Box<dyn Policy>,
    ) -> Result<Self, SpecErrors> {
        Self::build(spec, registry, Some(policy), Embodiment::Robot)
    }

    fn build(
        task: &TaskSpec,
        registry: &Registry,
        policy: Option<Box<dyn Policy>>,
        embodiment: Embodiment,
    ) -> Result<Self, SpecErrors> {
        // The spec's robot: its name and dimensions are what the run's datasets record.
        let robot_plugin = task.plugin_name(&task.robot.plugin);
        let spec_robot = registry
            .create::<kind::RobotKind>(&robot_plugin, &task.robot.params)
            .map_err(|e| task.error_at("robot.plugin", e.to_string()))?;
        let description = spec_robot.description();
        let model = check_robot(task, &robot_plugin, &description)?;
        let robot_info = spec_robot.info();
        let performer = match embodiment {
            Embodiment::Robot => None,
            Embodiment::Human => {
                let start = model
                    .tcp_pose(&description.home.arm)
                    .map_err(|e| task.error_at("robot.plugin", e.to_string()))?;
                Some(human_spec(task, &start, description.home.gripper_width))
            }
        };
        let spec = performer.as_ref().unwrap_or(task);
        let sim = SimSpec::from_task(spec)?;
        let env = SimEnvironment::from_sim_spec(spec, &sim)?;
        // An instance of the performing robot plugin for its action space (the expert's TCP
        // targets become actions through it), checked for what the simulator needs of a robot
        // before the runtime creates the one it commands.
        let actions = match embodiment {
            Embodiment::Robot => spec_robot,
            Embodiment::Human => {
                let hand = registry
                    .create::<kind::RobotKind>(HUMAN_HAND_PLUGIN, &spec.robot.params)
                    .map_err(|e| {
                        task.error_at(
                            "robot.plugin",
                            format!(
                                "the human embodiment needs the `{HUMAN_HAND_PLUGIN}` robot \
                                 plugin (crate skil-robot-human) to start where `{robot_plugin}` \
                                 starts: {e}"
                            ),
                        )
                    })?;
                check_robot(spec, HUMAN_HAND_PLUGIN, &hand.description())?;
                hand
            }
        };
        let scene = SimHandle::new(env);
        let dt = 1.0 / spec.task.control_hz;
        let mut expert = None;
        let policy = match policy {
            Some(p) => Some(p),
            None => sim
                .expert
                .as_ref()
                .filter(|e| !e.phase.is_empty())
                .map(|e| {
                    let noise = e.noise.map_or(0.0, |n| n.position);
                    let mut p = ExpertPolicy::new(Expert::new(e, dt), scene.clone(), actions)
                        .with_noise(noise, spec.task.seed);
                    if embodiment == Embodiment::Human {
                        p = p.with_human_style(spec.task.seed);
                    }
                    expert = Some(p.progress());
                    Box::new(p) as Box<dyn Policy>
                }),
        };
        let supplied = Supplied {
            environment: Some(Box::new(scene.clone())),
            policy,
        };
        let runtime = Runtime::from_spec_with(spec, registry, supplied).map_err(|e| match e {
            RuntimeError::Spec(e) => SpecErrors::from(e),
            RuntimeError::Plugin(e) => spec.error_at("robot.plugin", e.to_string()).into(),
        })?;
        Ok(Self {
            runtime,
            scene,
            expert,
            robot_plugin,
            robot_info,
            embodiment,
            dt,
            max_steps: spec.task.max_steps,
        })
    }

    /// The runtime that drives the task.
    pub fn runtime(&self) -> &Runtime {
        &self.runtime
    }

    /// The runtime, mutable (to tick it, record episodes, add perception).
    pub fn runtime_mut(&mut self) -> &mut Runtime {
        &mut self.runtime
    }

    /// The runtime alone (the simulator lives on as its environment).
    pub fn into_runtime(self) -> Runtime {
        self.runtime
    }

    /// The simulator, locked for reading its privileged state between ticks.
    pub fn env(&self) -> MutexGuard<'_, SimEnvironment> {
        self.scene.lock()
    }

    /// The handle to the simulator the runtime drives.
    pub fn scene(&self) -> &SimHandle {
        &self.scene
    }

    /// The spec robot's names and dimensions (also for a human embodiment: the dataset's).
    pub fn robot_info(&self) -> &RobotInfo {
        &self.robot_info
    }

    /// The robot plugin's name in the spec.
    pub fn robot_plugin(&self) -> &str {
        &self.robot_plugin
    }

    /// Who performs the task.
    pub fn embodiment(&self) -> Embodiment {
        self.embodiment
    }

    /// Seconds per control tick.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The spec's episode length in ticks.
    pub fn max_steps(&self) -> u32 {
        self.max_steps
    }

    /// The expert's progress, when the runtime's policy is the spec's scripted expert.
    pub fn expert(&self) -> Option<&ExpertProgress> {
        self.expert.as_ref()
    }

    /// Whether the runtime's policy is the spec's scripted expert.
    pub fn has_expert(&self) -> bool {
        self.expert.is_some()
    }

    /// Starts an episode through the runtime: the scene of `setup`, the robot at home and
    /// Active, the policy (the expert at its first phase) reset.
    pub fn reset(&mut self, setup: &EpisodeSetup) -> Result<(), RuntimeError> {
        self.runtime.reset_episode(setup.clone())
    }

    /// A camera frame of the current state, outside the ticks (a still of the scene).
    pub fn render(&self) -> CameraFrame {
        self.scene.lock().render_frame()
    }
}

/// What the simulator needs of a robot plugin: a description whose URDF builds a kinematic
/// model (the simulated links and the guard) with a home configuration.
fn check_robot(
    spec: &TaskSpec,
    name: &str,
    description: &RobotDescription,
) -> Result<RobotModel, SpecErrors> {
    crate::robot::described_robot(description)
        .map(|(model, _)| model)
        .map_err(|e| {
            spec.error_at("robot.plugin", format!("`{name}` cannot be simulated: {e}"))
                .into()
        })
}
