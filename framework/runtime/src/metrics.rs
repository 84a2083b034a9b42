//! Per-set latency statistics and event counters.

use std::collections::BTreeMap;
use std::time::Instant;

use bevy_ecs::resource::Resource;
use bevy_ecs::system::ResMut;

use super::SkilSet;

/// Latency samples of one stage, in seconds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LatencyStats {
    samples: Vec<f64>,
}

/// Summary of a [`LatencyStats`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LatencySummary {
    /// Number of samples.
    pub count: usize,
    /// Mean, seconds.
    pub mean: f64,
    /// Median, seconds.
    pub p50: f64,
    /// 99th percentile, seconds.
    pub p99: f64,
}

impl LatencyStats {
    /// Adds one sample (seconds).
    pub fn record(&mut self, seconds: f64) {
        self.samples.push(seconds);
    }

    /// Count, mean, p50 and p99 (nearest-rank percentiles).
    pub fn summary(&self) -> LatencySummary {
        let count = self.samples.len();
        if count == 0 {
            return LatencySummary::default();
        }
        let mut s = self.samples.clone();
        s.sort_by(f64::total_cmp);
        let rank = |p: f64| s[((p * count as f64).ceil() as usize).clamp(1, count) - 1];
        LatencySummary {
            count,
            mean: s.iter().sum::<f64>() / count as f64,
            p50: rank(0.50),
            p99: rank(0.99),
        }
    }

    /// Adds every sample of `other` (statistics of the same stage from another runtime).
    pub fn extend(&mut self, other: &LatencyStats) {
        self.samples.extend_from_slice(&other.samples);
    }
}

/// Runtime metrics: latency per system set and per named stage, and event counters (guard
/// rejections, depth holes, plugin errors…).
#[derive(Resource, Debug, Clone, Default)]
pub struct Metrics {
    sets: BTreeMap<SkilSet, LatencyStats>,
    stages: BTreeMap<String, LatencyStats>,
    counters: BTreeMap<String, u64>,
    boundaries: [Option<Instant>; 8],
}

impl Metrics {
    /// Latency of one system set.
    pub fn set(&self, set: SkilSet) -> LatencySummary {
        self.sets
            .get(&set)
            .map(LatencyStats::summary)
            .unwrap_or_default()
    }
    /// Records a latency sample of a named stage inside a set (e.g. `backbone`, `matching`).
    pub fn record_stage(&mut self, stage: &str, seconds: f64) {
        self.stages
            .entry(stage.to_string())
            .or_default()
            .record(seconds);
    }
    /// Latency of a named stage.
    pub fn stage(&self, stage: &str) -> LatencySummary {
        self.stages
            .get(stage)
            .map(LatencyStats::summary)
            .unwrap_or_default()
    }
    /// Names of the stages with samples.
    pub fn stages(&self) -> impl Iterator<Item = &str> {
        self.stages.keys().map(String::as_str)
    }
    /// Adds one to a counter.
    pub fn count(&mut self, counter: &str) {
        self.add(counter, 1);
    }
    /// Adds `n` to a counter.
    pub fn add(&mut self, counter: &str, n: u64) {
        *self.counters.entry(counter.to_string()).or_default() += n;
    }
    /// The value of a counter (0 if never counted).
    pub fn counter(&self, counter: &str) -> u64 {
        self.counters.get(counter).copied().unwrap_or(0)
    }
    /// Every counter.
    pub fn counters(&self) -> &BTreeMap<String, u64> {
        &self.counters
    }
    /// Adds the samples and counts of `other`, e.g. of another runtime that ran some of the
    /// same evaluation's episodes: the summaries are then over the ticks of both.
    pub fn merge(&mut self, other: &Metrics) {
        for (set, stats) in &other.sets {
            self.sets.entry(*set).or_default().extend(stats);
        }
        for (stage, stats) in &other.stages {
            self.stages.entry(stage.clone()).or_default().extend(stats);
        }
        for (counter, n) in &other.counters {
            self.add(counter, *n);
        }
    }
}

/// Records boundary `I` of the tick; at the last boundary, turns the boundaries into per-set
/// latency samples.
pub(super) fn stamp<const I: usize>(mut metrics: ResMut<Metrics>) {
    metrics.boundaries[I] = Some(Instant::now());
    if I == 7 {
        let b = std::mem::take(&mut metrics.boundaries);
        for (i, set) in SkilSet::ORDER.into_iter().enumerate() {
            if let (Some(start), Some(end)) = (b[i], b[i + 1]) {
                let dt = end.duration_since(start).as_secs_f64();
                metrics.sets.entry(set).or_default().record(dt);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let mut s = LatencyStats::default();
        for i in 1..=100 {
            s.record(i as f64);
        }
        let sum = s.summary();
        assert_eq!(sum.count, 100);
        assert_eq!(sum.p50, 50.0);
        assert_eq!(sum.p99, 99.0);
        assert!((sum.mean - 50.5).abs() < 1e-12);
    }

    #[test]
    fn merged_metrics_summarise_the_samples_and_counts_of_both() {
        let (mut a, mut b) = (Metrics::default(), Metrics::default());
        for i in 1..=3 {
            a.record_stage("backbone", i as f64);
        }
        b.record_stage("backbone", 10.0);
        b.record_stage("render", 2.0);
        a.add("guard_clamp", 2);
        b.add("guard_clamp", 5);
        b.count("guard_reject/collision");
        a.merge(&b);
        let backbone = a.stage("backbone");
        assert_eq!(
            (backbone.count, backbone.mean, backbone.p99),
            (4, 4.0, 10.0)
        );
        assert_eq!(a.stage("render").count, 1);
        assert_eq!(a.counter("guard_clamp"), 7);
        assert_eq!(a.counter("guard_reject/collision"), 1);
        assert_eq!(
            b.counter("guard_clamp"),
            5,
            "the merged-in metrics are unchanged"
        );
    }
}
