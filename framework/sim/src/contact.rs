//! Who touches whom: the robot links in contact with an object, and whether the gripper holds
//! it. Holding is judged from rapier's active contacts only (nothing is welded), so a grasp
//! counts exactly when friction could carry the object.

use std::collections::HashSet;

use bevy_ecs::prelude::*;
use rapier3d::prelude::RigidBodyHandle;

use crate::error::SimResult;
use crate::physics::{Physics, SimBody};
use crate::robot::{ROBOT, SimRobot};
use crate::view::SceneView;

/// The robot bodies touching any body of `object` with an active contact.
pub fn robot_bodies_touching(world: &World, object: &str) -> SimResult<HashSet<RigidBodyHandle>> {
    let view = SceneView::new(world);
    let o = view.object(object)?;
    let Some(physics) = world.get_resource::<Physics>() else {
        return Ok(HashSet::new());
    };
    let robot: HashSet<RigidBodyHandle> = match world.try_query::<&SimBody>() {
        Some(mut q) => q
            .iter(world)
            .filter(|b| b.object == ROBOT)
            .map(|b| b.handle)
            .collect(),
        None => HashSet::new(),
    };
    let p = &physics.0;
    let mut touching = HashSet::new();
    for &body in &o.bodies {
        let Some(b) = p.bodies.get(body) else {
            continue;
        };
        for &c in b.colliders() {
            for pair in p.narrow_phase.contact_pairs_with(c) {
                if !pair.has_any_active_contact() {
                    continue;
                }
                let other = if pair.collider1 == c {
                    pair.collider2
                } else {
                    pair.collider1
                };
                if let Some(parent) = p.colliders.get(other).and_then(|c| c.parent())
                    && robot.contains(&parent)
                {
                    touching.insert(parent);
                }
            }
        }
    }
    Ok(touching)
}

/// Whether the robot holds `object`: both fingers of a parallel gripper touch it, or, for a hand
/// without dynamic fingers, at least two of its links do.
pub fn is_held(world: &World, object: &str) -> SimResult<bool> {
    let touching = robot_bodies_touching(world, object)?;
    let fingers = world
        .get_resource::<SimRobot>()
        .map(SimRobot::finger_bodies)
        .unwrap_or_default();
    Ok(if fingers.len() >= 2 {
        fingers.iter().all(|f| touching.contains(f))
    } else {
        touching.len() >= 2
    })
}
