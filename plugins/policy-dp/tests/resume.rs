//! A run stopped after 5 of 12 steps and resumed ends exactly where an uninterrupted run
//! does: every random draw of a step (batch order, crops, noise, diffusion steps) comes from
//! `(seed, step)`, and the resume checkpoint carries the weights, the EMA, the optimiser
//! moments and the loss bookkeeping. The number of parts a step's batch is computed in (one
//! per core) changes the losses only by float rounding.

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
        parts: None,
    }
}

fn settings() -> TrainSettings {
    TrainSettings {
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
    }
}

#[test]
fn a_stopped_and_resumed_run_matches_an_uninterrupted_one() {
    let config = config();
    let settings = settings();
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

#[test]
fn one_part_and_two_parts_train_to_the_same_weights() {
    let config = config();
    let run = |parts: usize| {
        let dir = tempfile::tempdir().expect("dir");
        let mut opts = options(dir.path(), false, None);
        opts.parts = Some(parts);
        let report = train(&config, &settings(), episodes(&config), opts).expect("train");
        let ckpt = DpCheckpoint::read(dir.path().join(LAST_CHECKPOINT)).expect("checkpoint");
        (report.history, ckpt.model.expect("training weights"))
    };
    let (h1, w1) = run(1);
    let (h2, w2) = run(2);
    let worst = w1
        .iter()
        .flat_map(|(name, t)| t.values.iter().zip(&w2[name].values))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    // AdamW moves a parameter whose gradient is rounding noise by up to lr a step in either
    // direction, so the weights may part by that much; the losses, which a wrongly cut batch
    // would change at the first step, stay within rounding.
    let bound = settings().lr as f32 * 12.0;
    assert!(worst <= bound, "one part and two differ by {worst}");
    assert_eq!(h1.len(), h2.len());
    for (a, b) in h1.iter().zip(&h2) {
        assert!(
            (a.train_loss - b.train_loss).abs() <= 1e-4 * a.train_loss.abs().max(1.0),
            "{a:?} vs {b:?}"
        );
    }
}
