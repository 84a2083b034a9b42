//! SKIL policy: inference of one chunk of the CPU preset (DDIM 10 steps) for batch 1 and the
//! 20-sample ensemble (on one thread and split over the cores), and one training step of the
//! CPU preset at batch 64 and of the paper preset at batch 256, each also as two half-batches
//! on two threads.
//!
//! `cargo bench -p skil-policy-skil --bench inference` (set `RAYON_NUM_THREADS` to pin threads,
//! `SKIL_BENCH_KEYPOINTS` for another keypoint count N than 20).

use std::hint::black_box;

use burn::optim::GradientsParams;
use burn::tensor::{Bool, Device, Distribution, Tensor};
use criterion::{Criterion, criterion_group, criterion_main};
use skil_core::types::{DescriptorFrame, ObsFrame};
use skil_nn::MinMaxNormalizer;
use skil_nn::parallel::{batch_parts, parallel_gradients};
use skil_nn::{DropoutStream, Ema, OptimizerConfig};
use skil_policy_skil::{Checkpoint, PolicyNormalizer, SkilModel, SkilPolicy, SkilPolicyConfig};

/// Keypoints N: `SKIL_BENCH_KEYPOINTS`, default 20 (the specs' count).
fn keypoints() -> usize {
    std::env::var("SKIL_BENCH_KEYPOINTS")
        .ok()
        .and_then(|n| n.parse().ok())
        .unwrap_or(20)
}

const S: usize = 9;
const A: usize = 4;

fn config() -> SkilPolicyConfig {
    // The paper's simulation horizons: T_o 2, T_p 4, T_a 2.
    SkilPolicyConfig::cpu(keypoints(), S, A).with_horizons(2, 4, 2)
}

fn normalizer() -> PolicyNormalizer {
    let lim = |d: usize| MinMaxNormalizer::from_limits(vec![-1.0; d], vec![1.0; d]);
    PolicyNormalizer {
        state: lim(S),
        action: lim(A),
        position: Some(lim(3)),
        absolute_action: None,
    }
}

fn frames() -> Vec<ObsFrame> {
    let n = keypoints();
    (0..2)
        .map(|t| ObsFrame {
            descriptors: Some(
                DescriptorFrame::from_raw(
                    n,
                    (0..n * (n + 3))
                        .map(|i| ((i * 7 + t) % 13) as f32 / 13.0)
                        .collect(),
                )
                .expect("descriptors"),
            ),
            robot_state: vec![0.1; S],
            stamp: t as f64,
            camera: None,
        })
        .collect()
}

fn bench_inference(c: &mut Criterion) {
    // The allocator as the `skil` binary sets it up (`skil_nn::allocator`).
    skil_nn::allocator::keep_freed_tensor_buffers();
    let cfg = config();
    let model = SkilModel::init(&cfg, &Device::flex(), 0).expect("init");
    let ckpt = Checkpoint::from_model(&model, &cfg, &normalizer(), None).expect("ckpt");
    let frames = frames();
    let refs: Vec<&ObsFrame> = frames.iter().collect();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    // The ensemble on one thread and split over the cores (the policy's default).
    for (ensemble, threads) in [(1usize, 1usize), (20, 1), (20, cores)] {
        let mut policy = SkilPolicy::from_checkpoint(&ckpt)
            .expect("policy")
            .with_ensemble(ensemble)
            .expect("ensemble")
            .with_threads(threads);
        c.bench_function(
            &format!("cpu preset inference, ensemble {ensemble}, DDIM 10, {threads} threads"),
            |b| b.iter(|| black_box(policy.predict(&refs).expect("predict"))),
        );
    }
}

fn bench_train_step(c: &mut Criterion) {
    // The allocator as the `skil` binary sets it up (`skil_nn::allocator`).
    skil_nn::allocator::keep_freed_tensor_buffers();
    train_steps(c, "cpu preset", config(), 64, 100, true);
    // The paper's widths (encoder 128, U-Net [256, 512, 1024]) at the paper's batch; a step
    // takes about two seconds, so ten samples.
    let paper = SkilPolicyConfig::paper(keypoints(), S, A).with_horizons(2, 4, 2);
    train_steps(c, "paper preset", paper, 256, 10, false);
}

