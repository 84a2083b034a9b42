//! [`SkilPlugin`]: the runtime as a `bevy_app` plugin (cargo feature `bevy_app`), for hosts
//! built on bevy's `App`. `App::add_plugins(SkilPlugin::new(config))` does what a host of a bare
//! `World` does by hand ([`init_world`], [`add_to_schedule`], [`begin_episode`]): it inserts the
//! runtime's resources, spawns the robot and camera entities, and adds the seven sets and the
//! framework's systems to one of the app's schedules — `Update` unless
//! [`SkilPlugin::in_schedule`] names another, such as `FixedUpdate` paced by bevy_time's
//! `Time<Fixed>` at the control rate. The host adds its own systems to the sets
//! (`.in_set(SkilSet::Sense)` to report the robot's state, `SkilSet::Step` to apply the guarded
//! command); the policy is given here or inserted as a [`PolicyPlugin`] resource.

use std::sync::Mutex;

use bevy_app::{App, Plugin, Update};
use bevy_ecs::intern::Interned;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;
use skil_core::plugin::{EpisodeSetup, Policy, Split};

use crate::{PolicyPlugin, RuntimeConfig, add_to_schedule, begin_episode, init_world};

/// The robot and camera entities the plugin spawned.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct SkilEntities {
    /// Carries the robot's `SensedState`, `ActuatorCommand` and the stages' actions.
    pub robot: Entity,
    /// Carries the latest camera frame and descriptors.
    pub camera: Entity,
}

/// The SKIL runtime as a bevy `Plugin`.
pub struct SkilPlugin {
    config: RuntimeConfig,
    schedule: Interned<dyn ScheduleLabel>,
    /// Taken by [`Plugin::build`], which runs once with `&self`.
    policy: Mutex<Option<Box<dyn Policy>>>,
    first_episode: EpisodeSetup,
}

impl SkilPlugin {
    /// The runtime with `config`, in the `Update` schedule, without a policy (insert a
    /// [`PolicyPlugin`] resource or use [`SkilPlugin::with_policy`]).
    pub fn new(config: RuntimeConfig) -> Self {
        Self {
            config,
            schedule: Update.intern(),
            policy: Mutex::new(None),
            first_episode: EpisodeSetup {
                seed: 0,
                split: Split::Train,
                situation: 0,
                instance: None,
            },
        }
    }

    /// Runs the sets in `label` instead of `Update` (one run of that schedule is one control
    /// tick).
    pub fn in_schedule(mut self, label: impl ScheduleLabel) -> Self {
        self.schedule = label.intern();
        self
    }

    /// Installs `policy` as the runtime's policy.
    pub fn with_policy(self, policy: Box<dyn Policy>) -> Self {
        Self {
            policy: Mutex::new(Some(policy)),
            ..self
        }
    }

    /// The setup of the episode that starts when the plugin is added (default: seed 0, train
    /// split, situation 0); later episodes start with [`begin_episode`].
    pub fn first_episode(mut self, setup: EpisodeSetup) -> Self {
        self.first_episode = setup;
        self
    }
}

impl Plugin for SkilPlugin {
    fn build(&self, app: &mut App) {
        let (robot, camera) = init_world(app.world_mut(), &self.config);
        app.insert_resource(SkilEntities { robot, camera });
        // A poisoned lock only means another thread panicked while holding it; the policy
        // inside is still whole.
        let policy = self
            .policy
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .take();
        if let Some(policy) = policy {
            app.insert_resource(PolicyPlugin::new(policy));
        }
        begin_episode(app.world_mut(), self.first_episode.clone());
        app.init_schedule(self.schedule);
        app.edit_schedule(self.schedule, add_to_schedule);
    }
}
