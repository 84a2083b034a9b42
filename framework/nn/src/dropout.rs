//! Dropout with its mask drawn on the host from a stream the caller owns.
//!
//! burn's `Dropout` samples a Bernoulli tensor element by element from the device's generator,
//! which is process-wide state: anything else drawing from it (another trainer, a test on
//! another thread) changes the masks, and in a training step of the CPU preset the sampling was
//! ~13 % of the time (perf). Here the mask, already scaled by 1 / (1 − p), comes from a
//! [`DropoutStream`]: a trainer seeds one per step from its own seed and the step number, so a
//! step's masks depend on nothing outside the trainer.

use burn::nn::Dropout;
use burn::tensor::{Tensor, TensorData};
use skil_core::rng::SplitMix64;

/// The source of dropout masks of one forward pass: each [`dropout`] call takes its mask from
/// the next values of the stream, so the same seed and the same sequence of calls give the
/// same masks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DropoutStream(SplitMix64);

impl DropoutStream {
    /// The stream of `seed`.
    pub fn new(seed: u64) -> Self {
        Self(SplitMix64::new(seed))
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
    let mask = keep_mask(shape.iter().product(), layer.prob, &mut stream.0);
    x * Tensor::<D>::from_data(TensorData::new(mask, shape), &device)
}

/// `n` mask values: 0 with probability `p`, else 1 / (1 − p); two 32-bit draws per SplitMix64
/// output.
fn keep_mask(n: usize, p: f64, rng: &mut SplitMix64) -> Vec<f32> {
    let keep = 1.0 - p;
    let threshold = (keep * 4_294_967_296.0) as u64;
    let scale = (1.0 / keep) as f32;
    let mut mask = Vec::with_capacity(n + 1);
    while mask.len() < n {
        let z = rng.next_u64();
        for half in [z & 0xFFFF_FFFF, z >> 32] {
            mask.push(if half < threshold { scale } else { 0.0 });
        }
    }
    mask.truncate(n);
    mask
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(n: usize, p: f64, seed: u64) -> Vec<f32> {
        keep_mask(n, p, &mut SplitMix64::new(seed))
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
