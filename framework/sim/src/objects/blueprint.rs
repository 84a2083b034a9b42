//! What a generator produces: bodies of primitive colliders grouped into parts, joints, frames.

use nalgebra::{Isometry3, Point3, Unit, Vector3};

use crate::colour::Rgb;
use crate::error::{SimError, SimResult};
use crate::shape::PartShape;

/// How a body moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyKind {
    /// Moved by forces and contacts.
    Dynamic,
    /// Never moves (a button box's housing, a laptop base, a mat).
    Fixed,
}

/// One primitive collider of a body.
#[derive(Debug, Clone, PartialEq)]
pub struct ColliderBlueprint {
    /// The part it belongs to (an index into [`ObjectBlueprint::parts`]).
    pub part: usize,
    /// The solid.
    pub shape: PartShape,
    /// Pose of the solid in the body frame.
    pub pose: Isometry3<f64>,
}

/// One rigid body of an object.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyBlueprint {
    /// Name within the object, e.g. `lid`.
    pub name: String,
    /// Pose of the body frame in the object frame with every joint at 0.
    pub pose: Isometry3<f64>,
    /// How it moves.
    pub kind: BodyKind,
    /// Its colliders.
    pub colliders: Vec<ColliderBlueprint>,
    /// Density of the colliders, kg/m³.
    pub density: f64,
    /// Friction coefficient of the colliders.
    pub friction: f64,
    /// A sensor body is seen by the camera and by predicates but has no contacts (a zone).
    pub sensor: bool,
}

/// A part: what the segmentation tells apart (cup body vs handle, laptop base vs lid).
#[derive(Debug, Clone, PartialEq)]
pub struct PartBlueprint {
    /// Name within the object, e.g. `handle`.
    pub name: String,
    /// Colour.
    pub colour: Rgb,
}

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, radians.
    Revolute,
    /// Translation along the axis, metres.
    Prismatic,
}

/// A spring pulling a joint towards `rest`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring {
    /// Rest position, radians or metres.
    pub rest: f64,
    /// Stiffness, N/m or N·m/rad.
    pub stiffness: f64,
    /// Damping, N·s/m or N·m·s/rad.
    pub damping: f64,
}

/// A joint between two bodies of an object.
#[derive(Debug, Clone, PartialEq)]
pub struct JointBlueprint {
    /// Name within the object, e.g. `lid`.
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// Index of the parent body.
    pub parent: usize,
    /// Index of the child body.
    pub child: usize,
    /// A point of the axis, in the object frame with every joint at 0.
    pub anchor: Point3<f64>,
    /// Axis direction in the object frame; positive positions move the child along / about it.
    pub axis: Unit<Vector3<f64>>,
    /// `[lower, upper]` limits.
    pub limits: [f64; 2],
    /// Position the joint starts each episode at.
    pub initial: f64,
    /// A spring towards a rest position, if any.
    pub spring: Option<Spring>,
    /// Largest friction force (N) or torque (N·m) that resists motion.
    pub friction: f64,
}

/// A named frame fixed to a body.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameBlueprint {
    /// Name within the object (`handle`, `rim`, `lid_edge`, …).
    pub name: String,
    /// The body it moves with.
    pub body: usize,
    /// Its pose in the object frame with every joint at 0.
    pub pose: Isometry3<f64>,
}

/// One generated object instance.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectBlueprint {
    /// The category it came from.
    pub category: String,
    /// The generator seed.
    pub instance: u64,
    /// Parts, each with a colour.
    pub parts: Vec<PartBlueprint>,
    /// Bodies; body 0 is the root, whose frame is the object frame.
    pub bodies: Vec<BodyBlueprint>,
    /// Joints.
    pub joints: Vec<JointBlueprint>,
    /// Named frames (every part has one of its name).
    pub frames: Vec<FrameBlueprint>,
    /// Half extents of the footprint on the table in the object frame (x, y), metres: what
    /// region predicates test against and what distractor placement keeps clear of.
    pub footprint: [f64; 2],
    /// Height of the top above the object origin, metres.
    pub height: f64,
}

