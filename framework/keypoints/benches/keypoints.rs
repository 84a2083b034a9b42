//! Matching + descriptors for one 224×224 frame, N = 20 keypoints, D = 384 (ViT-S/14: a 16×16
//! patch grid), against the literal full-upsample formulation.
//!
//! `cargo bench -p skil-keypoints --bench keypoints`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Point3, Vector3};
use skil_core::plugin::BackboneId;
use skil_core::rng::SplitMix64;
use skil_core::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, FeatureMap, Pixel, RgbImage,
};
use skil_keypoints::{DepthConfig, Describer, Matcher, Reference, naive};

const SIZE: u32 = 224;
const GRID: usize = 16;
const DIM: usize = 384;
const N: usize = 20;

fn inputs() -> (FeatureMap, Reference, CameraFrame, BackboneId) {
    // Seeded, so the inputs are the same on every run.
    let mut rng = SplitMix64::new(1);
    let common: Vec<f32> = (0..DIM).map(|_| rng.signed_f32()).collect();
    let data = (0..GRID * GRID)
        .flat_map(|_| {
            common
                .iter()
                .map(|&c| 0.7 * c + rng.signed_f32())
                .collect::<Vec<_>>()
        })
        .collect();
    let map = FeatureMap::new(GRID, GRID, DIM, 14, (SIZE, SIZE), data).expect("feature map");
    let id = BackboneId {
        model: "bench".into(),
        weights: "0".into(),
    };
    let pixels = (0..N)
        .map(|_| {
            Pixel::new(
                (rng.next_u64() % SIZE as u64) as u32,
                (rng.next_u64() % SIZE as u64) as u32,
            )
        })
        .collect();
    let reference = Reference::from_feature_map(&map, pixels, id.clone(), "bench").expect("ref");
    // A table 0.8 m away with a 2 % sprinkling of depth holes.
    let depth = (0..SIZE * SIZE)
        .map(|_| {
            if rng.next_u64().is_multiple_of(50) {
                0.0
            } else {
                0.8
            }
        })
        .collect();
    let frame = CameraFrame {
        rgb: RgbImage::filled(SIZE, SIZE, 0),
        depth: DepthImage::from_raw(SIZE, SIZE, depth).expect("depth"),
        segmentation: None,
        labels: None,
        segment_poses: None,
        intrinsics: CameraIntrinsics::from_fov_y(SIZE, SIZE, 60.0),
        extrinsics: CameraExtrinsics::look_at(
            Point3::new(0.0, -0.6, 0.6),
            Point3::origin(),
            Vector3::z(),
        )
        .expect("camera pose"),
        stamp: 0.0,
    };
    (map, reference, frame, id)
}

fn bench(c: &mut Criterion) {
    let (map, reference, frame, id) = inputs();
    let mut matcher = Matcher::new();
    let mut describer = Describer::new(DepthConfig::default());

    // The shortcut must agree with the paper's formulation on these very inputs.
    let fast = matcher.match_features(&map, &id, &reference).expect("fast");
    let slow = naive::match_naive(&map, &id, &reference).expect("naive");
    assert_eq!(
        fast.pixels(),
        slow.pixels(),
        "fast and naive matches differ"
    );

    c.bench_function("keypoints/match+describe 224x224 N=20 D=384", |b| {
        b.iter(|| {
            let m = matcher
                .match_features(black_box(&map), &id, &reference)
                .expect("match");
            describer.describe(black_box(&frame), &m).expect("describe")
        })
    });

    let mut group = c.benchmark_group("keypoints-naive");
    group.sample_size(10);
    group.bench_function("full upsample + cosine map 224x224 N=20 D=384", |b| {
        b.iter(|| naive::match_naive(black_box(&map), &id, &reference).expect("naive"))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
