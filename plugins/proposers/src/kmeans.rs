//! `kmeans`: the paper's proposer. K-means (k-means++ seeding, Lloyd iterations) over the
//! bilinearly upsampled features of the masked pixels.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skil_core::plugin::{KeypointProposer, ParamDoc, ParamReader, PluginResult, Registry, kind};
use skil_core::types::{FeatureMap, Mask, Pixel};

use crate::{PREFIX, check_inputs};

const NAME: &str = "kmeans";

/// K-means over masked features. Each cluster's keypoint is the member pixel whose feature is
/// nearest the cluster's centroid, so keypoints are real pixels with real features.
#[derive(Debug, Clone, PartialEq)]
pub struct KMeans {
    /// Lloyd iterations at most.
    pub max_iterations: usize,
    /// Convergence: stop when the summed squared centroid shift of an iteration is at most
    /// `tolerance` × the mean per-dimension variance of the features (scikit-learn's rule, so
    /// the threshold does not depend on the features' scale).
    pub tolerance: f64,
    /// Use only masked pixels whose column and row are multiples of `stride` (1 = every masked
    /// pixel). Neighbouring pixels of one patch have nearly equal upsampled features, so a
    /// stride of 2–4 barely changes the clusters and divides the cost by its square.
    pub stride: u32,
}

impl Default for KMeans {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tolerance: 1e-4,
            stride: 1,
        }
    }
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    let d = KMeans::default();
    registry.register::<kind::Proposer>(
        NAME,
        "k-means++ over the masked upsampled features; keypoint = member pixel nearest each centroid",
        vec![
            ParamDoc::new(
                "max_iterations",
                "integer ≥ 1",
                &d.max_iterations.to_string(),
                "Lloyd iterations at most",
            ),
            ParamDoc::new(
                "tolerance",
                "float ≥ 0",
                "1e-4",
                "stop when the summed squared centroid shift ≤ tolerance × mean feature variance",
            ),
            ParamDoc::new(
                "stride",
                "integer ≥ 1",
                "1",
                "cluster only masked pixels on a stride × stride lattice (faster on large masks)",
            ),
        ],
        |params| {
            let mut p = ParamReader::new(params, PREFIX);
            let d = KMeans::default();
            let max_iterations = p.usize("max_iterations", d.max_iterations)?;
            let tolerance = p.f64("tolerance", d.tolerance)?;
            let stride = p.usize("stride", d.stride as usize)?;
            if max_iterations == 0 {
                return Err(p.invalid("max_iterations", "must be ≥ 1"));
            }
            if !(tolerance.is_finite() && tolerance >= 0.0) {
                return Err(p.invalid("tolerance", format!("must be ≥ 0, got {tolerance}")));
            }
            let stride = u32::try_from(stride)
                .ok()
                .filter(|&s| s >= 1)
                .ok_or_else(|| p.invalid("stride", format!("must be in 1..=2^32−1, got {stride}")))?;
            p.finish()?;
            Ok(Box::new(KMeans {
                max_iterations,
                tolerance,
                stride,
            }))
        },
    )
}

/// Squared Euclidean distance with eight accumulators (vectorisable).
fn dist2(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| (x - y) * (x - y))
        .sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            let e = x[k] - y[k];
            acc[k] += e * e;
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// The samples being clustered: pixels and their features (row-major `m × d`).
struct Samples {
    pixels: Vec<Pixel>,
    data: Vec<f32>,
    d: usize,
}

impl Samples {
    fn len(&self) -> usize {
        self.pixels.len()
    }
    fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.d..(i + 1) * self.d]
    }
}

/// Index and squared distance of the centroid nearest `x`.
fn nearest(x: &[f32], centroids: &[f32], d: usize) -> (usize, f32) {
    let mut best = (0, f32::INFINITY);
    for (k, c) in centroids.chunks_exact(d).enumerate() {
        let e = dist2(x, c);
        if e < best.1 {
            best = (k, e);
        }
    }
    best
}

/// k-means++ seeding: the first centroid uniformly, each next one with probability proportional
/// to the squared distance to the nearest centroid chosen so far.
fn seed_centroids(s: &Samples, k: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let (m, d) = (s.len(), s.d);
    let mut chosen = vec![false; m];
    let first = rng.random_range(0..m);
    chosen[first] = true;
    let mut centroids = s.row(first).to_vec();
    let mut d2: Vec<f64> = (0..m)
        .map(|i| dist2(s.row(i), s.row(first)) as f64)
        .collect();
    while centroids.len() < k * d {
        let total: f64 = d2.iter().sum();
        let next = if total > 0.0 {
            let mut t = rng.random::<f64>() * total;
            let mut pick = None;
            for (i, &w) in d2.iter().enumerate() {
                if w > 0.0 {
                    pick = Some(i);
                    if t < w {
                        break;
                    }
                    t -= w;
                }
            }
            // Rounding can leave t ≥ the last weight; the last positive-weight sample is right.
            pick.unwrap_or(0)
        } else {
            // Every sample coincides with a centroid (repeated features): any sample not chosen
            // yet, uniformly; one exists because k ≤ m.
            let free: Vec<usize> = (0..m).filter(|&i| !chosen[i]).collect();
            free[rng.random_range(0..free.len())]
        };
        chosen[next] = true;
        let c = s.row(next).to_vec();
        for (i, w) in d2.iter_mut().enumerate() {
            *w = w.min(dist2(s.row(i), &c) as f64);
        }
        centroids.extend(c);
    }
    centroids
}

