//! The same host as [`crate::Host`] built on bevy's `App`: [`SkilPlugin`] adds the runtime,
//! and the host adds its arm, its light and its systems to the app, in the framework's sets of
//! the `Update` schedule. One `App::update` is one control tick.

use bevy_app::{App, Update};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::SingleThreadedExecutor;
use skil_runtime::{RuntimeConfig, SkilPlugin, SkilSet};

use crate::{
    CONTROL_HZ, CommandLog, Light, PhysicsSteps, ReachPolicy, SimArm, blink, sense_arm, step_arm,
};

/// The host as a bevy `App`.
pub struct AppHost {
    /// The app: the host's world, schedules and systems with the SKIL runtime added.
    pub app: App,
}

impl AppHost {
    /// Builds the app with an arm at rest at zero and a reaching policy towards `goal`.
    pub fn new(goal: [f32; 2]) -> Self {
        let mut app = App::new();
        app.world_mut().spawn(SimArm {
            q: [0.0; 2],
            qd: [0.0; 2],
            target: [0.0; 2],
        });
        app.world_mut().spawn(Light { on: false });
        app.insert_resource(PhysicsSteps::default())
            .insert_resource(CommandLog::default())
            .add_plugins(
                SkilPlugin::new(RuntimeConfig {
                    control_hz: CONTROL_HZ,
                    max_steps: 1000,
                    obs_horizon: 1,
                    ..Default::default()
                })
                .with_policy(Box::new(ReachPolicy { goal, gain: 0.3 })),
            )
            .add_systems(
                Update,
                (
                    sense_arm.in_set(SkilSet::Sense),
                    step_arm.in_set(SkilSet::Step),
                    blink.after(SkilSet::Evaluate),
                ),
            );
        // The same executor as the bare-world host, so both run their systems in one order.
        app.edit_schedule(Update, |s| {
            s.set_executor(SingleThreadedExecutor::new());
        });
        Self { app }
    }

    /// Runs `n` control ticks.
    pub fn run(&mut self, n: usize) {
        for _ in 0..n {
            self.app.update();
        }
    }

    /// The arm's joint state.
    pub fn arm(&mut self) -> SimArm {
        let world = self.app.world_mut();
        let mut q = world.query::<&SimArm>();
        q.single(world).cloned().unwrap_or(SimArm {
            q: [f64::NAN; 2],
            qd: [f64::NAN; 2],
            target: [f64::NAN; 2],
        })
    }
}
