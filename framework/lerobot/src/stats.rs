//! Statistics in LeRobot's `stats.json` layout: `min`, `max`, `mean`, `std`, `count` and the
//! quantiles `q01` … `q99` per dimension; images per channel as `[3, 1, 1]`, scaled to `[0, 1]`.
//!
//! Quantiles are exact here (LeRobot estimates them from histograms): vectors are sorted per
//! dimension and interpolated linearly, as numpy's default does; 8-bit images are counted in a
//! 256-bin histogram per channel, which is exact for them. Depth has moments only: its values
//! are too many to keep.

use serde_json::{Map, Value, json};
use skil_dataset::RunningStats;

/// The quantiles LeRobot records, with their key names.
pub const QUANTILES: [(&str, f64); 5] = [
    ("q01", 0.01),
    ("q10", 0.10),
    ("q50", 0.50),
    ("q90", 0.90),
    ("q99", 0.99),
];

/// Values of a vector feature, rows of `dims`, for its statistics.
#[derive(Debug, Clone)]
pub struct VectorStats {
    dims: usize,
    values: Vec<f64>,
}

impl VectorStats {
    /// No rows yet.
    pub fn new(dims: usize) -> Self {
        Self {
            dims,
            values: Vec::new(),
        }
    }

    /// Adds rows; rows with a non-finite value (an episode's missing actions) are left out.
    pub fn push<T: Copy + Into<f64>>(&mut self, rows: &[T]) {
        for row in rows.chunks_exact(self.dims.max(1)) {
            if row.iter().all(|&v| v.into().is_finite()) {
                self.values.extend(row.iter().map(|&v| v.into()));
            }
        }
    }

    /// Adds another's rows.
    pub fn extend(&mut self, other: &Self) {
        self.values.extend_from_slice(&other.values);
    }

    /// The statistics, `None` without rows.
    pub fn to_json(&self) -> Option<Value> {
        let d = self.dims.max(1);
        let rows = self.values.len() / d;
        if rows == 0 {
            return None;
        }
        let s = RunningStats::of(&self.values, d).finish()?;
        let mut out = basic(&s.min, &s.max, &s.mean, &s.std, rows as u64, |v| json!(v));
        for (name, q) in QUANTILES {
            let per_dim: Vec<f64> = (0..d)
                .map(|k| {
                    let mut col: Vec<f64> =
                        self.values.iter().skip(k).step_by(d).copied().collect();
                    col.sort_by(f64::total_cmp);
                    quantile(&col, q)
                })
                .collect();
            out.insert(name.into(), json!(per_dim));
        }
        Some(Value::Object(out))
    }
}

/// Running moments of a feature too large to keep (depth): no quantiles.
#[derive(Debug, Clone)]
pub struct MomentStats {
    running: RunningStats,
}

impl MomentStats {
    /// No values yet, for `dims` interleaved dimensions.
    pub fn new(dims: usize) -> Self {
        Self {
            running: RunningStats::new(dims),
        }
    }

    /// Adds values; non-finite ones (holes) are left out.
    pub fn push(&mut self, values: &[f32], dims: usize) {
        self.running.merge(&RunningStats::of(values, dims));
    }

    /// Adds another's values.
    pub fn extend(&mut self, other: &Self) {
        self.running.merge(&other.running);
    }

    /// The statistics, `None` without values.
    pub fn to_json(&self) -> Option<Value> {
        let s = self.running.finish()?;
        Some(Value::Object(basic(
            &s.min,
            &s.max,
            &s.mean,
            &s.std,
            s.count,
            |v| json!(v),
        )))
    }
}

/// Per-channel histograms of 8-bit RGB frames.
#[derive(Debug, Clone)]
pub struct ImageStats {
    frames: u64,
    hist: [[u64; 256]; 3],
}

impl Default for ImageStats {
    fn default() -> Self {
        Self {
            frames: 0,
            hist: [[0; 256]; 3],
        }
    }
}

impl ImageStats {
    /// Adds `frames` frames of interleaved RGB bytes.
    pub fn push(&mut self, rgb: &[u8], frames: usize) {
        for px in rgb.chunks_exact(3) {
            for (hist, &v) in self.hist.iter_mut().zip(px) {
                hist[v as usize] += 1;
            }
        }
        self.frames += frames as u64;
    }

    /// Adds another's frames.
    pub fn extend(&mut self, other: &Self) {
        for c in 0..3 {
            for v in 0..256 {
                self.hist[c][v] += other.hist[c][v];
            }
        }
        self.frames += other.frames;
    }

