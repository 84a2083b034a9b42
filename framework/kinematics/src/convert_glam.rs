//! The one boundary between the framework's nalgebra (f64) and the glam types (f32) that parry3d
//! 0.31 speaks (`parry3d::math::{Pose, Vector}` are glam's `Vec3` and glamx's `Pose3`).
//!
//! parry3d is built for f32 here, so poses lose precision on the way in (about 1e-7 relative,
//! i.e. well under a micrometre at arm scale); the round trip is exact to f32 precision, which the
//! tests pin down.

use nalgebra as na;
use parry3d::math::{Pose, Vector};

/// A vector into glam, rounded to f32.
pub fn vector_to_glam(v: &na::Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A vector from glam.
pub fn vector_from_glam(v: Vector) -> na::Vector3<f64> {
    na::Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// A unit quaternion into glam, rounded to f32.
pub fn rotation_to_glam(q: &na::UnitQuaternion<f64>) -> glam::Quat {
    let c = q.coords; // [i, j, k, w]
    // Renormalise after rounding: parry assumes unit rotations.
    glam::Quat::from_xyzw(c.x as f32, c.y as f32, c.z as f32, c.w as f32).normalize()
}

/// A unit quaternion from glam.
pub fn rotation_from_glam(q: glam::Quat) -> na::UnitQuaternion<f64> {
    na::UnitQuaternion::from_quaternion(na::Quaternion::new(
        f64::from(q.w),
        f64::from(q.x),
        f64::from(q.y),
        f64::from(q.z),
    ))
}

/// A pose into parry3d's glam pose.
pub fn isometry_to_pose(p: &na::Isometry3<f64>) -> Pose {
    Pose::from_parts(
        vector_to_glam(&p.translation.vector),
        rotation_to_glam(&p.rotation),
    )
}

/// A pose from parry3d's glam pose.
pub fn isometry_from_pose(p: &Pose) -> na::Isometry3<f64> {
    na::Isometry3::from_parts(
        na::Translation3::from(vector_from_glam(p.translation)),
        rotation_from_glam(p.rotation),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trip_within_f32_precision() {
        let p = na::Isometry3::new(
            na::Vector3::new(0.31, -0.72, 1.05),
            na::Vector3::new(-0.3, 1.2, 0.45),
        );
        let back = isometry_from_pose(&isometry_to_pose(&p));
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&p.rotation) < 1e-6);
    }

    #[test]
    fn pose_transforms_points_the_same_way() {
        let p = na::Isometry3::new(
            na::Vector3::new(0.1, 0.2, 0.3),
            na::Vector3::new(0.7, -0.1, 0.2),
        );
        let g = isometry_to_pose(&p);
        let x = na::Point3::new(0.5, -0.4, 0.9);
        let nx = p * x;
        let gx = g.transform_point(Vector::new(0.5, -0.4, 0.9));
        assert!((vector_from_glam(gx) - nx.coords).norm() < 1e-6);
    }

    #[test]
    fn vector_round_trip_within_f32_precision() {
        let v = na::Vector3::new(0.123456789, -9.87654321, 3.0);
        assert!((vector_from_glam(vector_to_glam(&v)) - v).norm() < 1e-6);
    }
}
