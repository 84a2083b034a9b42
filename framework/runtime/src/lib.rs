//! The runtime: one bevy_ecs [`World`] per run and one [`Schedule`] of seven chained system sets
//! ([`SkilSet`]) executed once per fixed control tick.
//!
//! Two ways to use it:
//! - [`Runtime`] owns the world and the schedule: build it from a spec (or plugin by plugin),
//!   then [`Runtime::reset_episode`] and [`Runtime::tick`] / [`Runtime::run_episode`].
//! - A host simulator embeds the framework in its own world: [`add_to_schedule`] adds the sets
//!   and systems to the host's schedule, [`init_world`] inserts the resources and spawns the robot
//!   and camera entities. The host writes [`SensedState`] and [`LatestFrame`] (in or before
//!   `Sense`), and reads [`ActuatorCommand`] (after `Guard`). See `examples/embed-host`.
//!   A host built on bevy's `App` adds `SkilPlugin` instead (cargo feature `bevy_app`), which
//!   does the same in `Plugin::build`.

#[cfg(feature = "bevy_app")]
pub mod app;
pub mod inference;
mod metrics;
mod recorder;
mod sets;
mod state;
mod systems;

use std::time::{Duration, Instant};

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};

#[cfg(feature = "bevy_app")]
pub use app::{SkilEntities, SkilPlugin};
pub use inference::InferenceWorker;
pub use metrics::{LatencyStats, LatencySummary, Metrics};
pub use recorder::{EpisodeRecorder, RecordLayout};
pub use sets::{SkilSet, TickBookkeeping, configure_sets};
pub use state::*;
pub use systems::{ASYNC_STALE_ACTIONS, GUARD_GRIPPER_APPLIED, GUARD_REJECT_PREFIX};

use skil_core::plugin::{
    Environment, EnvironmentCamera, EpisodeSetup, Lifecycle, PluginContext, PluginError, Policy,
    Registry, kind,
};
use skil_core::spec::{SpecError, TaskSpec};
use skil_core::types::{ObsWindow, RobotState};
use skil_dataset::EpisodeData;
use skil_hal::Hal;
use skil_safety::{BasicGuard, CommandGuard, SafetyConfig, SafetyGuard};

/// The label of the runtime's own schedule.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct ControlTick;

/// Whether ticks are paced to wall-clock time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pacing {
    /// Run ticks back to back (simulation: time is the tick count × dt).
    #[default]
    AsFastAsPossible,
    /// Sleep so that ticks start every `dt` seconds of wall-clock time (real robots).
    RealTime,
}

/// Metrics stage of the time between the starts of consecutive real-time ticks.
pub const TICK_PERIOD: &str = "tick_period";
/// Metrics stage of how far each real-time tick period was from the control period.
pub const TICK_JITTER: &str = "tick_jitter";
/// Metrics stage of the work of one tick (its sets, without the wait for its start).
pub const TICK_WORK: &str = "tick_work";

/// Settings of a run that do not come from plugins.
#[derive(Debug, Clone, PartialEq)]
pub struct RuntimeConfig {
    /// Control rate, Hz.
    pub control_hz: f64,
    /// Episode step limit.
    pub max_steps: u64,
    /// Observation horizon T_o of the window given to the policy.
    pub obs_horizon: usize,
    /// Wall-clock pacing.
    pub pacing: Pacing,
}

impl Default for RuntimeConfig {
    fn default() -> Self {
        Self {
            control_hz: 10.0,
            max_steps: 200,
            obs_horizon: 2,
            pacing: Pacing::AsFastAsPossible,
        }
    }
}

