//! Joint friction with stiction: a hinge that stays where it is left (a laptop lid held open
//! against gravity) until pushed harder than its friction.
//!
//! A velocity-zero motor, the usual way to model joint friction, creeps under a steady load in
//! rapier 0.36 (by about half the load's acceleration × dt per step, whatever the motor gain;
//! measured 0.08 rad/s for a DexArt-sized lid at 2 ms steps). So friction joints get a stiff
//! position motor, limited to the friction torque, that holds a target; the target follows the
//! joint only once the joint has slipped [`SLIP`] away from it, i.e. once something pushed it
//! harder than the friction.

use bevy_ecs::prelude::*;
use rapier3d::prelude::{ImpulseJointHandle, JointAxis, MotorModel};

use super::{ObjectJoint, Physics};
use crate::objects::JointKind;

/// How far a joint must slip from its hold target before the target follows it, rad or m.
pub const SLIP: f64 = 0.01;
/// The holding motor's stiffness is set so that the full friction load deflects it by this
/// fraction of [`SLIP`]: a load the friction can hold never makes the target move.
const DEFLECTION: f32 = 0.2;
/// Time constant of the holding motor's damping (damping = stiffness × this), seconds.
const DAMPING_TIME: f32 = 0.01;

/// One joint with friction.
#[derive(Debug, Clone)]
pub struct FrictionJoint {
    /// The joint, for reading its position.
    pub joint: ObjectJoint,
    /// Largest friction force or torque.
    pub friction: f64,
    /// The position the motor holds.
    pub target: f64,
}

/// Every friction joint of the scene.
#[derive(Resource, Debug, Clone, Default)]
pub struct FrictionJoints(pub Vec<FrictionJoint>);

impl FrictionJoints {
    /// Re-targets slipped joints and writes the holding motors (before each physics step).
    pub fn apply(&mut self, physics: &mut Physics) {
        for f in &mut self.0 {
            let Some(state) = f.joint.state(physics) else {
                continue;
            };
            if (state.position - f.target).abs() > SLIP {
                f.target = state.position;
            }
            set_hold(
                physics,
                f.joint.handle,
                f.joint.kind,
                f.target as f32,
                f.friction as f32,
            );
        }
    }
}

/// Sets the holding motor of joint `handle`.
pub fn set_hold(
    physics: &mut Physics,
    handle: ImpulseJointHandle,
    kind: JointKind,
    target: f32,
    max: f32,
) {
    let Some(j) = physics.0.impulse_joints.get_mut(handle, false) else {
        return;
    };
    let axis = match kind {
        JointKind::Revolute => JointAxis::AngX,
        JointKind::Prismatic => JointAxis::LinX,
    };
    // Force-based: the friction is a torque (force), whatever the link's inertia.
    let stiffness = max / (DEFLECTION * SLIP as f32);
    j.data
        .set_motor_model(axis, MotorModel::ForceBased)
        .set_motor_position(axis, target, stiffness, stiffness * DAMPING_TIME)
        .set_motor_max_force(axis, max);
}
