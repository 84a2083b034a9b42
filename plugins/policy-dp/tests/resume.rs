//! A run stopped after 5 of 12 steps and resumed ends exactly where an uninterrupted run
//! does: every random draw of a step (batch order, crops, noise, diffusion steps) comes from
//! `(seed, step)`, and the resume checkpoint carries the weights, the EMA, the optimiser
//! moments and the loss bookkeeping.

use skil_core::types::RgbImage;
use skil_policy_dp::{
    DpCheckpoint, DpEpisode, DpPolicyConfig, DpTrainOptions, LAST_CHECKPOINT, train,
};
use skil_policy_skil::TrainSettings;

fn config() -> DpPolicyConfig {
    DpPolicyConfig::cpu(2, 2)
        .with_image_size(20)
        .with_crop_size(16)
        .with_widths(vec![8, 16])
        .with_spatial_keypoints(4)
        .with_feature_dim(8)
        .with_down_dims(vec![16, 32])
        .with_diffusion_step_embed_dim(8)
        .with_horizons(2, 4, 2)
}

fn episodes(config: &DpPolicyConfig) -> Vec<DpEpisode> {
    (0..3)
        .map(|e| {
            let frames: Vec<RgbImage> = (0..10)
                .map(|t| RgbImage::filled(20, 20, (e * 60 + t * 7) as u8))
                .collect();
            let states = (0..20).map(|i| (i + e) as f32 * 0.1).collect();
            let actions = (0..20).map(|i| ((i * 3 + e) % 7) as f32 * 0.2).collect();
            DpEpisode::new(format!("episode_{e:05}"), &frames, states, actions, config)
                .expect("episode")
        })
        .collect()
}

fn options(
    dir: &std::path::Path,
    resume: bool,
    stop_after: Option<usize>,
) -> DpTrainOptions<'static> {
    DpTrainOptions {
        out_dir: dir.to_path_buf(),
        resume,
        spec_hash: Some("h".into()),
        progress: None,
        stop_after,
        device: burn::tensor::Device::flex(),
    }
}

#[test]
fn a_stopped_and_resumed_run_matches_an_uninterrupted_one() {
    let config = config();
    let settings = TrainSettings {
        epochs: 100,
        batch_size: 4,
        lr: 1e-3,
        weight_decay: 1e-6,
        warmup_steps: 2,
        validation_fraction: 0.34,
        checkpoint_every: 4,
        validate_every: 3,
        seed: 7,
        max_steps: Some(12),
    };
    let whole = tempfile::tempdir().expect("dir");
    let a = train(
        &config,
        &settings,
        episodes(&config),
        options(whole.path(), false, None),
    )
    .expect("uninterrupted");
    assert!(!a.stopped_early && a.steps == 12);

    let split = tempfile::tempdir().expect("dir");
    let b = train(
        &config,
        &settings,
        episodes(&config),
        options(split.path(), false, Some(5)),
    )
    .expect("stopped");
    assert!(b.stopped_early && b.steps == 5);
    let c = train(
        &config,
        &settings,
        episodes(&config),
        options(split.path(), true, None),
    )
    .expect("resumed");
    assert_eq!(c.steps, 12);
    assert_eq!(a.history, c.history);
    let (x, y) = (
        DpCheckpoint::read(whole.path().join(LAST_CHECKPOINT)).expect("a"),
        DpCheckpoint::read(split.path().join(LAST_CHECKPOINT)).expect("c"),
    );
    assert_eq!(x.ema, y.ema, "EMA weights");
    assert_eq!(x.model, y.model, "training weights");
    assert_eq!(x.meta, y.meta);

    // Resuming with other settings is refused, naming the key.
    let mut other = settings.clone();
    other.lr = 2e-3;
    let err = train(
        &config,
        &other,
        episodes(&config),
        options(split.path(), true, None),
    )
    .expect_err("other settings");
    assert!(err.to_string().contains("policy.train.lr"), "{err}");
}
