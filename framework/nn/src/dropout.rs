//! Dropout with its mask drawn on the host.
//!
//! burn's `Dropout` samples a Bernoulli tensor element by element from the device's ChaCha
//! generator; in a training step of the CPU preset that was ~13 % of the time (perf). Here one
//! seed is drawn from the device's generator (so `Device::seed` still makes a step
//! reproducible) and the mask, already scaled by 1 / (1 − p), comes from a SplitMix64 stream.

use burn::nn::Dropout;
use burn::tensor::{Distribution, Tensor, TensorData};

/// `layer.forward(x)` with the same semantics (active only while training on an autodiff
/// device, identity for p = 0; kept elements scaled by 1 / (1 − p)) and a host-drawn mask.
pub fn dropout<const D: usize>(layer: &Dropout, x: Tensor<D>) -> Tensor<D> {
    let device = x.device();
    if !layer.training.is_enabled() || !device.is_autodiff() || layer.prob == 0.0 {
        return x;
    }
    let bits = Tensor::<1>::random([2], Distribution::Default, &device)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap_or_default();
    let seed = bits
        .iter()
        .fold(0u64, |s, b| (s << 32) | u64::from(b.to_bits()));
    let shape = x.dims();
    let mask = keep_mask(shape.iter().product(), layer.prob, seed);
    x * Tensor::<D>::from_data(TensorData::new(mask, shape), &device)
}

/// `n` mask values: 0 with probability `p`, else 1 / (1 − p); two 32-bit draws per SplitMix64
/// output.
fn keep_mask(n: usize, p: f64, seed: u64) -> Vec<f32> {
    let keep = 1.0 - p;
    let threshold = (keep * 4_294_967_296.0) as u64;
    let scale = (1.0 / keep) as f32;
    let mut state = seed;
    let mut mask = Vec::with_capacity(n + 1);
    while mask.len() < n {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        for half in [z & 0xFFFF_FFFF, z >> 32] {
            mask.push(if half < threshold { scale } else { 0.0 });
        }
    }
    mask.truncate(n);
    mask
}

#[cfg(test)]
mod tests {
    use super::keep_mask;

    #[test]
    fn the_mask_drops_the_asked_fraction_and_rescales_the_rest() {
        let m = keep_mask(200_001, 0.2, 7);
        assert_eq!(m.len(), 200_001);
        let dropped = m.iter().filter(|v| **v == 0.0).count() as f64 / m.len() as f64;
        // 200k Bernoulli(0.2) draws: standard error 0.0009.
        assert!((dropped - 0.2).abs() < 0.005, "dropped {dropped}");
        assert!(m.iter().all(|v| *v == 0.0 || *v == 1.25));
        // The expectation of the masked input is the input.
        let mean = m.iter().map(|v| f64::from(*v)).sum::<f64>() / m.len() as f64;
        assert!((mean - 1.0).abs() < 0.01, "mean {mean}");
        assert_eq!(keep_mask(10, 0.2, 7), keep_mask(10, 0.2, 7));
        assert_ne!(keep_mask(64, 0.2, 7), keep_mask(64, 0.2, 8));
    }
}
