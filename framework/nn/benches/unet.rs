//! The CPU-preset U-Net on the `flex` backend: one forward and a 10-step DDIM sampling run,
//! both at batch 20 (SKIL's test-time ensemble).
//!
//! `CARGO_TARGET_DIR=… cargo bench -p skil-nn --bench unet`. Preset: down_dims [64, 128],
//! kernel 5, step embedding 64, horizon 16, action dim 7, global condition 2·128 + 8 = 264
//! (two observation frames of the 128-wide keypoint embedding plus an 8-D robot state). The
//! weights are random (timing does not depend on them). burn-flex runs on rayon's global pool:
//! set `RAYON_NUM_THREADS` to pin the thread count.

use burn::tensor::{Device, Distribution, Tensor};
use criterion::{Criterion, criterion_group, criterion_main};
use skil_nn::{ConditionalUnet1DConfig, DdpmScheduleConfig};

const BATCH: usize = 20;
const HORIZON: usize = 16;
const ACTION: usize = 7;
const COND: usize = 2 * 128 + 8;

fn unet(c: &mut Criterion) {
    let device = Device::flex();
    let model = ConditionalUnet1DConfig::cpu(ACTION, COND)
        .init(&device)
        .expect("init");
    let sample = Tensor::<3>::random(
        [BATCH, HORIZON, ACTION],
        Distribution::Normal(0.0, 1.0),
        &device,
    );
    let cond = Tensor::<2>::random([BATCH, COND], Distribution::Normal(0.0, 1.0), &device);
    let t = Tensor::<1>::full([BATCH], 50.0, &device);
    let sampler = DdpmScheduleConfig::new()
        .init()
        .and_then(|s| s.ddim(10))
        .expect("sampler");
    let threads = rayon_threads();
    let mut group = c.benchmark_group(format!(
        "unet_cpu_preset/b{BATCH}_h{HORIZON}/threads={threads}"
    ));
    group.sample_size(30);
    group.bench_function("forward", |b| {
        b.iter(|| {
            let out = model
                .forward(sample.clone(), t.clone(), Some(cond.clone()))
                .expect("forward");
            out.try_into_vec_as::<f32>().expect("read")
        })
    });
    group.bench_function("ddim_10_steps", |b| {
        b.iter(|| {
            let out = sampler
                .sample(sample.clone(), |x, t| {
                    model.forward(x, t, Some(cond.clone()))
                })
                .expect("sample");
            out.try_into_vec_as::<f32>().expect("read")
        })
    });
    group.finish();
}

fn rayon_threads() -> usize {
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

criterion_group!(benches, unet);
criterion_main!(benches);
