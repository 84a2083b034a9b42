//! Primitive collision geometry of links (and of the guard's obstacles), with conversion to
//! parry3d shapes.
//!
//! URDF cylinders and capsules run along their local z axis; parry3d's run along y, so the parry
//! shape carries a fixed rotation that [`Primitive::parry_offset`] returns.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, SharedShape};

use super::convert_glam::vector_to_glam;

/// A primitive solid in its own frame (URDF conventions: centred at the origin, cylinders and
/// capsules along z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Primitive {
    /// A box with these full edge lengths along x, y, z (metres).
    Box {
        /// Edge lengths, metres.
        size: [f64; 3],
    },
    /// A sphere.
    Sphere {
        /// Radius, metres.
        radius: f64,
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Full length along z, metres.
        length: f64,
    },
    /// A capsule along z: a cylinder of `length` with hemispherical caps (URDF/urdf-rs
    /// convention: `length` excludes the caps).
    Capsule {
        /// Radius, metres.
        radius: f64,
        /// Length of the cylindrical part, metres.
        length: f64,
    },
}

impl Primitive {
    /// Checks that every dimension is finite and positive; the error names the dimension.
    pub fn validate(&self) -> Result<(), String> {
        let dims: Vec<(&str, f64)> = match *self {
            Primitive::Box { size } => vec![
                ("size x", size[0]),
                ("size y", size[1]),
                ("size z", size[2]),
            ],
            Primitive::Sphere { radius } => vec![("radius", radius)],
            Primitive::Cylinder { radius, length } | Primitive::Capsule { radius, length } => {
                vec![("radius", radius), ("length", length)]
            }
        };
        for (name, value) in dims {
            if !(value.is_finite() && value > 0.0) {
                return Err(format!("{name} must be a positive number, got {value}"));
            }
        }
        Ok(())
    }

    /// Radius of the smallest origin-centred sphere that contains the solid.
    pub fn bounding_radius(&self) -> f64 {
        match *self {
            Primitive::Box { size } => 0.5 * Vector3::from(size).norm(),
            Primitive::Sphere { radius } => radius,
            Primitive::Cylinder { radius, length } => radius.hypot(0.5 * length),
            Primitive::Capsule { radius, length } => radius + 0.5 * length,
        }
    }

    /// The parry3d shape (f32).
    pub fn to_parry(&self) -> SharedShape {
        match *self {
            Primitive::Box { size } => {
                SharedShape::new(Cuboid::new(vector_to_glam(&(Vector3::from(size) * 0.5))))
            }
            Primitive::Sphere { radius } => SharedShape::new(Ball::new(radius as f32)),
            Primitive::Cylinder { radius, length } => {
                SharedShape::new(Cylinder::new(0.5 * length as f32, radius as f32))
            }
            Primitive::Capsule { radius, length } => {
                SharedShape::new(Capsule::new_y(0.5 * length as f32, radius as f32))
            }
        }
    }

    /// The rotation from the URDF frame of the solid to the frame of its parry3d shape: a quarter
    /// turn about x for cylinders and capsules (parry's axis is y), identity otherwise.
    pub fn parry_offset(&self) -> Isometry3<f64> {
        match self {
            Primitive::Cylinder { .. } | Primitive::Capsule { .. } => Isometry3::from_parts(
                nalgebra::Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2),
            ),
            Primitive::Box { .. } | Primitive::Sphere { .. } => Isometry3::identity(),
        }
    }

    /// Whether the point `p` (in the solid's own frame) is inside or on the solid; used by tests
    /// as an independent check of parry's answers.
    pub fn contains_local_point(&self, p: &Vector3<f64>) -> bool {
        match *self {
            Primitive::Box { size } => (0..3).all(|i| p[i].abs() <= 0.5 * size[i]),
            Primitive::Sphere { radius } => p.norm() <= radius,
            Primitive::Cylinder { radius, length } => {
                p.z.abs() <= 0.5 * length && p.x.hypot(p.y) <= radius
            }
            Primitive::Capsule { radius, length } => {
                let z = p.z.clamp(-0.5 * length, 0.5 * length);
                (p - Vector3::new(0.0, 0.0, z)).norm() <= radius
            }
        }
    }
}

/// One collision solid of a link, placed in the link frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionShape {
    /// The solid.
    pub primitive: Primitive,
    /// Pose of the solid's frame in the link frame (the URDF `<origin>`).
    pub origin: Isometry3<f64>,
}

impl CollisionShape {
    /// Distance from the link origin to the farthest point of the solid (an upper bound).
    pub fn reach(&self) -> f64 {
        self.origin.translation.vector.norm() + self.primitive.bounding_radius()
    }
}

/// A pose from a URDF `xyz` and `rpy` (fixed-axis roll about x, then pitch about y, then yaw about
/// z, as URDF specifies).
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        nalgebra::Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_follows_urdf_convention() {
        // URDF: R = Rz(yaw) * Ry(pitch) * Rx(roll).
        let p = pose_from_xyz_rpy([0.0; 3], [0.3, -0.2, 1.1]);
        let expected = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.1)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -0.2)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3);
        assert!(p.rotation.angle_to(&expected) < 1e-12);
    }

    #[test]
    fn parry_cylinder_runs_along_urdf_z() {
        let prim = Primitive::Cylinder {
            radius: 0.05,
            length: 0.4,
        };
        let shape = prim.to_parry();
        let pose = super::super::convert_glam::isometry_to_pose(&prim.parry_offset());
        let aabb = shape.compute_aabb(&pose);
        assert!((aabb.maxs.z - 0.2).abs() < 1e-6, "{aabb:?}");
        assert!((aabb.maxs.y - 0.05).abs() < 1e-6, "{aabb:?}");
    }

    #[test]
    fn invalid_dimensions_are_named() {
        let err = Primitive::Cylinder {
            radius: -1.0,
            length: 0.2,
        }
        .validate()
        .unwrap_err();
        assert_eq!(err, "radius must be a positive number, got -1");
    }
}