impl KMeans {
    /// Clusters the samples and returns one sample index per cluster.
    fn cluster(&self, s: &Samples, k: usize, seed: u64) -> Vec<usize> {
        let (m, d) = (s.len(), s.d);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut centroids = seed_centroids(s, k, &mut rng);
        let threshold = self.tolerance * mean_variance(s);
        let mut labels = vec![0usize; m];
        let mut dists = vec![0f32; m];
        for _ in 0..self.max_iterations {
            for i in 0..m {
                (labels[i], dists[i]) = nearest(s.row(i), &centroids, d);
            }
            let mut sums = vec![0f64; k * d];
            let mut counts = vec![0usize; k];
            for i in 0..m {
                counts[labels[i]] += 1;
                for (acc, &x) in sums[labels[i] * d..][..d].iter_mut().zip(s.row(i)) {
                    *acc += x as f64;
                }
            }
            let mut next = vec![0f32; k * d];
            for c in 0..k {
                if counts[c] > 0 {
                    for (o, &acc) in next[c * d..][..d].iter_mut().zip(&sums[c * d..][..d]) {
                        *o = (acc / counts[c] as f64) as f32;
                    }
                } else {
                    // An empty cluster restarts at the sample worst served by its centroid, and
                    // that sample no longer counts as far (so two empty clusters differ).
                    let far = (0..m)
                        .max_by(|&a, &b| dists[a].total_cmp(&dists[b]))
                        .unwrap_or(0);
                    dists[far] = 0.0;
                    next[c * d..][..d].copy_from_slice(s.row(far));
                }
            }
            let shift: f64 = centroids
                .chunks_exact(d)
                .zip(next.chunks_exact(d))
                .map(|(a, b)| dist2(a, b) as f64)
                .sum();
            centroids = next;
            if shift <= threshold {
                break;
            }
        }
        // Final assignment to the final centroids, then each cluster's member nearest its
        // centroid (first in row-major order on ties).
        let mut best: Vec<Option<(usize, f32)>> = vec![None; k];
        for i in 0..m {
            let (c, e) = nearest(s.row(i), &centroids, d);
            if best[c].is_none_or(|(_, b)| e < b) {
                best[c] = Some((i, e));
            }
        }
        // A cluster can end empty when features repeat; give it the unused sample nearest its
        // centroid so the N keypoints stay distinct.
        let mut used = vec![false; m];
        for (i, _) in best.iter().flatten() {
            used[*i] = true;
        }
        (0..k)
            .map(|c| match best[c] {
                Some((i, _)) => i,
                None => {
                    let cen = &centroids[c * d..][..d];
                    let i = (0..m)
                        .filter(|&i| !used[i])
                        .min_by(|&a, &b| dist2(s.row(a), cen).total_cmp(&dist2(s.row(b), cen)))
                        .unwrap_or(0);
                    used[i] = true;
                    i
                }
            })
            .collect()
    }
}

/// Mean over dimensions of the per-dimension variance of the samples.
fn mean_variance(s: &Samples) -> f64 {
    let (m, d) = (s.len() as f64, s.d);
    let mut mean = vec![0f64; d];
    let mut sq = vec![0f64; d];
    for i in 0..s.len() {
        for (k, &x) in s.row(i).iter().enumerate() {
            mean[k] += x as f64;
            sq[k] += x as f64 * x as f64;
        }
    }
    (0..d)
        .map(|k| (sq[k] / m - (mean[k] / m).powi(2)).max(0.0))
        .sum::<f64>()
        / d as f64
}

