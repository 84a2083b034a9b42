//! Depth corruption for robustness tests: Gaussian noise and dropout, reproducible from a seed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Gaussian depth noise and pixel dropout (the spec's `camera.depth_noise`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthNoise {
    /// Standard deviation, metres.
    pub std: f32,
    /// Fraction of valid pixels set to 0 (no return), in [0, 1].
    pub dropout: f32,
}

impl DepthNoise {
    /// Corrupts one image row in place. The generator is seeded from `(seed, row)`, so the
    /// result does not depend on which thread renders which row.
    pub fn apply_row(&self, row: &mut [f32], seed: u64, row_index: usize) {
        let mut rng = ChaCha8Rng::seed_from_u64(
            seed ^ (row_index as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
        );
        for d in row.iter_mut() {
            if *d <= 0.0 {
                continue;
            }
            // Draw both numbers for every pixel so dropout does not shift the noise sequence.
            let drop: f32 = rng.random();
            let n = gaussian(&mut rng);
            if drop < self.dropout {
                *d = 0.0;
            } else {
                *d = (*d + self.std * n).max(1e-4);
            }
        }
    }
}

/// A standard normal draw (Box–Muller; `rand_distr` is not a dependency).
fn gaussian(rng: &mut impl Rng) -> f32 {
    let u1: f32 = rng.random_range(f32::EPSILON..1.0);
    let u2: f32 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}
