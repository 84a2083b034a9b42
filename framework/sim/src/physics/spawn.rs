//! Turning blueprints into rapier bodies, colliders and joints, and into scene entities.

use std::sync::Arc;

use bevy_ecs::prelude::*;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use rapier3d::prelude::*;
use skil_kinematics::convert_glam::{isometry_to_pose, vector_to_glam};

use super::friction::{FrictionJoint, FrictionJoints};
use super::{ObjectJoint, Physics, SceneObject, SimBody};
use crate::colour::Rgb;
use crate::error::SimResult;
use crate::objects::{BodyKind, JointBlueprint, JointKind, ObjectBlueprint};
use crate::segment::{SegmentKind, SegmentTable};

/// Collision groups: the robot's links never collide with each other (adjacent links overlap at
/// their joints, and the guard keeps the others apart), everything else collides with
/// everything.
pub mod groups {
    use rapier3d::prelude::{Group, InteractionGroups, InteractionTestMode};

    /// Membership of the table and objects.
    pub const WORLD: Group = Group::GROUP_1;
    /// Membership of robot links and fingers.
    pub const ROBOT: Group = Group::GROUP_2;

    /// Groups of a table or object collider.
    pub fn world() -> InteractionGroups {
        InteractionGroups::new(WORLD, Group::ALL, InteractionTestMode::And)
    }

    /// Groups of a robot collider.
    pub fn robot() -> InteractionGroups {
        InteractionGroups::new(ROBOT, WORLD, InteractionTestMode::And)
    }
}

/// Spawns the table: a fixed slab of `size` (x, y, thickness) whose top surface is centred at
/// `top`, as object `table` with one part `top`.
pub fn spawn_table(
    world: &mut World,
    size: [f64; 3],
    top: [f64; 3],
    colour: Rgb,
    segments: &mut SegmentTable,
) -> SimResult<Entity> {
    let id = segments.add("table", "top", colour, SegmentKind::Table)?;
    let mut physics = world.resource_mut::<Physics>();
    let p = &mut physics.0;
    let pose = Isometry3::translation(top[0], top[1], top[2] - 0.5 * size[2]);
    let handle = p
        .bodies
        .insert(RigidBodyBuilder::fixed().pose(isometry_to_pose(&pose)));
    let collider = ColliderBuilder::cuboid(
        0.5 * size[0] as f32,
        0.5 * size[1] as f32,
        0.5 * size[2] as f32,
    )
    .friction(0.8)
    .user_data(u128::from(id))
    .collision_groups(groups::world());
    p.colliders
        .insert_with_parent(collider, handle, &mut p.bodies);
    Ok(world
        .spawn(SimBody {
            handle,
            object: "table".into(),
            body: "top".into(),
        })
        .id())
}

/// The pose of a blueprint body in the object frame with its joint at `q` (a body is moved by
/// the joint whose child it is).
fn body_pose_at(bp: &ObjectBlueprint, body: usize, q: &[f64]) -> Isometry3<f64> {
    let rest = bp.bodies[body].pose;
    match bp.joints.iter().position(|j| j.child == body) {
        None => rest,
        Some(ji) => joint_motion(&bp.joints[ji], q[ji]) * rest,
    }
}

/// The rigid motion (object frame) of a joint at position `q`.
fn joint_motion(j: &JointBlueprint, q: f64) -> Isometry3<f64> {
    match j.kind {
        JointKind::Prismatic => Isometry3::from_parts(
            Translation3::from(j.axis.into_inner() * q),
            UnitQuaternion::identity(),
        ),
        JointKind::Revolute => {
            let r = UnitQuaternion::from_axis_angle(&j.axis, q);
            let a = j.anchor.coords;
            Isometry3::from_parts(Translation3::from(a - r * a), r)
        }
    }
}

