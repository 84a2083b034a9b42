//! Components a host fills and reads, and the resources of a run.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use bevy_ecs::component::Component;
use bevy_ecs::resource::Resource;

use skil_core::plugin::{Environment, EpisodeSetup, PluginResult, Policy};
use skil_core::types::{
    Action, ActionChunk, CameraFrame, Command, DescriptorFrame, ObsWindow, Pixel, RobotState,
};
use skil_hal::Hal;
use skil_safety::CommandGuard;

/// Marks the robot entity.
#[derive(Component, Debug, Default, Clone, Copy)]
pub struct RobotEntity;

/// Marks a camera entity.
#[derive(Component, Debug, Default, Clone, Copy)]
pub struct CameraEntity;

/// The robot's latest state. Filled in `Sense` by the robot plugin, or by a host simulator.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct SensedState(pub RobotState);

/// The latest camera frame. Filled in `Sense` by the environment, or by a host simulator.
/// Shared ([`Arc`]): the observation window and the inference worker hold it without copying
/// the images.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct LatestFrame(pub Option<Arc<CameraFrame>>);

/// The command that passed the guard this tick; a host reads it after `Guard` (e.g. in `Act` or
/// `Step`).
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct ActuatorCommand(pub Option<Command>);

/// The command the policy asked for this tick, before the guard (for logging and tests).
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct ProposedCommand(pub Option<Command>);

/// The action the policy's chunk gave for this tick (before it became a command), written in
/// `Decide`; `None` in a tick without one.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct DecidedAction(pub Option<Action>);

/// The policy's action when the guard let its command through unchanged; `None` when the guard
/// clamped or replaced it (then an environment that takes actions is given the action of the
/// guarded command, `Robot::action_towards` its TCP target), or in a tick without one.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct GuardedAction(pub Option<Action>);

/// The label the policy gave this tick's action (`ActionChunk::label`), what a recording keeps;
/// `None` when the action is its own label or in a tick without one.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct DecidedLabel(pub Option<Action>);

/// The keypoint descriptors of the latest frame, written in `Perceive`.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct LatestDescriptors(pub Option<DescriptorFrame>);

/// Where `Perceive` found the keypoints in the latest frame (pixels, in keypoint order), for a
/// perception stage that says ([`Perception::keypoint_pixels`]); what viewers draw on the image.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct LatestKeypoints(pub Option<Vec<Pixel>>);

/// Turns a camera frame into keypoint descriptors (backbone + reference keypoints + matching).
pub trait Perception: Send {
    /// Descriptors of `frame`.
    fn perceive(&mut self, frame: &CameraFrame) -> PluginResult<DescriptorFrame>;
    /// Forgets per-episode state (e.g. previous keypoint positions); called at episode start.
    fn reset(&mut self) {}
    /// Moves event counts gathered since the last call (e.g. depth holes) into `metrics`.
    fn record_metrics(&mut self, _metrics: &mut super::Metrics) {}
    /// The pixels of the keypoints found by the last [`Perception::perceive`], in keypoint order
    /// (`None` for a stage that does not locate keypoints in the image).
    fn keypoint_pixels(&self) -> Option<Vec<Pixel>> {
        None
    }
}

macro_rules! plugin_resource {
    ($(#[$doc:meta])* $name:ident, $obj:ty) => {
        $(#[$doc])*
        #[derive(Resource)]
        pub struct $name(pub Mutex<Box<$obj>>);

        impl $name {
            /// Wraps a plugin instance.
            pub fn new(plugin: Box<$obj>) -> Self {
                Self(Mutex::new(plugin))
            }
            /// Exclusive access to the plugin (calls are serialised by the runtime anyway).
            pub fn get(&mut self) -> &mut $obj {
                self.0.get_mut().unwrap_or_else(|e| e.into_inner()).as_mut()
            }
        }
    };
}

plugin_resource!(
    /// The robot (HAL) of the run.
    RobotPlugin, Hal
);
plugin_resource!(
    /// The policy of the run.
    PolicyPlugin, dyn Policy
);
plugin_resource!(
    /// The environment (simulator) of the run.
    EnvironmentPlugin, dyn Environment
);
plugin_resource!(
    /// The perception pipeline of the run.
    PerceptionStage, dyn Perception
);
plugin_resource!(
    /// The safety guard every command passes through.
    GuardStage, dyn CommandGuard
);

/// The fixed control clock.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    /// Control period, seconds.
    pub dt: f64,
    /// Ticks since the episode started.
    pub tick: u64,
    /// Seconds since the episode started (`tick × dt`).
    pub time: f64,
}

/// How an episode ended.
#[derive(Debug, Clone, PartialEq)]
pub enum EpisodeEnd {
    /// The success predicate held.
    Success,
    /// The step limit was reached first.
    Timeout,
    /// The environment reported that the task can no longer succeed.
    Failed,
    /// A plugin returned an error; the episode counts as failed with this reason.
    Fault(String),
}

/// The current episode.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct Episode {
    /// Index of the episode in this run.
    pub index: u64,
    /// How it was set up.
    pub setup: EpisodeSetup,
    /// Step limit (ticks).
    pub max_steps: u64,
    /// Set once the episode is over.
    pub end: Option<EpisodeEnd>,
}

/// The observation window the policy acts on.
#[derive(Resource, Debug, Clone)]
pub struct Observations(pub ObsWindow);

/// Actions of the last chunk that are still to be executed, oldest first, each with its label
/// when the chunk had labels.
#[derive(Resource, Debug, Clone, Default)]
pub struct ActionQueue(pub VecDeque<(Action, Option<Action>)>);

impl ActionQueue {
    /// Appends the actions of `chunk` from step `from` on, each with its label when the chunk
    /// has labels.
    pub fn enqueue(&mut self, chunk: &ActionChunk, from: usize) {
        self.0.extend((from..chunk.steps()).map(|t| {
            let labelled = chunk.is_labelled().then(|| chunk.label(t).to_vec());
            (chunk.step(t).to_vec(), labelled)
        }));
    }
}

/// The last command the guard let through, held when a command is rejected.
#[derive(Resource, Debug, Clone, Default)]
pub struct LastSafeCommand(pub Option<Command>);

/// Why the guard last refused a command in this episode.
#[derive(Resource, Debug, Clone, Default)]
pub struct LastRejection(pub Option<String>);

/// A plugin error raised by a system during a tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// The set it happened in.
    pub set: super::SkilSet,
    /// What failed.
    pub message: String,
}

/// Faults of the current tick, drained by the runtime after each tick.
#[derive(Resource, Debug, Clone, Default)]
pub struct Faults(pub Vec<Fault>);
