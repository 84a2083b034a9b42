//! The components of scene entities.

use std::sync::Arc;

use bevy_ecs::prelude::*;
use nalgebra::{Isometry3, Point3, Unit, Vector3};
use rapier3d::prelude::{ImpulseJointHandle, RigidBodyHandle};

use crate::objects::{JointKind, ObjectBlueprint};
use crate::segment::SegmentKind;

/// A rigid body of the scene: its rapier handle and the object it belongs to.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct SimBody {
    /// The rapier handle.
    pub handle: RigidBodyHandle,
    /// The object's name (`table`, a `[scene.objects]` name, `distractor_N`, `robot`).
    pub object: String,
    /// The body's name within the object.
    pub body: String,
}

/// An object of the scene (one entity per object; its bodies are [`SimBody`] entities).
#[derive(Component, Debug, Clone)]
pub struct SceneObject {
    /// Name.
    pub name: String,
    /// What it is.
    pub kind: SegmentKind,
    /// The instance it was built from.
    pub blueprint: Arc<ObjectBlueprint>,
    /// Handle of each blueprint body, in blueprint order.
    pub bodies: Vec<RigidBodyHandle>,
    /// Pose of the object frame at the start of the episode.
    pub start: Isometry3<f64>,
}

/// A joint of an articulated object, with what is needed to read its position.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct ObjectJoint {
    /// The object's name.
    pub object: String,
    /// The joint's name within the object.
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// rapier's handle.
    pub handle: ImpulseJointHandle,
    /// The parent body.
    pub parent: RigidBodyHandle,
    /// The child body.
    pub child: RigidBodyHandle,
    /// A point of the axis in the parent body frame.
    pub anchor_parent: Point3<f64>,
    /// The same point in the child body frame (with the joint at 0).
    pub anchor_child: Point3<f64>,
    /// The axis in the parent body frame.
    pub axis_parent: Unit<Vector3<f64>>,
    /// `[lower, upper]`.
    pub limits: [f64; 2],
}