/// Why a runtime could not be built or driven.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// A plugin could not be created or failed outside a tick.
    #[error("{0}")]
    Plugin(#[from] PluginError),
    /// The spec names something the runtime cannot use.
    #[error("{0}")]
    Spec(#[from] SpecError),
}

/// Adds the seven sets and the framework's systems to a host's `schedule`.
pub fn add_to_schedule(schedule: &mut Schedule) {
    configure_sets(schedule);
    schedule.add_systems((
        (systems::sense_robot, systems::sense_camera).in_set(SkilSet::Sense),
        systems::perceive.in_set(SkilSet::Perceive),
        systems::decide
            .in_set(SkilSet::Decide)
            .run_if(not(resource_exists::<InferenceWorker>)),
        systems::decide_async
            .in_set(SkilSet::Decide)
            .run_if(resource_exists::<InferenceWorker>),
        systems::guard.in_set(SkilSet::Guard),
        systems::act.in_set(SkilSet::Act),
        systems::step_environment.in_set(SkilSet::Step),
        recorder::record
            .in_set(SkilSet::Evaluate)
            .before(systems::evaluate),
        systems::evaluate
            .in_set(SkilSet::Evaluate)
            .in_set(TickBookkeeping),
    ));
}

/// Inserts the runtime's resources into `world` and spawns the robot and camera entities.
/// Returns `(robot, camera)`.
pub fn init_world(world: &mut World, config: &RuntimeConfig) -> (Entity, Entity) {
    world.insert_resource(Clock {
        dt: 1.0 / config.control_hz,
        tick: 0,
        time: 0.0,
    });
    world.insert_resource(Episode {
        index: 0,
        setup: EpisodeSetup {
            seed: 0,
            split: Default::default(),
            situation: 0,
            instance: None,
        },
        max_steps: config.max_steps,
        end: None,
    });
    world.insert_resource(Metrics::default());
    world.insert_resource(Faults::default());
    world.insert_resource(ActionQueue::default());
    world.insert_resource(LastSafeCommand::default());
    world.insert_resource(LastRejection::default());
    world.insert_resource(EpisodeRecorder::default());
    world.insert_resource(Observations(ObsWindow::new(config.obs_horizon)));
    world.insert_resource(GuardStage::new(Box::new(BasicGuard)));
    let robot = world
        .spawn((
            RobotEntity,
            SensedState(RobotState::zeros(0)),
            ProposedCommand::default(),
            DecidedAction::default(),
            DecidedLabel::default(),
            GuardedAction::default(),
            ActuatorCommand::default(),
        ))
        .id();
    let camera = world
        .spawn((
            CameraEntity,
            LatestFrame::default(),
            LatestDescriptors::default(),
            LatestKeypoints::default(),
        ))
        .id();
    (robot, camera)
}

/// Clears per-episode state in `world` for a new episode (for hosts that embed the framework;
/// [`Runtime::reset_episode`] does this and resets the plugins).
pub fn begin_episode(world: &mut World, setup: EpisodeSetup) {
    if let Some(mut clock) = world.get_resource_mut::<Clock>() {
        clock.tick = 0;
        clock.time = 0.0;
    }
    if let Some(mut ep) = world.get_resource_mut::<Episode>() {
        ep.index += 1;
        ep.setup = setup;
        ep.end = None;
    }
    if let Some(mut obs) = world.get_resource_mut::<Observations>() {
        obs.0.clear();
    }
    if let Some(mut q) = world.get_resource_mut::<ActionQueue>() {
        q.0.clear();
    }
    if let Some(mut s) = world.get_resource_mut::<LastSafeCommand>() {
        s.0 = None;
    }
    if let Some(mut r) = world.get_resource_mut::<LastRejection>() {
        r.0 = None;
    }
    if let Some(mut r) = world.get_resource_mut::<EpisodeRecorder>() {
        r.begin();
    }
    if let Some(mut f) = world.get_resource_mut::<Faults>() {
        f.0.clear();
    }
}

/// Plugins a caller supplies to [`Runtime::from_spec_with`] instead of those the spec names.
#[derive(Default)]
pub struct Supplied {
    /// Used instead of `[task] environment`'s plugin (also when the spec names none).
    pub environment: Option<Box<dyn Environment>>,
    /// Used instead of `[policy] plugin`'s.
    pub policy: Option<Box<dyn Policy>>,
}

/// What one episode came to.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// How it ended.
    pub end: EpisodeEnd,
    /// Ticks run.
    pub steps: u64,
}

/// A run: one world, one schedule, the plugins as resources.
pub struct Runtime {
    world: World,
    schedule: Schedule,
    robot: Entity,
    camera: Entity,
    pacing: Pacing,
    /// When the last real-time tick started (for the period and jitter metrics).
    last_start: Option<Instant>,
    next_deadline: Option<Instant>,
}

