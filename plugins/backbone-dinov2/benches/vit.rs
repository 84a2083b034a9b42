//! ViT-S/14 forward on the CPU backend (`flex`), and a 1024³ matmul as the machine's yardstick.
//!
//! `cargo bench -p skil-backbone-dinov2 --bench vit`; `SKIL_BENCH_THREADS` (default 2) sets the
//! thread count, to compare with `scripts/bench_onnxruntime.py --threads N`, and
//! `SKIL_BENCH_SIZE` (default 224, a multiple of 14) the forward pass's input size. The weights
//! are random (timing does not depend on them), so the bench needs no cache.

use burn::tensor::Device;
use criterion::{Criterion, criterion_group, criterion_main};
use skil_backbone_dinov2::{DinoV2Config, DinoV2Extractor};
use skil_core::plugin::FeatureExtractor;
use skil_core::types::RgbImage;

/// The number in environment variable `name`, else `default`.
fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn threads() -> usize {
    env_usize("SKIL_BENCH_THREADS", 2)
}

fn vit_s14(c: &mut Criterion) {
    // The allocator as the `skil` binary sets it up (`skil_nn::allocator`).
    skil_nn::allocator::keep_freed_tensor_buffers();
    let device = Device::flex();
    let config = DinoV2Config::vits14();
    let model = config.init(&device);
    let threads = threads();
    let n = env_usize("SKIL_BENCH_SIZE", 224);
    let mut ex = DinoV2Extractor::from_model(
        model,
        config,
        "vits14",
        "random".into(),
        (n as u32, n as u32),
        device.clone(),
        threads,
    )
    .expect("extractor");
    let pixels: Vec<f32> = (0..3 * n * n)
        .map(|i| ((i % 97) as f32 / 48.0) - 1.0)
        .collect();
    let mut group = c.benchmark_group(format!("vit_s14_{n}/threads={threads}"));
    group.sample_size(20);
    group.bench_function("forward", |b| {
        b.iter(|| ex.patch_tokens(pixels.clone(), (n, n)).expect("forward"))
    });
    // The plugin path: a 640×480 frame, resized and normalised, to a FeatureMap.
    let frame = RgbImage::from_raw(
        640,
        480,
        (0..640 * 480 * 3).map(|i| (i % 251) as u8).collect(),
    )
    .expect("frame");
    group.bench_function("extract_640x480", |b| {
        b.iter(|| ex.extract(&frame).expect("extract"))
    });
    group.finish();
}

/// The machine's matmul rate on this backend, the yardstick for the forward pass's GFLOP/s:
/// one 1024³ product is 2.15 GFLOP.
fn matmul_peak(c: &mut Criterion) {
    use burn::tensor::{Distribution, Tensor};
    let device = Device::flex();
    let threads = threads();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let n = 1024;
    let a = Tensor::<2>::random([n, n], Distribution::Default, &device);
    let b = Tensor::<2>::random([n, n], Distribution::Default, &device);
    let mut group = c.benchmark_group(format!("matmul_1024/threads={threads}"));
    group.sample_size(20);
    group.bench_function("f32", |bench| {
        bench.iter(|| pool.install(|| a.clone().matmul(b.clone()).into_data()))
    });
    group.finish();
}

criterion_group!(benches, vit_s14, matmul_peak);
criterion_main!(benches);