impl ObjectBlueprint {
    /// An empty blueprint of `category`.
    pub fn new(category: &str) -> Self {
        Self {
            category: category.to_string(),
            instance: 0,
            parts: Vec::new(),
            bodies: Vec::new(),
            joints: Vec::new(),
            frames: Vec::new(),
            footprint: [0.0; 2],
            height: 0.0,
        }
    }

    /// Adds a part and returns its index.
    pub fn part(&mut self, name: &str, colour: Rgb) -> usize {
        self.parts.push(PartBlueprint {
            name: name.to_string(),
            colour,
        });
        self.parts.len() - 1
    }

    /// Adds a body and returns its index.
    pub fn body(
        &mut self,
        name: &str,
        kind: BodyKind,
        pose: Isometry3<f64>,
        density: f64,
        friction: f64,
    ) -> usize {
        self.bodies.push(BodyBlueprint {
            name: name.to_string(),
            pose,
            kind,
            colliders: Vec::new(),
            density,
            friction,
            sensor: false,
        });
        self.bodies.len() - 1
    }

    /// Adds a collider of `part` to `body`, at `pose` in the body frame.
    pub fn collider(&mut self, body: usize, part: usize, shape: PartShape, pose: Isometry3<f64>) {
        self.bodies[body]
            .colliders
            .push(ColliderBlueprint { part, shape, pose });
    }

    /// Adds a frame fixed to `body`, at `pose` in the object frame.
    pub fn frame(&mut self, name: &str, body: usize, pose: Isometry3<f64>) {
        self.frames.push(FrameBlueprint {
            name: name.to_string(),
            body,
            pose,
        });
    }

    /// The frame named `name`.
    pub fn find_frame(&self, name: &str) -> Option<&FrameBlueprint> {
        self.frames.iter().find(|f| f.name == name)
    }

    /// The joint named `name`.
    pub fn find_joint(&self, name: &str) -> Option<&JointBlueprint> {
        self.joints.iter().find(|j| j.name == name)
    }

    /// Checks the references and shapes a generator produced (a bug in a generator, or
    /// parameters that make a degenerate solid, shows up here with the category named).
    pub fn validate(&self) -> SimResult<()> {
        let fail = |m: String| Err(SimError::generator(&self.category, m));
        if self.bodies.is_empty() {
            return fail("no bodies".into());
        }
        for b in &self.bodies {
            // Joint readout compares body orientations directly (see `ObjectJoint`).
            if b.pose.rotation.angle() > 1e-9 {
                return fail(format!(
                    "body `{}` is rotated in the object frame; rotate its colliders instead",
                    b.name
                ));
            }
            if b.colliders.is_empty() {
                return fail(format!("body `{}` has no colliders", b.name));
            }
            for c in &b.colliders {
                if c.part >= self.parts.len() {
                    return fail(format!(
                        "body `{}` names part {} of {}",
                        b.name,
                        c.part,
                        self.parts.len()
                    ));
                }
                if c.shape.to_parry().is_none() {
                    return fail(format!(
                        "part `{}` of body `{}` has a degenerate shape {:?} (check the parameter ranges)",
                        self.parts[c.part].name, b.name, c.shape
                    ));
                }
            }
        }
        for j in &self.joints {
            if j.parent >= self.bodies.len() || j.child >= self.bodies.len() || j.parent == j.child
            {
                return fail(format!(
                    "joint `{}` connects bodies {} and {}",
                    j.name, j.parent, j.child
                ));
            }
            if !(j.limits[0] <= j.initial && j.initial <= j.limits[1]) {
                return fail(format!(
                    "joint `{}` starts at {} outside its limits {:?}",
                    j.name, j.initial, j.limits
                ));
            }
        }
        for p in &self.parts {
            if self.find_frame(&p.name).is_none() {
                return fail(format!("part `{}` has no frame", p.name));
            }
        }
        let mut names: Vec<&str> = self.frames.iter().map(|f| f.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return fail(format!("frame `{}` is defined twice", w[0]));
        }
        Ok(())
    }
}
