//! Semantic keypoint descriptors χ_i = [s_i, p_i] (paper, "Semantic Keypoints Description Module").

use nalgebra::Point3;

use super::ShapeError;

/// The descriptor of one keypoint in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct KeypointDescriptor {
    /// s_i: cosine similarity of the matched pixel's feature to each of the N reference features.
    pub similarity: Vec<f32>,
    /// p_i: 3D position of the matched pixel in the robot base frame, metres.
    pub position: Point3<f64>,
}

/// The descriptors of all N keypoints of one frame as an `N × (N + 3)` row-major matrix, each row
/// `[s_i (N values), x, y, z]` — the token layout the policy's encoder consumes.
#[derive(Debug, Clone, PartialEq)]
pub struct DescriptorFrame {
    count: usize,
    data: Vec<f32>,
}

impl DescriptorFrame {
    /// Wraps a row-major `count × (count + 3)` buffer.
    pub fn from_raw(count: usize, data: Vec<f32>) -> Result<Self, ShapeError> {
        let expected = count * (count + 3);
        if count == 0 || data.len() != expected {
            return Err(ShapeError::new(
                "DescriptorFrame",
                format!("{count}×({count}+3) = {expected} values with N ≥ 1"),
                format!("{} values", data.len()),
            ));
        }
        Ok(Self { count, data })
    }

    /// Packs per-keypoint descriptors; every similarity vector must have one entry per keypoint.
    pub fn from_descriptors(descriptors: &[KeypointDescriptor]) -> Result<Self, ShapeError> {
        let n = descriptors.len();
        let mut data = Vec::with_capacity(n * (n + 3));
        for (i, d) in descriptors.iter().enumerate() {
            if d.similarity.len() != n {
                return Err(ShapeError::new(
                    format!("descriptor {i} similarity vector"),
                    n,
                    d.similarity.len(),
                ));
            }
            data.extend_from_slice(&d.similarity);
            data.extend(d.position.coords.iter().map(|&c| c as f32));
        }
        Self::from_raw(n, data)
    }

    /// Number of keypoints N.
    pub fn count(&self) -> usize {
        self.count
    }
    /// Width of one token, N + 3.
    pub fn token_dim(&self) -> usize {
        self.count + 3
    }
    /// Token `i`: `[s_i, p_i]`.
    pub fn token(&self, i: usize) -> &[f32] {
        let w = self.token_dim();
        &self.data[i * w..(i + 1) * w]
    }
    /// The flat row-major buffer.
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packs_rows_as_similarity_then_position() {
        let d = |s: [f32; 2], p: [f64; 3]| KeypointDescriptor {
            similarity: s.to_vec(),
            position: Point3::from(p),
        };
        let f = DescriptorFrame::from_descriptors(&[
            d([1.0, 0.5], [0.1, 0.2, 0.3]),
            d([0.5, 1.0], [0.4, 0.5, 0.6]),
        ])
        .unwrap();
        assert_eq!(f.token_dim(), 5);
        assert_eq!(f.token(1), &[0.5, 1.0, 0.4, 0.5, 0.6]);
    }

    #[test]
    fn ragged_similarity_is_an_error() {
        let bad = KeypointDescriptor {
            similarity: vec![1.0],
            position: Point3::origin(),
        };
        let err = DescriptorFrame::from_descriptors(&[bad.clone(), bad]).unwrap_err();
        assert!(err.what.contains("descriptor 0"));
    }
}
