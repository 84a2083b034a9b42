//! Point clouds for 3D Diffusion Policy, shared by training and inference: every depth pixel
//! lifted into the robot base frame with the frame's camera model, the points inside the crop
//! box kept, and `K` of them chosen by farthest-point sampling.
//!
//! Farthest-point sampling is written here: it is a dozen lines, and the crates that offer it
//! (`kiddo`-based or point-cloud libraries) bring a k-d tree or a geometry stack this needs none
//! of. It starts from the first kept point (deterministic, so training and inference agree) and
//! repeats points cyclically when the crop holds fewer than `K` (max pooling ignores repeats).

use skil_core::types::{CameraFrame, Pixel};

use crate::DpError;

/// The frame's points inside `[min, max]` (base frame), in pixel order.
pub fn cropped_points(frame: &CameraFrame, min: [f64; 3], max: [f64; 3]) -> Vec<[f32; 3]> {
    let (w, h) = (frame.depth.width(), frame.depth.height());
    let mut out = Vec::new();
    for v in 0..h {
        for u in 0..w {
            let Some(p) = frame.point_in_base(Pixel { u, v }) else {
                continue;
            };
            let c = [p.x, p.y, p.z];
            if (0..3).all(|i| c[i] >= min[i] && c[i] <= max[i]) {
                out.push([p.x as f32, p.y as f32, p.z as f32]);
            }
        }
    }
    out
}

/// `k` points of `points` chosen by farthest-point sampling (see the module's doc).
pub fn farthest_point_sampling(points: &[[f32; 3]], k: usize) -> Vec<[f32; 3]> {
    if points.is_empty() {
        return Vec::new();
    }
    if points.len() <= k {
        return (0..k).map(|i| points[i % points.len()]).collect();
    }
    let dist2 = |a: &[f32; 3], b: &[f32; 3]| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f32>();
    let mut nearest: Vec<f32> = vec![f32::INFINITY; points.len()];
    let mut chosen = Vec::with_capacity(k);
    let mut current = 0;
    for _ in 0..k {
        chosen.push(points[current]);
        let mut best = (0, -1.0f32);
        for (i, p) in points.iter().enumerate() {
            let d = dist2(p, &points[current]).min(nearest[i]);
            nearest[i] = d;
            if d > best.1 {
                best = (i, d);
            }
        }
        current = best.0;
    }
    chosen
}

/// The policy's point cloud of `frame`: `k` cropped points, flat `[k, 3]`; fails naming the
/// box when no depth pixel falls inside it.
pub fn frame_points(
    frame: &CameraFrame,
    k: usize,
    min: [f64; 3],
    max: [f64; 3],
) -> Result<Vec<f32>, DpError> {
    let kept = cropped_points(frame, min, max);
    if kept.is_empty() {
        return Err(DpError::shape(
            "point cloud",
            format!(
                "depth pixels inside the crop box {min:?}–{max:?} (base frame, metres; [policy.params] point_crop_min / point_crop_max)"
            ),
            "none",
        ));
    }
    Ok(farthest_point_sampling(&kept, k)
        .into_iter()
        .flatten()
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_spreads_out_and_repeats_when_short() {
        // A tight cluster near the origin and two far points: the far ones are chosen early.
        let mut pts: Vec<[f32; 3]> = (0..20).map(|i| [i as f32 * 1e-3, 0.0, 0.0]).collect();
        pts.push([5.0, 0.0, 0.0]);
        pts.push([0.0, 5.0, 0.0]);
        let s = farthest_point_sampling(&pts, 3);
        assert_eq!(s, vec![[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0, 5.0, 0.0]]);
        // Every chosen point is distinct while there are more points than k.
        let s = farthest_point_sampling(&pts, 10);
        for (i, a) in s.iter().enumerate() {
            assert!(s[..i].iter().all(|b| b != a), "{a:?} chosen twice");
        }
        let short = farthest_point_sampling(&pts[..2], 5);
        assert_eq!(short.len(), 5);
        assert_eq!(short[2], pts[0]);
        assert!(farthest_point_sampling(&[], 4).is_empty());
    }
}
