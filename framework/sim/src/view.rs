//! Read-only questions about the scene in a world: where is a frame, what is a joint's
//! position, what does the camera see. Names are `object` or `object.frame` / `object.part`.

use bevy_ecs::prelude::*;
use nalgebra::Isometry3;
use skil_core::types::SegmentPoses;
use skil_kinematics::convert_glam::isometry_from_pose;

use crate::camera::RenderItem;
use crate::error::{SimError, SimResult};
use crate::physics::{JointState, ObjectJoint, Physics, SceneObject};

/// A read-only view of a simulated world.
#[derive(Clone, Copy)]
pub struct SceneView<'w> {
    world: &'w World,
}

impl<'w> SceneView<'w> {
    /// A view of `world` (which must hold a [`Physics`] resource).
    pub fn new(world: &'w World) -> Self {
        Self { world }
    }

    fn physics(&self) -> SimResult<&'w Physics> {
        self.world.get_resource::<Physics>().ok_or_else(|| {
            SimError::spec(
                "scene",
                "the world has no physics (reset the environment first)",
            )
        })
    }

    /// Every object of the scene.
    pub fn objects(&self) -> Vec<&'w SceneObject> {
        let Some(mut q) = self.world.try_query::<&SceneObject>() else {
            return Vec::new();
        };
        let mut v: Vec<&SceneObject> = q.iter(self.world).collect();
        v.sort_by(|a, b| a.name.cmp(&b.name));
        v
    }

    /// The object named `name`.
    pub fn object(&self, name: &str) -> SimResult<&'w SceneObject> {
        let objects = self.objects();
        objects
            .iter()
            .find(|o| o.name == name)
            .copied()
            .ok_or_else(|| {
                SimError::unknown("object", name, objects.iter().map(|o| o.name.as_str()))
            })
    }

    /// The current pose (base frame) of `object` (its object frame) or `object.frame`.
    pub fn frame_pose(&self, name: &str) -> SimResult<Isometry3<f64>> {
        let (object, frame) = match name.split_once('.') {
            Some((o, f)) => (o, Some(f)),
            None => (name, None),
        };
        let o = self.object(object)?;
        let physics = self.physics()?;
        let body_pose = |i: usize| -> SimResult<Isometry3<f64>> {
            let b = physics.0.bodies.get(o.bodies[i]).ok_or_else(|| {
                SimError::spec("scene", format!("body {i} of `{object}` is gone"))
            })?;
            Ok(isometry_from_pose(b.position()))
        };
        let bp = &o.blueprint;
        match frame {
            None => Ok(body_pose(0)? * bp.bodies[0].pose.inverse()),
            Some(f) => {
                let fb = bp.find_frame(f).ok_or_else(|| {
                    SimError::unknown("frame", name, bp.frames.iter().map(|f| f.name.as_str()))
                })?;
                // Body pose × (frame in the body frame, from their rest poses in the object frame).
                Ok(body_pose(fb.body)? * bp.bodies[fb.body].pose.inverse() * fb.pose)
            }
        }
    }

    /// The state of joint `joint` of `object`.
    pub fn joint(&self, object: &str, joint: &str) -> SimResult<JointState> {
        let o = self.object(object)?;
        let physics = self.physics()?;
        let mut q = self
            .world
            .try_query::<&ObjectJoint>()
            .ok_or_else(|| SimError::unknown("joint", joint, []))?;
        let found = q
            .iter(self.world)
            .find(|j| j.object == object && j.name == joint);
        match found {
            Some(j) => j.state(physics).ok_or_else(|| {
                SimError::spec(
                    "scene",
                    format!("a body of joint `{object}.{joint}` is gone"),
                )
            }),
            None => Err(SimError::unknown(
                "joint",
                &format!("{object}.{joint}"),
                o.blueprint.joints.iter().map(|j| j.name.as_str()),
            )),
        }
    }

    /// What the camera sees: every enabled collider with its segment id (`user_data`).
    pub fn render_items(&self) -> SimResult<Vec<RenderItem>> {
        Ok(render_items(self.physics()?))
    }

    /// The pose of each segment `1..=count`'s rigid body: the parent body of the first enabled
    /// collider that carries the segment id (every collider of a segment sits on one body).
    /// Segments without a collider (none in today's scenes) have no pose.
    pub fn segment_poses(&self, count: usize) -> SimResult<SegmentPoses> {
        let p = &self.physics()?.0;
        let mut poses = vec![None; count];
        for (_, c) in p.colliders.iter().filter(|(_, c)| c.is_enabled()) {
            let Some(slot) = usize::try_from(c.user_data)
                .ok()
                .and_then(|id| id.checked_sub(1))
                .and_then(|i| poses.get_mut(i))
            else {
                continue;
            };
            if slot.is_some() {
                continue;
            }
            let pose = match c.parent().and_then(|b| p.bodies.get(b)) {
                Some(body) => *body.position(),
                None => *c.position(),
            };
            *slot = Some(isometry_from_pose(&pose));
        }
        Ok(SegmentPoses::new(poses))
    }
}

/// Every enabled collider of `physics` as a camera item (the segment id is the collider's
/// `user_data`, which the spawners set).
pub fn render_items(physics: &Physics) -> Vec<RenderItem> {
    physics
        .0
        .colliders
        .iter()
        .filter(|(_, c)| c.is_enabled())
        .map(|(_, c)| RenderItem {
            shape: c.shared_shape().clone(),
            pose: *c.position(),
            segment: u16::try_from(c.user_data).unwrap_or(0),
        })
        .collect()
}
