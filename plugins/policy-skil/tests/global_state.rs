//! Training depends on no process-wide state: other code drawing from burn's device generator
//! while a trainer runs (another trainer, a test on another thread) changes none of its results.
//!
//! Its own test binary: the drawing thread would disturb the seeded initialisations of the
//! other tests of this crate, which burn draws from that generator.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use burn::tensor::{Device, Distribution, Tensor};
use skil_nn::params::NamedTensors;
use skil_policy_skil::{
    Checkpoint, LAST_CHECKPOINT, Progress, SkilPolicyConfig, TrainEpisode, TrainOptions,
    TrainReport, TrainSettings, train,
};

const N: usize = 4;
const T: usize = 12;

fn config() -> SkilPolicyConfig {
    SkilPolicyConfig::cpu(N, 2, 2)
        .with_horizons(2, 4, 2)
        .with_d_model(16)
        .with_n_heads(2)
        .with_d_ff(32)
        .with_fusion_hidden(32)
        .with_cond_dim(16)
        .with_down_dims(vec![8, 16])
        .with_diffusion_step_embed_dim(8)
}

/// Episode `k`: the robot moves half-way to a target that keypoint 0 marks.
fn episode(k: usize) -> TrainEpisode {
    let target = [0.1 * k as f32 - 0.2, 0.3 - 0.05 * k as f32];
    let mut state = [0.0f32; 2];
    let (mut desc, mut states, mut actions) = (Vec::new(), Vec::new(), Vec::new());
    for t in 0..T {
        for i in 0..N {
            for j in 0..N {
                desc.push(if i == j { 0.9 } else { 0.1 } + 0.01 * ((i + j + t) % 3) as f32);
            }
            let p = if i == 0 {
                target
            } else {
                [0.1 * i as f32, -0.1]
            };
            desc.extend_from_slice(&[p[0], p[1], 0.05]);
        }
        let a = [0.5 * (target[0] - state[0]), 0.5 * (target[1] - state[1])];
        states.extend_from_slice(&state);
        actions.extend_from_slice(&a);
        state = [state[0] + a[0], state[1] + a[1]];
    }
    TrainEpisode::new(format!("episode_{k:05}"), N, 2, 2, desc, states, actions).expect("episode")
}

fn settings() -> TrainSettings {
    TrainSettings {
        epochs: 100,
        batch_size: 8,
        lr: 3e-3,
        weight_decay: 1e-6,
        warmup_steps: 2,
        validation_fraction: 0.2,
        checkpoint_every: 4,
        validate_every: 4,
        seed: 11,
        max_steps: Some(12),
    }
}

fn run(dir: &std::path::Path, progress: Option<&mut dyn FnMut(&Progress)>) -> TrainReport {
    let episodes: Vec<TrainEpisode> = (0..5).map(episode).collect();
    let mut options = TrainOptions::new(dir);
    options.progress = progress;
    options.loss_curve = false;
    train(&config(), &settings(), &episodes, options).expect("train")
}

fn weights(dir: &std::path::Path) -> (NamedTensors, NamedTensors) {
    let c = Checkpoint::read(dir.join(LAST_CHECKPOINT)).expect("checkpoint");
    (c.model.expect("model weights"), c.ema)
}

#[test]
fn another_thread_drawing_from_the_device_generator_changes_no_result() {
    let alone_dir = tempfile::tempdir().expect("tempdir");
    let alone = run(alone_dir.path(), None);

    // The other code starts once the network is initialised (burn's initialisers draw from the
    // device generator, under the crate's lock) and draws until the run ends.
    let stop = Arc::new(AtomicBool::new(false));
    let draws = Arc::new(AtomicUsize::new(0));
    let mut drawer = None;
    let mut start = |_: &Progress| {
        if drawer.is_none() {
            let (stopped, count) = (stop.clone(), draws.clone());
            drawer = Some(std::thread::spawn(move || {
                let device = Device::flex().autodiff();
                while !stopped.load(Ordering::Relaxed) {
                    let t = Tensor::<1>::random([16], Distribution::Default, &device);
                    std::hint::black_box(t.into_data());
                    count.fetch_add(1, Ordering::Relaxed);
                }
            }));
            // Let it get going before the next step.
            while draws.load(Ordering::Relaxed) == 0 {
                std::thread::yield_now();
            }
        }
    };
    let busy_dir = tempfile::tempdir().expect("tempdir");
    let busy = run(busy_dir.path(), Some(&mut start));
    stop.store(true, Ordering::Relaxed);
    drawer.expect("the drawer started").join().expect("drawer");
    assert!(draws.load(Ordering::Relaxed) > 0);

    assert_eq!(alone.steps, 12);
    assert_eq!(busy.steps, alone.steps);
    let losses = |r: &TrainReport| r.history.iter().map(|h| h.train_loss).collect::<Vec<_>>();
    assert_eq!(losses(&busy), losses(&alone), "training losses differ");
    assert_eq!(
        weights(busy_dir.path()),
        weights(alone_dir.path()),
        "the weights differ"
    );
}
