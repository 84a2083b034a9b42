//! Primitive collider shapes of object parts, in the part's own frame (z up, like the URDF
//! primitives of `skil_kinematics`), and their parry3d shapes.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use parry3d::math::Vector;
use parry3d::shape::SharedShape;

/// A primitive solid centred at its frame's origin.
#[derive(Debug, Clone, PartialEq)]
pub enum PartShape {
    /// A box with these half edge lengths, metres.
    Cuboid {
        /// Half extents along x, y, z.
        half_extents: [f64; 3],
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Half the length along z, metres.
        half_height: f64,
    },
    /// A sphere.
    Ball {
        /// Radius, metres.
        radius: f64,
    },
    /// A capsule whose core segment runs along z from `-half_height` to `+half_height`.
    Capsule {
        /// Radius, metres.
        radius: f64,
        /// Half the length of the core segment, metres.
        half_height: f64,
    },
    /// The convex hull of these points (curved parts such as a mouse shell).
    ConvexHull {
        /// Points in the part frame, metres.
        points: Vec<[f64; 3]>,
    },
}

impl PartShape {
    /// A box of full edge lengths `size`.
    pub fn cuboid(size: [f64; 3]) -> Self {
        Self::Cuboid {
            half_extents: size.map(|x| 0.5 * x),
        }
    }

    /// The parry3d shape and the pose of the parry shape in the part frame (parry's cylinders
    /// run along y, so ours carry a quarter turn about x). `None` for degenerate dimensions or a
    /// hull of coplanar points.
    pub fn to_parry(&self) -> Option<(SharedShape, Isometry3<f64>)> {
        let positive = |xs: &[f64]| xs.iter().all(|x| x.is_finite() && *x > 0.0);
        match self {
            Self::Cuboid { half_extents: h } => positive(h).then(|| {
                let v = Vector::new(h[0] as f32, h[1] as f32, h[2] as f32);
                (SharedShape::cuboid(v.x, v.y, v.z), Isometry3::identity())
            }),
            Self::Cylinder {
                radius,
                half_height,
            } => positive(&[*radius, *half_height]).then(|| {
                let rot = UnitQuaternion::from_axis_angle(
                    &Vector3::x_axis(),
                    std::f64::consts::FRAC_PI_2,
                );
                (
                    SharedShape::cylinder(*half_height as f32, *radius as f32),
                    Isometry3::from_parts(nalgebra::Translation3::identity(), rot),
                )
            }),
            Self::Ball { radius } => positive(&[*radius])
                .then(|| (SharedShape::ball(*radius as f32), Isometry3::identity())),
            Self::Capsule {
                radius,
                half_height,
            } => positive(&[*radius, *half_height]).then(|| {
                (
                    SharedShape::capsule_z(*half_height as f32, *radius as f32),
                    Isometry3::identity(),
                )
            }),
            Self::ConvexHull { points } => {
                if points.iter().flatten().any(|x| !x.is_finite()) {
                    return None;
                }
                let pts: Vec<Vector> = points
                    .iter()
                    .map(|p| Vector::new(p[0] as f32, p[1] as f32, p[2] as f32))
                    .collect();
                // parry builds a hull of coplanar points too; a solid needs a volume.
                SharedShape::convex_hull(&pts)
                    .filter(|s| s.mass_properties(1.0).mass() > 1e-12)
                    .map(|s| (s, Isometry3::identity()))
            }
        }
    }

    /// Volume in cubic metres (the hull's from parry), used for masses.
    pub fn volume(&self) -> f64 {
        use std::f64::consts::PI;
        match self {
            Self::Cuboid { half_extents: h } => 8.0 * h[0] * h[1] * h[2],
            Self::Cylinder {
                radius,
                half_height,
            } => PI * radius * radius * 2.0 * half_height,
            Self::Ball { radius } => 4.0 / 3.0 * PI * radius.powi(3),
            Self::Capsule {
                radius,
                half_height,
            } => PI * radius * radius * (2.0 * half_height + 4.0 / 3.0 * radius),
            Self::ConvexHull { .. } => self
                .to_parry()
                .map_or(0.0, |(s, _)| f64::from(s.mass_properties(1.0).mass())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skil_kinematics::convert_glam::isometry_to_pose;

    #[test]
    fn cylinder_runs_along_z() {
        let s = PartShape::Cylinder {
            radius: 0.05,
            half_height: 0.2,
        };
        let (shape, offset) = s.to_parry().unwrap();
        let aabb = shape.compute_aabb(&isometry_to_pose(&offset));
        assert!((aabb.maxs.z - 0.2).abs() < 1e-6 && (aabb.maxs.y - 0.05).abs() < 1e-6);
    }

    #[test]
    fn degenerate_shapes_are_refused() {
        assert!(PartShape::cuboid([0.1, 0.0, 0.1]).to_parry().is_none());
        let flat = PartShape::ConvexHull {
            points: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [1.0, 1.0, 0.0],
            ],
        };
        assert!(flat.to_parry().is_none());
    }

    #[test]
    fn hull_volume_matches_its_box() {
        let mut points = Vec::new();
        for x in [-0.1, 0.1] {
            for y in [-0.05, 0.05] {
                for z in [0.0, 0.02] {
                    points.push([x, y, z]);
                }
            }
        }
        let v = PartShape::ConvexHull { points }.volume();
        assert!((v - 0.2 * 0.1 * 0.02).abs() < 1e-6, "{v}");
    }
}