impl Runtime {
    /// A runtime with no plugins (add them with the `with_*` methods).
    pub fn new(config: RuntimeConfig) -> Self {
        let mut world = World::new();
        let (robot, camera) = init_world(&mut world, &config);
        let mut schedule = Schedule::new(ControlTick);
        schedule.set_executor(SingleThreadedExecutor::new());
        add_to_schedule(&mut schedule);
        Self {
            world,
            schedule,
            robot,
            camera,
            pacing: config.pacing,
            last_start: None,
            next_deadline: None,
        }
    }

    /// Builds the runtime a spec describes: its control rate and step limit, the robot, and,
    /// where the spec names them, the environment and the policy (created through `registry`,
    /// each factory given the parsed spec in its [`PluginContext`]).
    pub fn from_spec(spec: &TaskSpec, registry: &Registry) -> Result<Self, RuntimeError> {
        Self::from_spec_with(spec, registry, Supplied::default())
    }

    /// [`Runtime::from_spec`] with plugins the caller built itself in place of the ones the
    /// spec names (a simulator it keeps a handle to, a policy with its checkpoint, a scripted
    /// expert). The robot and its guard always come from the spec.
    pub fn from_spec_with(
        spec: &TaskSpec,
        registry: &Registry,
        supplied: Supplied,
    ) -> Result<Self, RuntimeError> {
        let obs_horizon = match &supplied.policy {
            Some(p) => p.info().obs_horizon,
            None => spec.policy.as_ref().map_or(1, |p| p.obs_horizon),
        };
        let config = RuntimeConfig {
            control_hz: spec.task.control_hz,
            max_steps: u64::from(spec.task.max_steps),
            obs_horizon,
            pacing: Pacing::AsFastAsPossible,
        };
        let mut rt = Self::new(config);
        let robot_context = PluginContext::new(&spec.robot.params).with_spec(spec);
        let robot = registry
            .create_in::<kind::RobotKind>(&spec.plugin_name(&spec.robot.plugin), &robot_context)
            .map_err(|e| spec.error_at("robot.plugin", e.to_string()))?;
        let mut robot =
            Hal::new(robot).map_err(|e| spec.error_at("robot.plugin", e.to_string()))?;
        let env = match (supplied.environment, &spec.task.environment) {
            (Some(env), _) => Some(env),
            // An environment reads `[task.params]` and the spec's own sections (a simulator
            // its scene, camera and success predicates) from the context.
            (None, Some(name)) => {
                let context = PluginContext::new(&spec.task.params).with_spec(spec);
                Some(
                    registry
                        .create_in::<kind::Env>(&spec.plugin_name(name), &context)
                        .map_err(|e| spec.error_at("task.environment", e.to_string()))?,
                )
            }
            (None, None) => None,
        };
        let mut safety = SafetyConfig::from_spec(spec);
        if let Some(mut env) = env {
            let backend = env
                .connect_robot(robot.description())
                .map_err(|e| spec.error_at("task.environment", e.to_string()))?;
            if let Some(backend) = backend {
                safety.joints_fitted = backend.joints_are_fitted();
                robot
                    .set_backend(backend)
                    .map_err(|e| spec.error_at("task.environment", e.to_string()))?;
            }
            rt = rt.with_environment(env);
        }
        // The guard checks commands against the model of the robot's own URDF, knowing whether
        // the environment measures its joints or only its TCP.
        let guard = SafetyGuard::new(robot.model().clone(), safety)
            .map_err(|e| spec.error_at("safety", e))?;
        rt = rt.with_guard(Box::new(guard));
        rt = rt.with_robot(robot);
        let policy = match (supplied.policy, &spec.policy) {
            (Some(policy), _) => Some(policy),
            (None, Some(p)) => {
                let context = PluginContext::new(&p.params).with_spec(spec);
                Some(
                    registry
                        .create_in::<kind::PolicyKind>(&spec.plugin_name(&p.plugin), &context)
                        .map_err(|e| spec.error_at("policy.plugin", e.to_string()))?,
                )
            }
            (None, None) => None,
        };
        if let Some(policy) = policy {
            rt = rt.with_policy(policy);
        }
        Ok(rt)
    }