/// A random training batch of `b` samples for `cfg`: descriptors, states, clean actions, noise
/// and diffusion steps.
struct Batch {
    desc: Tensor<4>,
    state: Tensor<3>,
    actions: Tensor<3>,
    noise: Tensor<3>,
    steps: Vec<usize>,
}

impl Batch {
    fn random(cfg: &SkilPolicyConfig, b: usize, device: &Device) -> Self {
        let n = cfg.num_keypoints;
        let uniform = Distribution::Uniform(-1.0, 1.0);
        Self {
            desc: Tensor::<4>::random([b, 2, n, n + 3], uniform, device),
            state: Tensor::<3>::random([b, 2, S], uniform, device),
            actions: Tensor::<3>::random([b, 4, A], uniform, device),
            noise: Tensor::<3>::random([b, 4, A], Distribution::Normal(0.0, 1.0), device),
            steps: (0..b).map(|i| (i * 37) % 100).collect(),
        }
    }
}

/// One AdamW training step of `cfg` at batch `b`, timed over `samples` samples, whole and as two
/// half-batches on two threads (as `skil train` runs it on two cores); with `variants` also with
/// token dropout, the loss read back and the EMA update.
fn train_steps(
    c: &mut Criterion,
    preset: &str,
    cfg: SkilPolicyConfig,
    b: usize,
    samples: usize,
    variants: bool,
) {
    let device = Device::flex().autodiff();
    let schedule = cfg.schedule_config().init().expect("schedule");
    let mut model = SkilModel::init(&cfg, &device, 0).expect("init");
    let mut optim = OptimizerConfig::new().init();
    let Batch {
        desc,
        state,
        actions,
        noise,
        steps,
    } = Batch::random(&cfg, b, &device);
    // One AdamW step; `read_loss` reads the loss back first, as `skil train` does for its
    // progress bar.
    let mut step = |model: &mut SkilModel, keep: Option<Tensor<2, Bool>>, read_loss: bool| {
        let loss = model
            .loss(
                &schedule,
                desc.clone(),
                state.clone(),
                keep,
                actions.clone(),
                noise.clone(),
                &steps,
                Some(&mut DropoutStream::new(0)),
            )
            .expect("loss");
        if read_loss {
            black_box(loss.clone().into_scalar::<f32>());
        }
        let grads = GradientsParams::from_grads(loss.backward(), &*model);
        *model = optim.step(1e-4, model.clone(), grads);
    };
    let mut group = c.benchmark_group(format!("{preset} training step"));
    group.sample_size(samples);
    group.bench_function(format!("batch {b}"), |bench| {
        bench.iter(|| step(&mut model, None, false))
    });
    if variants {
        let keep = Tensor::<2>::random(
            [b * 2, cfg.num_keypoints],
            Distribution::Uniform(0.0, 1.0),
            &device,
        )
        .greater_elem(0.2);
        let mut ema = Ema::new(model.clone());
        group.bench_function(format!("batch {b}, dropout + EMA"), |bench| {
            bench.iter(|| {
                step(&mut model, Some(keep.clone()), true);
                ema.update(&model).expect("ema");
            })
        });
    }
    // The step as `skil train` runs it on two cores: the batch in two parts, one thread and
    // model copy each (`skil_nn::parallel`), dropout masks drawn for the whole batch.
    {
        let parts = batch_parts(b, 2);
        group.bench_function(format!("batch {b}, two halves on two threads"), |bench| {
            bench.iter(|| {
                let (grads, loss) = parallel_gradients(
                    &model,
                    &device,
                    b,
                    &parts,
                    |m: &SkilModel, r: std::ops::Range<usize>| {
                        let (lo, len) = (r.start, r.len());
                        let mut stream = DropoutStream::rows(0, lo, len, b)?;
                        m.loss(
                            &schedule,
                            desc.clone().narrow(0, lo, len),
                            state.clone().narrow(0, lo, len),
                            None,
                            actions.clone().narrow(0, lo, len),
                            noise.clone().narrow(0, lo, len),
                            &steps[r],
                            Some(&mut stream),
                        )
                    },
                )
                .expect("gradients");
                black_box(loss);
                model = optim.step(1e-4, model.clone(), grads);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_inference, bench_train_step);
criterion_main!(benches);