    /// The statistics in `[0, 1]`, shaped `[3, 1, 1]`, `None` without frames.
    pub fn to_json(&self) -> Option<Value> {
        if self.frames == 0 {
            return None;
        }
        let per_channel = |f: &dyn Fn(&[u64; 256]) -> f64| -> Vec<f64> {
            self.hist.iter().map(|h| f(h) / 255.0).collect()
        };
        let n = |h: &[u64; 256]| h.iter().sum::<u64>() as f64;
        let mean = |h: &[u64; 256]| {
            h.iter()
                .enumerate()
                .map(|(v, &c)| v as f64 * c as f64)
                .sum::<f64>()
                / n(h)
        };
        let min = per_channel(&|h| h.iter().position(|&c| c > 0).unwrap_or(0) as f64);
        let max = per_channel(&|h| h.iter().rposition(|&c| c > 0).unwrap_or(0) as f64);
        let means = per_channel(&mean);
        let std = per_channel(&|h| {
            let m = mean(h);
            let var = h
                .iter()
                .enumerate()
                .map(|(v, &c)| (v as f64 - m).powi(2) * c as f64)
                .sum::<f64>()
                / n(h);
            var.sqrt()
        });
        let image = |v: f64| json!([[v]]);
        let mut out = basic(&min, &max, &means, &std, self.frames, image);
        for (name, q) in QUANTILES {
            let values: Vec<Value> = self
                .hist
                .iter()
                .map(|h| image(histogram_quantile(h, q) / 255.0))
                .collect();
            out.insert(name.into(), Value::Array(values));
        }
        Some(Value::Object(out))
    }
}

/// `min`, `max`, `mean`, `std` with each value shaped by `shape`, and `count`.
fn basic(
    min: &[f64],
    max: &[f64],
    mean: &[f64],
    std: &[f64],
    count: u64,
    shape: impl Fn(f64) -> Value,
) -> Map<String, Value> {
    let list = |v: &[f64]| Value::Array(v.iter().map(|&x| shape(x)).collect());
    let mut out = Map::new();
    out.insert("min".into(), list(min));
    out.insert("max".into(), list(max));
    out.insert("mean".into(), list(mean));
    out.insert("std".into(), list(std));
    out.insert("count".into(), json!([count]));
    out
}

/// Quantile `q` of sorted values, linearly interpolated between the two nearest ranks.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let pos = q * (n - 1) as f64;
            let (lo, frac) = (pos.floor() as usize, pos.fract());
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (sorted[hi] - sorted[lo]) * frac
        }
    }
}

/// Quantile `q` of the values counted in `hist`, interpolated as [`quantile`] does on the sorted
/// values the histogram stands for.
fn histogram_quantile(hist: &[u64; 256], q: f64) -> f64 {
    let n: u64 = hist.iter().sum();
    if n == 0 {
        return f64::NAN;
    }
    let pos = q * (n - 1) as f64;
    let value_at = |rank: u64| {
        let mut seen = 0;
        for (v, &c) in hist.iter().enumerate() {
            seen += c;
            if rank < seen {
                return v as f64;
            }
        }
        255.0
    };
    let lo = pos.floor() as u64;
    let (a, b) = (value_at(lo), value_at((lo + 1).min(n - 1)));
    a + (b - a) * pos.fract()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_like_numpy() {
        // numpy.quantile([1, 2, 3, 4, 10], [0.01, 0.1, 0.5, 0.9, 0.99]) ==
        // [1.04, 1.4, 3.0, 7.6, 9.76]
        let v = [1.0, 2.0, 3.0, 4.0, 10.0];
        let got: Vec<f64> = QUANTILES.iter().map(|&(_, q)| quantile(&v, q)).collect();
        for (g, w) in got.iter().zip([1.04, 1.4, 3.0, 7.6, 9.76]) {
            assert!((g - w).abs() < 1e-12, "{got:?}");
        }
    }

    #[test]
    fn image_histogram_quantiles_equal_those_of_the_sorted_values() {
        let rgb: Vec<u8> = (0..300u32)
            .flat_map(|i| [(i % 256) as u8, 7, (i * 7 % 256) as u8])
            .collect();
        let mut s = ImageStats::default();
        s.push(&rgb, 1);
        for c in 0..3 {
            let mut sorted: Vec<f64> = rgb
                .iter()
                .skip(c)
                .step_by(3)
                .map(|&v| f64::from(v))
                .collect();
            sorted.sort_by(f64::total_cmp);
            for (_, q) in QUANTILES {
                assert!((histogram_quantile(&s.hist[c], q) - quantile(&sorted, q)).abs() < 1e-9);
            }
        }
        let json = s.to_json().unwrap();
        assert_eq!(json["mean"][1], json!([[7.0 / 255.0]]));
        assert_eq!(json["count"], json!([1]));
    }

    #[test]
    fn rows_with_missing_values_are_left_out() {
        let mut s = VectorStats::new(2);
        s.push(&[1.0f32, 2.0, f32::NAN, f32::NAN, 3.0, 6.0]);
        let json = s.to_json().unwrap();
        assert_eq!(json["count"], json!([2]));
        assert_eq!(json["mean"], json!([2.0, 4.0]));
        assert_eq!(json["q50"], json!([2.0, 4.0]));
    }
}
