//! Kernels the CPU backend runs slowly, with a faster path for `flex`.
//!
//! burn-flex evaluates `gelu` with a scalar, single-threaded `libm::erff` per element (~4.7 M
//! calls per ViT-S forward at 224²), and its softmax and fused attention spend most of their
//! time in a scalar `exp` (~0.8 M calls). On a `flex` device [`gelu`] and [`softmax_last`]
//! instead use branch-free polynomial approximations of erf and exp that the compiler
//! vectorises, in parallel over the current rayon pool, and [`attention`] is two batched
//! matmuls around [`softmax_last`]. Other devices use burn's own `gelu` and fused `attention`,
//! so the model stays backend-generic.

use burn::tensor::{DType, Device, Tensor, TensorData};
use rayon::prelude::*;

/// erf(x) for f32 by a rational approximation on [-4, 4] (odd degree-13 numerator, even
/// degree-8 denominator; the form Eigen and XLA use), ±1 beyond. Max abs error 4e-7 in f32
/// arithmetic, 6.5e-8 for the rational function itself (see the test against a numerical
/// integration).
#[inline(always)]
pub fn erf_f32(x: f32) -> f32 {
    let x = x.clamp(-4.0, 4.0);
    let x2 = x * x;
    let mut p = x2 * -2.726_142_3e-10 + 2.770_681_4e-8;
    p = x2 * p + -2.101_024e-6;
    p = x2 * p + -5.692_506_4e-5;
    p = x2 * p + -7.349_906_3e-4;
    p = x2 * p + -2.954_6e-3;
    p = x2 * p + -1.609_603_3e-2;
    p *= x;
    let mut q = x2 * -1.456_607_2e-5 + -2.133_740_6e-4;
    q = x2 * q + -1.682_827e-3;
    q = x2 * q + -7.373_329_2e-3;
    q = x2 * q + -1.426_474e-2;
    p / q
}

/// exp(x) for f32: Cody–Waite reduction `x = n·ln 2 + r`, Cephes' degree-7 polynomial for
/// e^r, `2^n` by exponent bits. Inputs are clamped to [-87, 88]; relative error ≈ 2 ulp.
#[inline(always)]
pub fn exp_f32(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    // Round x·log2(e) to the nearest integer with the 1.5·2^23 trick (vectorises without
    // SSE4.1's round instruction).
    const MAGIC: f32 = 12_582_912.0;
    let t = x * std::f32::consts::LOG2_E + MAGIC;
    let n = t - MAGIC;
    // t's low mantissa bits hold n (its ulp is 1): 2^n from integer bit operations only.
    let scale = f32::from_bits(
        (t.to_bits().wrapping_sub(MAGIC.to_bits()) as i32 + 127).wrapping_shl(23) as u32,
    );
    let r = x - n * 0.693_359_4 - n * -2.121_944_4e-4;
    let r2 = r * r;
    let mut p = r * 1.987_569_1e-4 + 1.398_199_9e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 1.666_666_5e-1;
    p = p * r + 0.5;
    let e = p * r2 + r + 1.0;
    e * scale
}

