//! The one boundary between the framework's nalgebra 0.35 and k's nalgebra 0.30 (`k::nalgebra`).
//!
//! The two versions are distinct crates with identical memory layouts but no shared types, so every
//! value crosses by copying its components. Nothing else in the framework may name `k::nalgebra`.

use k::nalgebra as kna;
use nalgebra as na;

/// A vector into k's nalgebra.
pub fn vector_to_k(v: &na::Vector3<f64>) -> kna::Vector3<f64> {
    kna::Vector3::new(v.x, v.y, v.z)
}

/// A vector from k's nalgebra.
pub fn vector_from_k(v: &kna::Vector3<f64>) -> na::Vector3<f64> {
    na::Vector3::new(v.x, v.y, v.z)
}

/// A unit quaternion into k's nalgebra (components copied as they are; no renormalisation, so a
/// round trip is exact).
pub fn rotation_to_k(q: &na::UnitQuaternion<f64>) -> kna::UnitQuaternion<f64> {
    let c = q.coords;
    kna::UnitQuaternion::new_unchecked(kna::Quaternion::new(c.w, c.x, c.y, c.z))
}

/// A unit quaternion from k's nalgebra.
pub fn rotation_from_k(q: &kna::UnitQuaternion<f64>) -> na::UnitQuaternion<f64> {
    let c = q.coords;
    na::UnitQuaternion::new_unchecked(na::Quaternion::new(c.w, c.x, c.y, c.z))
}

/// A pose into k's nalgebra.
pub fn isometry_to_k(p: &na::Isometry3<f64>) -> kna::Isometry3<f64> {
    kna::Isometry3::from_parts(
        kna::Translation3::from(vector_to_k(&p.translation.vector)),
        rotation_to_k(&p.rotation),
    )
}

/// A pose from k's nalgebra.
pub fn isometry_from_k(p: &kna::Isometry3<f64>) -> na::Isometry3<f64> {
    na::Isometry3::from_parts(
        na::Translation3::from(vector_from_k(&p.translation.vector)),
        rotation_from_k(&p.rotation),
    )
}

/// A dynamically sized matrix (e.g. k's Jacobian) from k's nalgebra.
pub fn matrix_from_k(m: &kna::DMatrix<f64>) -> na::DMatrix<f64> {
    // Both versions store column-major, so the slice copies element for element.
    na::DMatrix::from_column_slice(m.nrows(), m.ncols(), m.as_slice())
}

/// A dynamically sized matrix into k's nalgebra.
pub fn matrix_to_k(m: &na::DMatrix<f64>) -> kna::DMatrix<f64> {
    kna::DMatrix::from_column_slice(m.nrows(), m.ncols(), m.as_slice())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isometry_round_trip_is_exact() {
        let p = na::Isometry3::new(
            na::Vector3::new(0.1, -0.2, 0.3),
            na::Vector3::new(0.4, 0.5, -0.6),
        );
        let k = isometry_to_k(&p);
        assert_eq!(
            k.translation.vector.as_slice(),
            p.translation.vector.as_slice()
        );
        assert_eq!(isometry_from_k(&k), p);
        // The transformed point agrees, so the quaternion component order is right.
        let x = na::Point3::new(1.0, 2.0, 3.0);
        let kx = k * kna::Point3::new(1.0, 2.0, 3.0);
        let nx = p * x;
        assert!((kx.x - nx.x).abs() < 1e-15 && (kx.y - nx.y).abs() < 1e-15);
        assert!((kx.z - nx.z).abs() < 1e-15);
    }

    #[test]
    fn matrix_round_trip_is_exact() {
        let m = na::DMatrix::from_fn(6, 7, |r, c| (r * 7 + c) as f64 * 0.5 - 3.0);
        let k = matrix_to_k(&m);
        assert_eq!(k[(2, 5)], m[(2, 5)]);
        assert_eq!(matrix_from_k(&k), m);
    }

    #[test]
    fn vector_round_trip_is_exact() {
        let v = na::Vector3::new(1.5, -2.25, 1e-9);
        assert_eq!(vector_from_k(&vector_to_k(&v)), v);
    }
}