    /// Installs the robot (its HAL).
    pub fn with_robot(mut self, robot: Hal) -> Self {
        self.world
            .insert_resource(RobotPlugin::new(Box::new(robot)));
        self
    }
    /// Installs the policy.
    pub fn with_policy(mut self, policy: Box<dyn Policy>) -> Self {
        // The observation window is the policy's: a policy installed after construction would
        // otherwise be given windows of the spec's (or the default) horizon.
        let horizon = policy.info().obs_horizon;
        self.world
            .insert_resource(Observations(ObsWindow::new(horizon)));
        self.world.insert_resource(PolicyPlugin::new(policy));
        self
    }
    /// Sets the control rate and the pacing (e.g. a real-time run at another rate than the
    /// spec's, to measure tick jitter).
    pub fn with_pacing(mut self, pacing: Pacing, control_hz: f64) -> Self {
        self.pacing = pacing;
        self.world.resource_mut::<Clock>().dt = 1.0 / control_hz;
        self.next_deadline = None;
        self
    }
    /// Moves the policy and the perception stage onto a worker thread, off the control tick
    /// (see [`inference`] for the hand-over rule). For real robots, where a tick must not wait
    /// for the backbone; simulations keep the default, in which the tick waits and every chunk
    /// answers the newest observation. Without a policy this changes nothing.
    pub fn with_async_inference(mut self) -> Self {
        let Some(policy) = self.world.remove_resource::<PolicyPlugin>() else {
            return self;
        };
        let policy = policy.0.into_inner().unwrap_or_else(|e| e.into_inner());
        let perception = self
            .world
            .remove_resource::<PerceptionStage>()
            .map(|p| p.0.into_inner().unwrap_or_else(|e| e.into_inner()));
        self.world
            .insert_resource(InferenceWorker::spawn(policy, perception));
        self
    }
    /// Installs the environment.
    pub fn with_environment(mut self, env: Box<dyn Environment>) -> Self {
        self.world.insert_resource(EnvironmentPlugin::new(env));
        self
    }
    /// Installs the perception pipeline.
    pub fn with_perception(mut self, perception: Box<dyn Perception>) -> Self {
        self.world.insert_resource(PerceptionStage::new(perception));
        self
    }
    /// Replaces the safety guard (default: [`BasicGuard`]).
    pub fn with_guard(mut self, guard: Box<dyn CommandGuard>) -> Self {
        self.world.insert_resource(GuardStage::new(guard));
        self
    }

    /// The world, for inspection.
    pub fn world(&self) -> &World {
        &self.world
    }
    /// The world, to add entities, resources or systems' data.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }
    /// The schedule, to add systems to the sets.
    pub fn schedule_mut(&mut self) -> &mut Schedule {
        &mut self.schedule
    }
    /// The robot entity.
    pub fn robot_entity(&self) -> Entity {
        self.robot
    }
    /// The camera entity.
    pub fn camera_entity(&self) -> Entity {
        self.camera
    }
    /// The environment's camera ([`Environment::camera`]), when it has an environment that
    /// knows it.
    pub fn environment_camera(&self) -> Option<EnvironmentCamera> {
        let env = self.world.get_resource::<EnvironmentPlugin>()?;
        let env = env.0.lock().unwrap_or_else(|e| e.into_inner());
        env.camera()
    }
    /// Latency and counters so far.
    pub fn metrics(&self) -> &Metrics {
        self.world.resource::<Metrics>()
    }
    /// The current episode.
    pub fn episode(&self) -> &Episode {
        self.world.resource::<Episode>()
    }
    /// Records every following episode (frames of `layout`'s sizes) until called with `None`;
    /// [`Runtime::take_recording`] returns each episode's recording.
    pub fn record_episodes(&mut self, layout: Option<RecordLayout>) {
        self.world
            .resource_mut::<EpisodeRecorder>()
            .set_layout(layout);
    }
    /// The recording of the current episode so far (one entry per tick that executed an
    /// action), leaving none; `None` when recording is off.
    pub fn take_recording(&mut self) -> Option<EpisodeData> {
        self.world.resource_mut::<EpisodeRecorder>().take()
    }
    /// Why the guard last refused a command in this episode.
    pub fn last_rejection(&self) -> Option<&str> {
        self.world.resource::<LastRejection>().0.as_deref()
    }
    /// Control ticks run in this episode.
    pub fn steps(&self) -> u64 {
        self.world.resource::<Clock>().tick
    }
    /// The action executed in the last tick (before it became a command).
    pub fn last_action(&self) -> Option<&skil_core::types::Action> {
        self.world
            .get::<DecidedAction>(self.robot)
            .and_then(|a| a.0.as_ref())
    }
    /// The latest camera frame (rendered in the last tick's `Sense`).
    pub fn latest_frame(&self) -> Option<&skil_core::types::CameraFrame> {
        self.world
            .get::<LatestFrame>(self.camera)
            .and_then(|f| f.0.as_deref())
    }
    /// The command that passed the guard in the last tick.
    pub fn last_command(&self) -> Option<&skil_core::types::Command> {
        self.world
            .get::<ActuatorCommand>(self.robot)
            .and_then(|c| c.0.as_ref())
    }

