//! Dropout with its mask drawn on the host from a stream the caller owns.
//!
//! burn's `Dropout` samples a Bernoulli tensor element by element from the device's generator,
//! which is process-wide state: anything else drawing from it (another trainer, a test on
//! another thread) changes the masks, and in a training step of the CPU preset the sampling was
//! ~13 % of the time (perf). Here the mask, already scaled by 1 / (1 − p), comes from a
//! [`DropoutStream`]: a trainer seeds one per step from its own seed and the step number, so a
//! step's masks depend on nothing outside the trainer.
//!
//! A step whose batch is cut into parts (one per thread, `crate::parallel`) gives each part
//! [`DropoutStream::rows`]: the part's rows of the mask the whole batch would draw, so the masks
//! of a step do not depend on how many parts it runs in.

use std::ops::Range;

use burn::nn::Dropout;
use burn::tensor::{Tensor, TensorData};
use skil_core::rng::SplitMix64;

use crate::NnError;

/// The source of dropout masks of one forward pass: each [`dropout`] call takes its mask from
/// the next values of the stream, so the same seed and the same sequence of calls give the
/// same masks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DropoutStream {
    rng: SplitMix64,
    rows: Option<BatchRows>,
}

/// Samples `start..start + len` of a batch of `total`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct BatchRows {
    start: usize,
    len: usize,
    total: usize,
}

impl DropoutStream {
    /// The stream of `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: SplitMix64::new(seed),
            rows: None,
        }
    }

    /// The stream of `seed` as samples `start..start + len` of a batch of `total` see it: each
    /// mask is that part of the mask [`new`](Self::new)`(seed)` draws for the whole batch, and
    /// the stream then stands where the whole batch's would. The inputs of [`dropout`] must be
    /// batch-major with a whole number of rows per sample (a `[B·T, …]` reshape of `[B, T, …]`
    /// is). `len` ≥ 1 and `start + len ≤ total`.
    pub fn rows(seed: u64, start: usize, len: usize, total: usize) -> Result<Self, NnError> {
        if len == 0 || start + len > total {
            return Err(NnError::Config(format!(
                "dropout rows {start}..{} of a batch of {total}: need 1 ≤ len and start + len ≤ total",
                start + len
            )));
        }
        Ok(Self {
            rng: SplitMix64::new(seed),
            rows: (len < total).then_some(BatchRows { start, len, total }),
        })
    }

    /// The mask of a tensor of `shape` (scaled keep values), advancing the stream past the
    /// whole batch's mask.
    fn mask(&mut self, shape: &[usize], p: f64) -> Vec<f32> {
        let n: usize = shape.iter().product();
        let Some(rows) = self.rows else {
            return keep_mask(&mut self.rng, p, n, 0..n);
        };
        // Rows per sample (T for a `[B·T, …]` input) and elements per row.
        let lead = shape.first().copied().unwrap_or(0);
        assert!(
            lead > 0 && lead.is_multiple_of(rows.len),
            "dropout over the rows of {} samples: a {shape:?} input is not batch-major",
            rows.len
        );
        let per_sample = lead / rows.len;
        let per_row = n / lead;
        let start = rows.start * per_sample * per_row;
        let full = rows.total * per_sample * per_row;
        keep_mask(&mut self.rng, p, full, start..start + n)
    }
}

/// `layer.forward(x)` with the mask drawn from `stream`: active only while training on an
/// autodiff device with p > 0 and a stream given (`None`, for inference and validation, is the
/// identity); kept elements are scaled by 1 / (1 − p).
pub fn dropout<const D: usize>(
    layer: &Dropout,
    x: Tensor<D>,
    stream: Option<&mut DropoutStream>,
) -> Tensor<D> {
    let device = x.device();
    let Some(stream) = stream else {
        return x;
    };
    if !layer.training.is_enabled() || !device.is_autodiff() || layer.prob == 0.0 {
        return x;
    }
    let shape = x.dims();
    let mask = stream.mask(&shape, layer.prob);
    x * Tensor::<D>::from_data(TensorData::new(mask, shape), &device)
}

