//! Reading the position of an object's joint from the poses of its two bodies.

use nalgebra::Isometry3;
use skil_kinematics::convert_glam::isometry_from_pose;

use super::{ObjectJoint, Physics};
use crate::objects::JointKind;

/// A joint's position and range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState {
    /// Position, radians or metres.
    pub position: f64,
    /// `[lower, upper]`.
    pub limits: [f64; 2],
    /// How it moves.
    pub kind: JointKind,
}

impl JointState {
    /// Progress through the range: 0 at the lower limit, 1 at the upper (clamped).
    pub fn progress(&self) -> f64 {
        let span = self.limits[1] - self.limits[0];
        if span <= 0.0 {
            return 0.0;
        }
        ((self.position - self.limits[0]) / span).clamp(0.0, 1.0)
    }
}

impl ObjectJoint {
    /// The joint's current state; `None` if one of its bodies is gone.
    pub fn state(&self, physics: &Physics) -> Option<JointState> {
        let p = isometry_from_pose(physics.0.bodies.get(self.parent)?.position());
        let c = isometry_from_pose(physics.0.bodies.get(self.child)?.position());
        Some(JointState {
            position: self.position_from(&p, &c),
            limits: self.limits,
            kind: self.kind,
        })
    }

    /// The position given the parent's and child's poses. Blueprint bodies share the object
    /// frame's orientation at joint position 0 (checked when a blueprint is validated), so the
    /// child's rotation relative to the parent is the joint's rotation.
    pub fn position_from(&self, parent: &Isometry3<f64>, child: &Isometry3<f64>) -> f64 {
        let axis = parent.rotation * self.axis_parent;
        match self.kind {
            JointKind::Prismatic => {
                let d = child * self.anchor_child - parent * self.anchor_parent;
                d.dot(&axis)
            }
            JointKind::Revolute => {
                let rel = parent.rotation.inverse() * child.rotation;
                // The rotation is about the axis (the joint allows nothing else), so the
                // component of its scaled axis along the joint axis is the angle.
                rel.scaled_axis().dot(&self.axis_parent)
            }
        }
    }
}
