//! The SKIL policy on a wgpu device: it trains there, and a checkpoint's actions there equal
//! the CPU's (same host-drawn noise, same weights) to float tolerance. Built with
//! `--features wgpu`; on a machine without a GPU, wgpu's best adapter is a software Vulkan
//! driver (Debian's `mesa-vulkan-drivers`: lavapipe), which is what CI runs it on.
#![cfg(feature = "wgpu")]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skil_core::plugin::Policy;
use skil_core::types::{DescriptorFrame, ObsFrame, ObsWindow};
use skil_nn::DeviceName;
use skil_policy_skil::{
    BEST_CHECKPOINT, Checkpoint, SkilPolicy, SkilPolicyConfig, TrainEpisode, TrainOptions,
    TrainSettings, train,
};

const N: usize = 4;
const S: usize = 2;
const A: usize = 2;
const T: usize = 12;

fn config() -> SkilPolicyConfig {
    SkilPolicyConfig::cpu(N, S, A)
        .with_horizons(2, 4, 2)
        .with_d_model(16)
        .with_n_heads(2)
        .with_d_ff(32)
        .with_fusion_hidden(32)
        .with_cond_dim(16)
        .with_down_dims(vec![16, 32])
        .with_diffusion_step_embed_dim(16)
        .with_ensemble(2)
}

fn descriptors(rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..N * (N + 3))
        .map(|_| rng.random_range(-0.5..0.5f32))
        .collect()
}

fn episode(i: usize) -> TrainEpisode {
    let mut rng = ChaCha8Rng::seed_from_u64(40 + i as u64);
    let (mut d, mut s, mut a) = (Vec::new(), Vec::new(), Vec::new());
    for t in 0..T {
        d.extend(descriptors(&mut rng));
        s.extend([t as f32 * 0.1, -(t as f32) * 0.05]);
        a.extend([rng.random_range(-0.1..0.1f32), 0.05]);
    }
    TrainEpisode::new(format!("episode_{i:05}"), N, S, A, d, s, a).expect("episode")
}

fn settings() -> TrainSettings {
    TrainSettings {
        epochs: 100,
        batch_size: 8,
        lr: 1e-3,
        weight_decay: 1e-6,
        warmup_steps: 2,
        validation_fraction: 0.25,
        checkpoint_every: 5,
        validate_every: 5,
        seed: 3,
        max_steps: Some(10),
    }
}

fn wgpu() -> burn::tensor::Device {
    DeviceName::Wgpu(None).device().expect("built with wgpu")
}

#[test]
fn trains_on_wgpu_and_its_actions_equal_the_cpus() {
    let episodes: Vec<TrainEpisode> = (0..4).map(episode).collect();
    let dir = tempfile::tempdir().expect("tempdir");
    let mut options = TrainOptions::new(dir.path());
    options.device = wgpu();
    options.loss_curve = false;
    let report = train(&config(), &settings(), &episodes, options).expect("train on wgpu");
    assert_eq!(report.steps, 10);
    assert!(report.last_loss.is_finite(), "loss {}", report.last_loss);

    let ckpt = Checkpoint::read(&dir.path().join(BEST_CHECKPOINT)).expect("checkpoint");
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut window = ObsWindow::new(2);
    for t in 0..2 {
        window.push(ObsFrame {
            descriptors: Some(DescriptorFrame::from_raw(N, descriptors(&mut rng)).expect("d")),
            robot_state: vec![0.1 * t as f32, 0.0],
            stamp: 0.1 * t as f64,
            camera: None,
        });
    }
    let act = |device| {
        let mut p = SkilPolicy::from_checkpoint_on(&ckpt, device)
            .expect("policy")
            .with_seed(5);
        p.act(&window).expect("act")
    };
    let (cpu, gpu) = (act(burn::tensor::Device::flex()), act(wgpu()));
    assert_eq!(cpu.steps(), gpu.steps());
    let mut largest = 0.0f32;
    for k in 0..cpu.steps() {
        for (x, y) in cpu.step(k).iter().zip(gpu.step(k)) {
            assert!((x - y).abs() < 1e-3, "step {k}: cpu {x}, wgpu {y}");
            largest = largest.max((x - y).abs());
        }
    }
    eprintln!(
        "wgpu: 10 training steps, last loss {:.4}; largest |action difference| to the CPU {largest:.2e}",
        report.last_loss
    );
}
