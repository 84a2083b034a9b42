//! rapier3d in bevy_ecs: rapier's sets live in the [`Physics`] resource, every rigid body of the
//! scene is an entity whose [`SimBody`] component holds its rapier handle (with [`SceneObject`]
//! on the object's entity and [`ObjectJoint`] on each joint's), and [`step_physics`] advances
//! the world in the runtime's `Step` set with the spec's physics step.

mod components;
pub mod friction;
mod joints;
mod spawn;

pub use components::{ObjectJoint, SceneObject, SimBody};
pub use joints::JointState;
pub use spawn::{groups, spawn_object, spawn_table};

use bevy_ecs::prelude::*;
use rapier3d::prelude::{PhysicsWorld, Vector};

/// rapier's state: bodies, colliders, joints, broad and narrow phase, solver.
#[derive(Resource)]
pub struct Physics(pub PhysicsWorld);

impl Default for Physics {
    fn default() -> Self {
        let mut world = PhysicsWorld::new();
        // The framework's base frame is z-up.
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        Self(world)
    }
}

/// The spec's physics step: `dt` seconds per step, `substeps` steps per control tick.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct PhysicsSettings {
    /// Physics step, seconds.
    pub dt: f64,
    /// Steps per control tick.
    pub substeps: u32,
}

impl PhysicsSettings {
    /// The number of steps that advance `duration` seconds: `duration / dt` rounded, at least
    /// one for any positive duration (a control period that is not a multiple of `dt` is
    /// covered by slightly shorter or longer steps, never by skipping time).
    pub fn steps_for(&self, duration: f64) -> u32 {
        if duration <= 0.0 || self.dt <= 0.0 {
            return 0;
        }
        ((duration / self.dt).round() as u32).max(1)
    }
}

/// How much simulated time the next run of [`step_physics`] advances, seconds. The environment
/// sets it before running the `Step` set; it is cleared after the step.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq)]
pub struct StepRequest(pub f64);

#[cfg(test)]
mod tests;
