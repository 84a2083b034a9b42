//! [`SegmentPoses`]: where each labelled segment's rigid body is at the moment a frame was
//! captured. A simulator knows this exactly; it is what ground-truth keypoint tracks are made of
//! (a point fixed on a segment moves with the segment's body).

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use super::ShapeError;

/// Values per pose in [`SegmentPoses::to_rows`]: `[x, y, z, qx, qy, qz, qw]`.
pub const POSE_VALUES: usize = 7;

/// The pose in the robot base frame of the rigid body of every segment id `1..=len` (indexed as
/// [`super::SegmentLabels`]), `None` for a segment that has no body (the background plane).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SegmentPoses {
    poses: Vec<Option<Isometry3<f64>>>,
}

impl SegmentPoses {
    /// The poses of ids `1..=poses.len()`, in order.
    pub fn new(poses: Vec<Option<Isometry3<f64>>>) -> Self {
        Self { poses }
    }

    /// The pose of segment `id`; `None` for the background, unknown ids and bodiless segments.
    pub fn get(&self, id: u16) -> Option<&Isometry3<f64>> {
        self.poses.get(usize::from(id).checked_sub(1)?)?.as_ref()
    }

    /// Number of segment ids covered.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether no segment is covered.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Row-major `len × 7` values `[x, y, z, qx, qy, qz, qw]`, NaN rows for bodiless segments
    /// (the layout a dataset stores).
    pub fn to_rows(&self) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.poses.len() * POSE_VALUES);
        for pose in &self.poses {
            match pose {
                Some(p) => {
                    let t = p.translation.vector;
                    let q = p.rotation.coords; // [i, j, k, w]
                    out.extend([t.x, t.y, t.z, q[0], q[1], q[2], q[3]].map(|v| v as f32));
                }
                None => out.extend([f32::NAN; POSE_VALUES]),
            }
        }
        out
    }

    /// The inverse of [`SegmentPoses::to_rows`]: a row with a non-finite value or a zero
    /// quaternion is a bodiless segment. Fails when `rows` is not a whole number of poses.
    pub fn from_rows(rows: &[f32]) -> Result<Self, ShapeError> {
        if !rows.len().is_multiple_of(POSE_VALUES) {
            return Err(ShapeError::new(
                "segment poses",
                format!("a multiple of {POSE_VALUES} values"),
                format!("{} values", rows.len()),
            ));
        }
        let poses = rows
            .chunks_exact(POSE_VALUES)
            .map(|r| {
                let v: [f64; POSE_VALUES] = std::array::from_fn(|i| f64::from(r[i]));
                let q = Quaternion::new(v[6], v[3], v[4], v[5]);
                (v.iter().all(|x| x.is_finite()) && q.norm() > 1e-6).then(|| {
                    Isometry3::from_parts(
                        Translation3::new(v[0], v[1], v[2]),
                        UnitQuaternion::from_quaternion(q),
                    )
                })
            })
            .collect();
        Ok(Self { poses })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn rows_round_trip_and_keep_bodiless_segments() {
        let pose = Isometry3::new(Vector3::new(0.5, -0.1, 0.02), Vector3::new(0.0, 0.0, 0.7));
        let poses = SegmentPoses::new(vec![None, Some(pose)]);
        let rows = poses.to_rows();
        assert_eq!(rows.len(), 14);
        assert!(rows[..7].iter().all(|v| v.is_nan()));
        let back = SegmentPoses::from_rows(&rows).unwrap();
        assert!(back.get(1).is_none() && back.get(0).is_none() && back.get(3).is_none());
        let p = back.get(2).unwrap();
        assert!((p.translation.vector - pose.translation.vector).norm() < 1e-6);
        assert!(p.rotation.angle_to(&pose.rotation) < 1e-5);
        assert!(SegmentPoses::from_rows(&[0.0; 8]).is_err());
    }
}
