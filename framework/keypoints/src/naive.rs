//! The paper's formulation, literally: upsample the feature map to `H × W × D`, build the
//! `H × W × N` cosine-similarity map, take each channel's argmax.
//!
//! This is the yardstick the fast [`Matcher`](super::Matcher) is tested against, and a readable
//! statement of what matching means. It materialises the full upsampled tensor (≈ 77 MB and
//! hundreds of milliseconds for 224² × 384), so do not use it per frame.

use super::{KeypointError, Matches, Reference};
use skil_core::plugin::BackboneId;
use skil_core::types::FeatureMap;

/// `F↑`: the feature map bilinearly upsampled to its image size (`align_corners = false`),
/// row-major `H × W × D`, one [`FeatureMap::sample_bilinear`] per pixel.
pub fn upsample_bilinear(features: &FeatureMap) -> Vec<f32> {
    let (w, h) = features.image_size();
    let d = features.dim();
    let mut out = vec![0.0f32; w as usize * h as usize * d];
    for (i, px) in out.chunks_exact_mut(d).enumerate() {
        let (u, v) = (i % w as usize, i / w as usize);
        features.sample_bilinear(u as f64, v as f64, px);
    }
    out
}

/// `M = cosine_sim(F↑, F_r)`: row-major `H × W × N`, computed and kept in f64 so that it is an
/// independent, more precise yardstick for the f32 fast path. A zero feature has similarity 0 to
/// everything.
pub fn cosine_map(upsampled: &[f32], dim: usize, reference: &Reference) -> Vec<f64> {
    let n = reference.count();
    let refs: Vec<(Vec<f64>, f64)> = (0..n)
        .map(|i| {
            let r: Vec<f64> = reference.feature(i).iter().map(|&x| x as f64).collect();
            let norm = r.iter().map(|x| x * x).sum::<f64>().sqrt();
            (r, norm)
        })
        .collect();
    let mut map = Vec::with_capacity(upsampled.len() / dim * n);
    for f in upsampled.chunks_exact(dim) {
        let norm = f.iter().map(|&x| x as f64 * x as f64).sum::<f64>().sqrt();
        for (r, rn) in &refs {
            let dot: f64 = f.iter().zip(r).map(|(&a, b)| a as f64 * b).sum();
            map.push(if norm > 0.0 { dot / (norm * rn) } else { 0.0 });
        }
    }
    map
}

/// Matches by the literal formulation: `(h_i, w_i) = argmax M^i` (first maximum in row-major
/// order) and `s_i = M[h_i, w_i, :]`.
pub fn match_naive(
    features: &FeatureMap,
    backbone: &BackboneId,
    reference: &Reference,
) -> Result<Matches, KeypointError> {
    reference.check_features(backbone, features)?;
    let (w, _) = features.image_size();
    let n = reference.count();
    let map = cosine_map(&upsample_bilinear(features), features.dim(), reference);
    let mut pixels = Vec::with_capacity(n);
    let mut similarity = Vec::with_capacity(n * n);
    for i in 0..n {
        let mut best = (f64::NEG_INFINITY, 0usize);
        for (p, m) in map.chunks_exact(n).enumerate() {
            if m[i] > best.0 {
                best = (m[i], p);
            }
        }
        if !best.0.is_finite() {
            return Err(KeypointError::NonFinite { index: i });
        }
        let p = best.1;
        pixels.push(skil_core::types::Pixel::new(
            (p % w as usize) as u32,
            (p / w as usize) as u32,
        ));
        similarity.extend(map[p * n..(p + 1) * n].iter().map(|&x| x as f32));
    }
    Ok(Matches::from_parts(
        pixels,
        similarity,
        features.image_size(),
    )?)
}