impl KeypointProposer for KMeans {
    fn propose(
        &mut self,
        features: &FeatureMap,
        mask: &Mask,
        count: usize,
        seed: u64,
    ) -> PluginResult<Vec<Pixel>> {
        check_inputs(NAME, features, mask, count)?;
        let st = self.stride;
        let pixels: Vec<Pixel> = mask
            .pixels()
            .filter(|p| p.u % st == 0 && p.v % st == 0)
            .collect();
        if pixels.len() < count {
            return Err(skil_core::plugin::PluginError::failed(
                NAME,
                format!(
                    "stride {st} keeps {} of the mask's {} pixels, fewer than N = {count}; \
                     lower `{PREFIX}.stride`",
                    pixels.len(),
                    mask.count()
                ),
            ));
        }
        let d = features.dim();
        let mut data = vec![0f32; pixels.len() * d];
        for (p, out) in pixels.iter().zip(data.chunks_exact_mut(d)) {
            features.sample_bilinear(p.u as f64, p.v as f64, out);
        }
        let samples = Samples { pixels, data, d };
        Ok(self
            .cluster(&samples, count, seed)
            .into_iter()
            .map(|i| samples.pixels[i])
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::mask;

    /// Grid 2×6 over a 60×20 image (10 px per cell); cells in columns 0–1, 2–3 and 4–5 carry
    /// three well-separated features (plus small per-cell noise). Blobs at u ∈ 5..15, 25..35 and
    /// 45..55 see only one feature group each (their bilinear neighbours share it).
    fn three_groups() -> (FeatureMap, Mask) {
        let mut data = Vec::new();
        for y in 0..2 {
            for x in 0..6 {
                let g = x / 2;
                let noise = 0.01 * ((y * 6 + x) as f32).sin();
                let mut f = [noise; 4];
                f[g] += 5.0;
                f[3] = 1.0;
                data.extend(f);
            }
        }
        let map = FeatureMap::new(2, 6, 4, 10, (60, 20), data).unwrap();
        let m = mask(60, 20, |u, _| {
            (5..15).contains(&u) || (25..35).contains(&u) || (45..55).contains(&u)
        });
        (map, m)
    }

    fn group(p: Pixel) -> usize {
        p.u as usize / 20
    }

    #[test]
    fn separable_clusters_get_one_keypoint_each() {
        let (map, m) = three_groups();
        for seed in 0..10 {
            for stride in [1, 3] {
                let mut k = KMeans {
                    stride,
                    ..KMeans::default()
                };
                let px = k.propose(&map, &m, 3, seed).unwrap();
                let mut groups: Vec<usize> = px.iter().map(|&p| group(p)).collect();
                groups.sort();
                assert_eq!(groups, vec![0, 1, 2], "seed {seed} stride {stride}: {px:?}");
                assert!(px.iter().all(|&p| m.get(p)));
            }
        }
    }

    #[test]
    fn keypoint_is_the_member_nearest_the_centroid() {
        // One dimension, a single row: features rise linearly with u (a 1×5 grid over 50 px),
        // mask = the whole row. With N = 1 the centroid is the mean feature, so the keypoint is
        // the pixel whose interpolated feature is nearest that mean.
        let map = FeatureMap::new(1, 5, 1, 10, (50, 1), vec![0.0, 1.0, 2.0, 3.0, 10.0]).unwrap();
        let m = mask(50, 1, |_, _| true);
        let px = KMeans::default().propose(&map, &m, 1, 0).unwrap();
        let mut vals = [0f32; 50];
        for (u, v) in vals.iter_mut().enumerate() {
            let mut o = [0f32];
            map.sample_bilinear(u as f64, 0.0, &mut o);
            *v = o[0];
        }
        let mean = vals.iter().map(|&v| v as f64).sum::<f64>() / 50.0;
        let want = (0..50)
            .min_by(|&a, &b| {
                (vals[a] as f64 - mean)
                    .abs()
                    .total_cmp(&(vals[b] as f64 - mean).abs())
            })
            .unwrap();
        assert_eq!(px, vec![Pixel::new(want as u32, 0)]);
    }

    #[test]
    fn same_seed_same_keypoints_and_repeated_features_stay_distinct() {
        let (map, m) = three_groups();
        let mut k = KMeans::default();
        let a = k.propose(&map, &m, 7, 42).unwrap();
        assert_eq!(a, k.propose(&map, &m, 7, 42).unwrap());
        // A constant feature map: every cluster but one is empty; keypoints must still differ.
        let flat = FeatureMap::new(1, 1, 2, 14, (6, 6), vec![1.0, 2.0]).unwrap();
        let full = mask(6, 6, |_, _| true);
        let mut px = k.propose(&flat, &full, 5, 1).unwrap();
        px.sort();
        px.dedup();
        assert_eq!(px.len(), 5);
    }

    #[test]
    fn a_stride_that_leaves_too_few_pixels_is_an_error() {
        let (map, m) = three_groups();
        let mut k = KMeans {
            stride: 30,
            ..KMeans::default()
        };
        let e = k.propose(&map, &m, 3, 0).unwrap_err().to_string();
        assert!(
            e.contains("stride 30") && e.contains("keypoints.params.stride"),
            "{e}"
        );
    }

    #[test]
    fn bad_params_name_the_key() {
        let r = Registry::new();
        register(&r).unwrap();
        for (toml, key) in [
            ("max_iterations = 0", "max_iterations"),
            ("tolerance = -1.0", "tolerance"),
            ("stride = 0", "stride"),
            ("stride = \"2\"", "stride"),
        ] {
            let e = r
                .create::<kind::Proposer>(NAME, &toml.parse().unwrap())
                .err()
                .unwrap()
                .to_string();
            assert!(
                e.contains(&format!("keypoints.params.{key}")),
                "{toml}: {e}"
            );
        }
    }
}