/// Spawns object `name` built from `bp` with its frame at `pose` (base frame): one rapier body
/// per blueprint body, its colliders tagged with their part's segment id, its joints at their
/// initial positions, and the scene entities. Returns the object's entity.
pub fn spawn_object(
    world: &mut World,
    name: &str,
    kind: SegmentKind,
    bp: Arc<ObjectBlueprint>,
    pose: Isometry3<f64>,
    segments: &mut SegmentTable,
) -> SimResult<Entity> {
    let ids: Vec<u16> = bp
        .parts
        .iter()
        .map(|p| segments.add(name, &p.name, p.colour, kind))
        .collect::<SimResult<_>>()?;
    let q0: Vec<f64> = bp.joints.iter().map(|j| j.initial).collect();
    let mut handles = Vec::with_capacity(bp.bodies.len());
    let mut joint_parts = Vec::with_capacity(bp.joints.len());
    {
        let mut physics = world.resource_mut::<Physics>();
        let p = &mut physics.0;
        for (i, b) in bp.bodies.iter().enumerate() {
            let world_pose = pose * body_pose_at(&bp, i, &q0);
            let builder = match b.kind {
                BodyKind::Dynamic => RigidBodyBuilder::dynamic(),
                BodyKind::Fixed => RigidBodyBuilder::fixed(),
            };
            let handle = p.bodies.insert(builder.pose(isometry_to_pose(&world_pose)));
            for c in &b.colliders {
                let Some((shape, offset)) = c.shape.to_parry() else {
                    // `ObjectBlueprint::validate` refuses degenerate shapes before this point.
                    unreachable!("validated blueprints have no degenerate shapes");
                };
                let collider = ColliderBuilder::new(shape)
                    .position(isometry_to_pose(&(c.pose * offset)))
                    .density(b.density as f32)
                    .friction(b.friction as f32)
                    .sensor(b.sensor)
                    .user_data(u128::from(ids[c.part]))
                    .collision_groups(groups::world());
                p.colliders
                    .insert_with_parent(collider, handle, &mut p.bodies);
            }
            handles.push(handle);
        }
        for j in &bp.joints {
            let parent_rest = bp.bodies[j.parent].pose;
            let child_rest = bp.bodies[j.child].pose;
            let anchor_parent: Point3<f64> = parent_rest.inverse() * j.anchor;
            let anchor_child: Point3<f64> = child_rest.inverse() * j.anchor;
            let axis = vector_to_glam(&j.axis.into_inner());
            let a1 = vector_to_glam(&anchor_parent.coords);
            let a2 = vector_to_glam(&anchor_child.coords);
            let lim = [j.limits[0] as f32, j.limits[1] as f32];
            let joint: GenericJoint = match j.kind {
                JointKind::Prismatic => {
                    let mut b = PrismaticJointBuilder::new(axis)
                        .local_anchor1(a1)
                        .local_anchor2(a2)
                        .limits(lim)
                        .contacts_enabled(false);
                    b = motor(b, j);
                    b.build().into()
                }
                JointKind::Revolute => {
                    let mut b = RevoluteJointBuilder::new(axis)
                        .local_anchor1(a1)
                        .local_anchor2(a2)
                        .limits(lim)
                        .contacts_enabled(false);
                    b = motor(b, j);
                    b.build().into()
                }
            };
            let h = p
                .impulse_joints
                .insert(handles[j.parent], handles[j.child], joint, true);
            joint_parts.push(ObjectJoint {
                object: name.to_string(),
                name: j.name.clone(),
                kind: j.kind,
                handle: h,
                parent: handles[j.parent],
                child: handles[j.child],
                anchor_parent,
                anchor_child,
                axis_parent: j.axis,
                limits: j.limits,
            });
        }
    }
    for (i, b) in bp.bodies.iter().enumerate() {
        world.spawn(SimBody {
            handle: handles[i],
            object: name.to_string(),
            body: b.name.clone(),
        });
    }
    for (j, bpj) in joint_parts.into_iter().zip(&bp.joints) {
        if bpj.spring.is_none() && bpj.friction > 0.0 {
            world
                .get_resource_or_insert_with(FrictionJoints::default)
                .0
                .push(FrictionJoint {
                    joint: j.clone(),
                    friction: bpj.friction,
                    target: bpj.initial,
                });
        }
        world.spawn(j);
    }
    Ok(world
        .spawn(SceneObject {
            name: name.to_string(),
            kind,
            blueprint: bp,
            bodies: handles,
            start: pose,
        })
        .id())
}

/// The spring motor both joint builders share (friction joints get their motor from
/// [`super::friction`] instead).
trait MotorBuilder: Sized {
    fn spring(self, rest: f32, stiffness: f32, damping: f32) -> Self;
}

impl MotorBuilder for PrismaticJointBuilder {
    fn spring(self, rest: f32, stiffness: f32, damping: f32) -> Self {
        self.motor_model(MotorModel::ForceBased)
            .motor_position(rest, stiffness, damping)
    }
}

impl MotorBuilder for RevoluteJointBuilder {
    fn spring(self, rest: f32, stiffness: f32, damping: f32) -> Self {
        self.motor_model(MotorModel::ForceBased)
            .motor_position(rest, stiffness, damping)
    }
}

fn motor<B: MotorBuilder>(b: B, j: &JointBlueprint) -> B {
    match j.spring {
        Some(s) => b.spring(s.rest as f32, s.stiffness as f32, s.damping as f32),
        None => b,
    }
}