/// Compiles `$body` (an `#[inline(always)]` function) three times — AVX-512, AVX2 + FMA and the
/// baseline — and calls the best one the CPU supports.
macro_rules! multiversion {
    ($(#[$doc:meta])* fn $name:ident => $body:ident($($arg:ident: $ty:ty),*)) => {
        $(#[$doc])*
        fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f")]
                fn v4($($arg: $ty),*) {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                fn v3($($arg: $ty),*) {
                    $body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU supports AVX-512F (checked just above).
                    return unsafe { v4($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the CPU supports AVX2 and FMA (checked just above).
                    return unsafe { v3($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}

/// Lanes of the manual reductions below (independent accumulators let them vectorise).
const LANES: usize = 16;

#[inline(always)]
fn softmax_rows_body(values: &mut [f32], row: usize) {
    for r in values.chunks_exact_mut(row) {
        let mut max = [f32::NEG_INFINITY; LANES];
        let mut chunks = r.chunks_exact(LANES);
        for c in &mut chunks {
            for (m, v) in max.iter_mut().zip(c) {
                *m = m.max(*v);
            }
        }
        let max = chunks
            .remainder()
            .iter()
            .chain(&max)
            .copied()
            .fold(f32::NEG_INFINITY, f32::max);
        for v in r.iter_mut() {
            *v = exp_f32(*v - max);
        }
        let mut sum = [0.0f32; LANES];
        let mut chunks = r.chunks_exact(LANES);
        for c in &mut chunks {
            for (s, v) in sum.iter_mut().zip(c) {
                *s += *v;
            }
        }
        let sum: f32 = sum.iter().chain(chunks.remainder()).sum();
        let inv = 1.0 / sum;
        r.iter_mut().for_each(|v| *v *= inv);
    }
}

multiversion! {
    /// Softmax of each `row`-long row of `values`, in place.
    fn softmax_rows => softmax_rows_body(values: &mut [f32], row: usize)
}

#[inline(always)]
fn gelu_body(values: &mut [f32]) {
    values.iter_mut().for_each(|v| *v = gelu_f32(*v));
}

multiversion! {
    /// GELU of every value, in place.
    fn gelu_slice => gelu_body(values: &mut [f32])
}

/// Softmax along the last axis: vectorised and parallel on `flex` for f32, burn's `softmax`
/// elsewhere.
pub fn softmax_last<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    let Some(device) = fast_path(&x) else {
        return burn::tensor::activation::softmax(x, D - 1);
    };
    let shape = x.shape();
    let row = shape[D - 1];
    let mut values = host_values(x);
    let rows_per_task = (16 * 1024 / row.max(1)).max(1);
    values
        .par_chunks_mut(rows_per_task * row)
        .for_each(|chunk| softmax_rows(chunk, row));
    Tensor::from_data(TensorData::new(values, shape), &device)
}

/// Scaled dot-product attention `softmax(q·kᵀ/√d)·v` over `[B, H, T, d]` tensors: two batched
/// matmuls around [`softmax_last`] on `flex`, burn's fused `attention` elsewhere.
pub fn attention(q: Tensor<4>, k: Tensor<4>, v: Tensor<4>) -> Tensor<4> {
    if fast_path(&q).is_none() {
        let options = burn::tensor::ops::AttentionModuleOptions::default();
        return burn::tensor::module::attention(q, k, v, None, None, options);
    }
    let d = q.dims()[3];
    let scores = (q * (1.0 / (d as f64).sqrt())).matmul(k.swap_dims(2, 3));
    softmax_last(scores).matmul(v)
}

/// The device, when `x` can take the host fast path (f32 on `flex`).
fn fast_path<const D: usize>(x: &Tensor<D>) -> Option<Device> {
    let device = x.device();
    (x.dtype() == DType::F32 && device == Device::flex()).then_some(device)
}

/// The values of an f32 tensor (a move, not a copy, when flex owns them uniquely).
fn host_values<const D: usize>(x: Tensor<D>) -> Vec<f32> {
    match x.into_data().try_into_vec::<f32>() {
        Ok(v) => v,
        // Only a dtype mismatch fails here, and callers check the dtype first.
        Err(e) => unreachable!("f32 flex tensor did not convert to Vec<f32>: {e:?}"),
    }
}

/// The exact GELU `x · (1 + erf(x / √2)) / 2` of one value with [`erf_f32`].
#[inline(always)]
pub fn gelu_f32(x: f32) -> f32 {
    0.5 * x * (1.0 + erf_f32(x * std::f32::consts::FRAC_1_SQRT_2))
}

/// The exact (erf) GELU of `x`: vectorised and parallel on `flex` for f32, burn's `gelu`
/// elsewhere.
pub fn gelu<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    let Some(device) = fast_path(&x) else {
        return burn::tensor::activation::gelu(x);
    };
    let shape = x.shape();
    let mut values = host_values(x);
    values.par_chunks_mut(16 * 1024).for_each(gelu_slice);
    Tensor::from_data(TensorData::new(values, shape), &device)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// erf by Simpson's rule on its integral in f64 (error ≪ 1e-9 for |x| ≤ 6).
    fn erf_reference(x: f64) -> f64 {
        let n = 4000;
        let h = x / n as f64;
        let f = |t: f64| (-t * t).exp();
        let mut s = f(0.0) + f(x);
        for i in 1..n {
            s += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0 * 2.0 / std::f64::consts::PI.sqrt()
    }

    #[test]
    fn erf_approximation_is_accurate_to_float_precision() {
        let mut worst = 0.0f64;
        for i in -6000..=6000 {
            let x = f64::from(i as f32 / 1000.0);
            let want = erf_reference(x);
            worst = worst.max((f64::from(erf_f32(x as f32)) - want).abs());
        }
        assert!(worst < 5e-7, "max abs error {worst}");
        assert_eq!(erf_f32(0.0), 0.0);
        assert_eq!(erf_f32(-1.5), -erf_f32(1.5));
    }

    #[test]
    fn exp_approximation_is_accurate_to_a_few_ulp() {
        let mut worst = 0.0f64;
        for i in -87_000..=88_000 {
            let x = i as f32 / 1000.0;
            let want = f64::from(x).exp();
            worst = worst.max(((f64::from(exp_f32(x)) - want) / want).abs());
        }
        assert!(worst < 5e-7, "max relative error {worst}");
        assert_eq!(exp_f32(0.0), 1.0);
        assert!(exp_f32(-1000.0) >= 0.0 && exp_f32(-1000.0) < 1e-37);
    }

    #[test]
    fn flex_softmax_and_attention_match_burns() {
        use burn::tensor::Distribution;
        let device = Device::flex();
        let q = Tensor::<4>::random([2, 3, 17, 8], Distribution::Normal(0.0, 2.0), &device);
        let k = Tensor::<4>::random([2, 3, 17, 8], Distribution::Normal(0.0, 2.0), &device);
        let v = Tensor::<4>::random([2, 3, 17, 8], Distribution::Normal(0.0, 1.0), &device);
        let close = |a: Tensor<4>, b: Tensor<4>| {
            let (a, b) = (a.into_data(), b.into_data());
            let (a, b) = (
                a.try_to_vec::<f32>().unwrap(),
                b.try_to_vec::<f32>().unwrap(),
            );
            a.iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max)
        };
        let ours = softmax_last(q.clone());
        let burns = burn::tensor::activation::softmax(q.clone(), 3);
        assert!(close(ours, burns) < 1e-6);
        let options = burn::tensor::ops::AttentionModuleOptions::default();
        let fused =
            burn::tensor::module::attention(q.clone(), k.clone(), v.clone(), None, None, options);
        assert!(close(attention(q, k, v), fused) < 1e-5);
    }

    #[test]
    fn flex_gelu_matches_burns_gelu() {
        let device = Device::flex();
        let values: Vec<f32> = (0..40_000)
            .map(|i| (i as f32 - 20_000.0) / 2500.0)
            .collect();
        let x = Tensor::<2>::from_data(TensorData::new(values, [200, 200]), &device);
        let ours = gelu(x.clone()).into_data().try_into_vec::<f32>().unwrap();
        let burns = burn::tensor::activation::gelu(x)
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        let err = ours
            .iter()
            .zip(&burns)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(err < 5e-6, "max abs error {err}");
    }
}