/// Values `range` of a mask of `full` values (each 0 with probability `p`, else 1 / (1 − p);
/// two 32-bit draws per SplitMix64 output), drawn without drawing the values before the range;
/// `rng` is left past the whole mask.
fn keep_mask(rng: &mut SplitMix64, p: f64, full: usize, range: Range<usize>) -> Vec<f32> {
    let keep = 1.0 - p;
    let threshold = (keep * 4_294_967_296.0) as u64;
    let scale = (1.0 / keep) as f32;
    let mut part = rng.clone();
    part.advance((range.start / 2) as u64);
    let mut mask = Vec::with_capacity(range.len() + 1);
    // Value i is half i % 2 of output i / 2; an odd start drops the first half.
    let mut skip = range.start % 2;
    while mask.len() < range.len() {
        let z = part.next_u64();
        for half in [z & 0xFFFF_FFFF, z >> 32] {
            if skip > 0 {
                skip -= 1;
                continue;
            }
            mask.push(if half < threshold { scale } else { 0.0 });
        }
    }
    mask.truncate(range.len());
    rng.advance(full.div_ceil(2) as u64);
    mask
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(n: usize, p: f64, seed: u64) -> Vec<f32> {
        keep_mask(&mut SplitMix64::new(seed), p, n, 0..n)
    }

    /// The values of the mask as the pre-`rows` code drew them: every value in order.
    fn drawn_in_order(n: usize, p: f64, rng: &mut SplitMix64) -> Vec<f32> {
        let threshold = ((1.0 - p) * 4_294_967_296.0) as u64;
        let mut mask = Vec::new();
        while mask.len() < n {
            let z = rng.next_u64();
            for half in [z & 0xFFFF_FFFF, z >> 32] {
                mask.push(if half < threshold {
                    (1.0 / (1.0 - p)) as f32
                } else {
                    0.0
                });
            }
        }
        mask.truncate(n);
        mask
    }

    #[test]
    fn a_whole_batch_draws_every_value_in_order() {
        let (mut a, mut b) = (DropoutStream::new(3), SplitMix64::new(3));
        for n in [7, 10, 1, 33] {
            assert_eq!(a.mask(&[n], 0.3), drawn_in_order(n, 0.3, &mut b));
        }
        assert_eq!(a.rng, b);
    }

    #[test]
    fn the_parts_of_a_batch_draw_the_whole_batch_mask() {
        // Three calls of a forward pass over a batch of 5 samples with 3 rows each ([B·T, …]
        // inputs) and odd row sizes, so parts start at odd values.
        let shapes = |b: usize| [vec![b * 3, 7], vec![b * 3, 2, 5], vec![b, 9]];
        let mut whole = DropoutStream::new(21);
        let expected: Vec<Vec<f32>> = shapes(5).iter().map(|s| whole.mask(s, 0.2)).collect();
        for cuts in [vec![0, 5], vec![0, 2, 5], vec![0, 1, 3, 4, 5]] {
            let mut joined: Vec<Vec<f32>> = vec![Vec::new(); 3];
            for w in cuts.windows(2) {
                let (start, len) = (w[0], w[1] - w[0]);
                let mut part = DropoutStream::rows(21, start, len, 5).expect("rows");
                for (k, shape) in shapes(len).iter().enumerate() {
                    joined[k].extend(part.mask(shape, 0.2));
                }
                assert_eq!(
                    part.rng, whole.rng,
                    "the part's stream ends where the batch's does"
                );
            }
            assert_eq!(joined, expected, "cuts {cuts:?}");
        }
        assert!(DropoutStream::rows(1, 3, 3, 5).is_err());
        assert!(DropoutStream::rows(1, 0, 0, 5).is_err());
    }

    #[test]
    fn the_mask_drops_the_asked_fraction_and_rescales_the_rest() {
        let m = mask(200_001, 0.2, 7);
        assert_eq!(m.len(), 200_001);
        let dropped = m.iter().filter(|v| **v == 0.0).count() as f64 / m.len() as f64;
        // 200k Bernoulli(0.2) draws: standard error 0.0009.
        assert!((dropped - 0.2).abs() < 0.005, "dropped {dropped}");
        assert!(m.iter().all(|v| *v == 0.0 || *v == 1.25));
        // The expectation of the masked input is the input.
        let mean = m.iter().map(|v| f64::from(*v)).sum::<f64>() / m.len() as f64;
        assert!((mean - 1.0).abs() < 0.01, "mean {mean}");
        assert_eq!(mask(10, 0.2, 7), mask(10, 0.2, 7));
        assert_ne!(mask(64, 0.2, 7), mask(64, 0.2, 8));
    }
}