    /// Starts a new episode: brings the robot to Active, resets environment, robot and policy,
    /// clears the observation window and the action queue, and reads the first state.
    pub fn reset_episode(&mut self, setup: EpisodeSetup) -> Result<(), RuntimeError> {
        if let Some(mut env) = self.world.get_resource_mut::<EnvironmentPlugin>() {
            env.get().reset(&setup)?;
        }
        if let Some(mut robot) = self.world.get_resource_mut::<RobotPlugin>() {
            let robot = robot.get();
            if robot.lifecycle() == Lifecycle::Unconfigured {
                robot.configure()?;
            }
            if robot.lifecycle() == Lifecycle::Inactive {
                robot.activate()?;
            }
            robot.reset()?;
            let state = robot.state()?;
            if let Some(mut s) = self.world.get_mut::<SensedState>(self.robot) {
                s.0 = state;
            }
        }
        if let Some(mut policy) = self.world.get_resource_mut::<PolicyPlugin>() {
            policy.get().reset();
        }
        if let Some(mut perception) = self.world.get_resource_mut::<PerceptionStage>() {
            perception.get().reset();
        }
        if let Some(mut worker) = self.world.get_resource_mut::<InferenceWorker>() {
            worker.reset();
        }
        begin_episode(&mut self.world, setup);
        self.next_deadline = None;
        self.last_start = None;
        Ok(())
    }

    /// Runs one control tick (all seven sets). Returns how the episode ended, if it did.
    pub fn tick(&mut self) -> Option<EpisodeEnd> {
        if self.pacing == Pacing::RealTime {
            let dt = Duration::from_secs_f64(self.world.resource::<Clock>().dt);
            let now = Instant::now();
            let deadline = self.next_deadline.unwrap_or(now);
            if deadline > now {
                std::thread::sleep(deadline - now);
            }
            self.next_deadline = Some(deadline.max(now) + dt);
        }
        let start = Instant::now();
        if self.pacing == Pacing::RealTime {
            // The period between tick starts and its distance from the control period: the
            // jitter a real robot's controller sees.
            let dt = self.world.resource::<Clock>().dt;
            if let Some(prev) = self.last_start {
                let period = (start - prev).as_secs_f64();
                let mut m = self.world.resource_mut::<Metrics>();
                m.record_stage(TICK_PERIOD, period);
                m.record_stage(TICK_JITTER, (period - dt).abs());
            }
            self.last_start = Some(start);
        }
        self.schedule.run(&mut self.world);
        self.world
            .resource_mut::<Metrics>()
            .record_stage(TICK_WORK, start.elapsed().as_secs_f64());
        self.world.resource::<Episode>().end.clone()
    }

    /// Resets and ticks until the episode ends.
    pub fn run_episode(&mut self, setup: EpisodeSetup) -> Result<EpisodeSummary, RuntimeError> {
        self.reset_episode(setup)?;
        loop {
            if let Some(end) = self.tick() {
                return Ok(EpisodeSummary {
                    end,
                    steps: self.world.resource::<Clock>().tick,
                });
            }
        }
    }
}

#[cfg(test)]
mod tests;
