//! Per-feature statistics of a dataset (`meta.json`'s `stats`): count, minimum, maximum, mean
//! and standard deviation of every dimension, merged episode by episode as the writer appends.
//!
//! An episode's statistics are computed in two passes over its values (mean, then the sum of
//! squared deviations), and episodes are merged with Chan et al.'s pairwise update, so the result
//! does not depend on how many episodes were written in one run.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::EpisodeData;

/// Statistics of one feature, one entry per dimension (per channel for images).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureStats {
    /// Number of values each dimension was computed over (finite values only).
    pub count: u64,
    /// Largest value per dimension.
    pub max: Vec<f64>,
    /// Mean per dimension.
    pub mean: Vec<f64>,
    /// Smallest value per dimension.
    pub min: Vec<f64>,
    /// Population standard deviation per dimension.
    pub std: Vec<f64>,
}

/// Running statistics of a feature with `dims` interleaved dimensions: the exact count, minimum,
/// maximum, mean and sum of squared deviations.
#[derive(Debug, Clone, PartialEq)]
pub struct RunningStats {
    count: u64,
    min: Vec<f64>,
    max: Vec<f64>,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl RunningStats {
    /// No values yet, for `dims` dimensions.
    pub fn new(dims: usize) -> Self {
        Self {
            count: 0,
            min: vec![f64::INFINITY; dims],
            max: vec![f64::NEG_INFINITY; dims],
            mean: vec![0.0; dims],
            m2: vec![0.0; dims],
        }
    }

    /// Statistics of `values`, laid out as rows of `dims` values. Non-finite values are left out
    /// (a depth camera's holes); the count is that of the rows (of the first dimension's finite
    /// values, which is the same for every dimension in practice).
    pub fn of<T: Copy + Into<f64>>(values: &[T], dims: usize) -> Self {
        let mut s = Self::new(dims);
        if dims == 0 {
            return s;
        }
        let mut n = vec![0u64; dims];
        let mut sum = vec![0.0f64; dims];
        for row in values.chunks_exact(dims) {
            for (d, &v) in row.iter().enumerate() {
                let v: f64 = v.into();
                if v.is_finite() {
                    n[d] += 1;
                    sum[d] += v;
                    s.min[d] = s.min[d].min(v);
                    s.max[d] = s.max[d].max(v);
                }
            }
        }
        for d in 0..dims {
            s.mean[d] = if n[d] > 0 { sum[d] / n[d] as f64 } else { 0.0 };
        }
        for row in values.chunks_exact(dims) {
            for (d, &v) in row.iter().enumerate() {
                let v: f64 = v.into();
                if v.is_finite() {
                    s.m2[d] += (v - s.mean[d]).powi(2);
                }
            }
        }
        s.count = n[0];
        s
    }

    /// Adds `other`'s values to these (Chan's pairwise update).
    pub fn merge(&mut self, other: &Self) {
        if other.count == 0 {
            return;
        }
        if self.count == 0 {
            *self = other.clone();
            return;
        }
        let (na, nb) = (self.count as f64, other.count as f64);
        let n = na + nb;
        for d in 0..self.mean.len().min(other.mean.len()) {
            let delta = other.mean[d] - self.mean[d];
            self.mean[d] += delta * nb / n;
            self.m2[d] += other.m2[d] + delta * delta * na * nb / n;
            self.min[d] = self.min[d].min(other.min[d]);
            self.max[d] = self.max[d].max(other.max[d]);
        }
        self.count += other.count;
    }

    /// Running statistics that continue from recorded ones (appending to a dataset). The sum of
    /// squared deviations is recovered from the standard deviation, so it is exact up to the
    /// rounding of one square root.
    pub fn resume(recorded: &FeatureStats) -> Self {
        Self {
            count: recorded.count,
            min: recorded.min.clone(),
            max: recorded.max.clone(),
            mean: recorded.mean.clone(),
            m2: recorded
                .std
                .iter()
                .map(|s| s * s * recorded.count as f64)
                .collect(),
        }
    }

    /// Number of rows seen.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The statistics as `meta.json` records them (`None` before any value).
    pub fn finish(&self) -> Option<FeatureStats> {
        (self.count > 0).then(|| FeatureStats {
            count: self.count,
            max: self.max.clone(),
            mean: self.mean.clone(),
            min: self.min.clone(),
            std: self
                .m2
                .iter()
                .map(|m2| (m2 / self.count as f64).sqrt())
                .collect(),
        })
    }
}

/// Running statistics of each feature of an episode, keyed as `meta.json`'s `features`.
pub fn episode_stats(ep: &EpisodeData) -> BTreeMap<String, RunningStats> {
    let mut out = BTreeMap::new();
    out.insert("rgb".to_string(), RunningStats::of(ep.rgb(), 3));
    out.insert("depth".to_string(), RunningStats::of(ep.depth(), 1));
    out.insert(
        "state".to_string(),
        RunningStats::of(ep.state(), ep.state_dim()),
    );
    if let Some(a) = ep.action_dim() {
        out.insert("action".to_string(), RunningStats::of(ep.action(), a));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_statistics_equal_those_of_all_values_at_once() {
        let a: Vec<f32> = vec![1.0, 10.0, 2.0, 20.0, 4.0, 40.0];
        let b: Vec<f32> = vec![8.0, 80.0, f32::NAN, f32::NAN];
        let mut merged = RunningStats::of(&a, 2);
        merged.merge(&RunningStats::of(&b, 2));
        let all = RunningStats::of(&[a, b].concat(), 2).finish().unwrap();
        let merged = merged.finish().unwrap();
        assert_eq!(merged.count, 4);
        assert_eq!(all.count, 4);
        assert_eq!(merged.min, vec![1.0, 10.0]);
        assert_eq!(merged.max, vec![8.0, 80.0]);
        // Mean 3.75, population variance ((2.75² + 1.75² + 0.25² + 4.25²) / 4 = 7.1875.
        assert!((merged.mean[0] - 3.75).abs() < 1e-12);
        assert!((merged.std[0] - 7.1875f64.sqrt()).abs() < 1e-12);
        assert!((merged.std[1] - 10.0 * 7.1875f64.sqrt()).abs() < 1e-10);
        for (m, a) in merged.std.iter().zip(&all.std) {
            assert!((m - a).abs() < 1e-12);
        }
    }
}
