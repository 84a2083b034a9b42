//! The simulator's `Step` system: the physics steps of one control tick, with the robot's joint
//! drives and the friction motors applied before each. It sits above [`crate::physics`] and
//! [`crate::robot`] because it drives both.

use bevy_ecs::prelude::*;

use crate::physics::friction::FrictionJoints;
use crate::physics::{Physics, PhysicsSettings, StepRequest};
use crate::robot::SimRobot;

/// Advances the physics by the [`StepRequest`] with [`PhysicsSettings::steps_for`] steps, moving
/// the robot ([`SimRobot`]) and the joint friction motors before each one. An
/// exclusive system: it owns the world while it steps.
pub fn step_physics(world: &mut World) {
    let Some(duration) = world.get_resource::<StepRequest>().map(|r| r.0) else {
        return;
    };
    let settings = world
        .get_resource::<PhysicsSettings>()
        .copied()
        .unwrap_or(PhysicsSettings {
            dt: 0.002,
            substeps: 1,
        });
    let n = settings.steps_for(duration);
    if n == 0 {
        return;
    }
    let h = (duration / f64::from(n)) as f32;
    let mut friction = world.remove_resource::<FrictionJoints>();
    let mut robot = world.remove_resource::<SimRobot>();
    let mut physics = world.resource_mut::<Physics>();
    let params = &mut physics.0.integration_parameters;
    params.dt = h;
    // rapier's contact stiffness defaults are tuned for 60 Hz steps (natural frequency 30 Hz,
    // ω·dt ≈ 3). Keep that ratio at our step: at 2 ms a light object squeezed by a 20 N finger
    // sinks 0.3 mm into it instead of 2 cm.
    params.contact_softness.natural_frequency = 0.25 / h;
    params.static_contact_softness.natural_frequency = 0.5 / h;
    for k in 1..=n {
        if let Some(f) = friction.as_mut() {
            f.apply(&mut physics);
        }
        if let Some(r) = robot.as_mut() {
            r.before_substep(&mut physics, k, n);
        }
        physics.0.step();
    }
    if let Some(r) = robot.as_mut() {
        r.after_tick(&physics, duration);
    }
    if let Some(f) = friction {
        world.insert_resource(f);
    }
    if let Some(r) = robot {
        world.insert_resource(r);
    }
    world.insert_resource(StepRequest(0.0));
}
