//! What a killed training run leaves in its output folder: partial checkpoint temporaries, which
//! the next run removes (those of live writers excepted) and never reads.

use skil_policy_skil::{
    BEST_CHECKPOINT, Checkpoint, LAST_CHECKPOINT, METRICS, SkilPolicyConfig, TrainEpisode,
    TrainOptions, TrainSettings, train,
};

const N: usize = 3;

fn tiny_config() -> SkilPolicyConfig {
    SkilPolicyConfig::cpu(N, 2, 2)
        .with_horizons(2, 4, 2)
        .with_d_model(16)
        .with_n_heads(2)
        .with_d_ff(32)
        .with_fusion_hidden(32)
        .with_cond_dim(16)
        .with_down_dims(vec![8, 16])
        .with_diffusion_step_embed_dim(8)
        .with_ensemble(2)
}

fn episode(index: usize) -> TrainEpisode {
    let frames = 10;
    let desc = (0..frames * N * (N + 3))
        .map(|i| ((i * 7 + index) % 11) as f32 * 0.1)
        .collect();
    let states = (0..frames * 2).map(|i| i as f32 * 0.01).collect();
    let actions = (0..frames * 2).map(|i| -(i as f32) * 0.01).collect();
    TrainEpisode::new(
        format!("episode_{index:05}"),
        N,
        2,
        2,
        desc,
        states,
        actions,
    )
    .expect("episode")
}

fn settings() -> TrainSettings {
    TrainSettings {
        epochs: 100,
        batch_size: 4,
        lr: 1e-3,
        weight_decay: 0.0,
        warmup_steps: 1,
        validation_fraction: 0.5,
        checkpoint_every: 2,
        validate_every: 2,
        seed: 3,
        max_steps: Some(4),
    }
}

fn dead_pid() -> u32 {
    skil_dataset::unheld_pid()
}

fn names(dir: &std::path::Path) -> Vec<String> {
    let mut n: Vec<String> = std::fs::read_dir(dir)
        .expect("read_dir")
        .map(|e| e.expect("entry").file_name().into_string().expect("utf-8"))
        .collect();
    n.sort();
    n
}

#[test]
fn training_removes_the_partial_checkpoints_of_a_killed_run() {
    let eps: Vec<TrainEpisode> = (0..4).map(episode).collect();
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let mut first = TrainOptions::new(d);
    first.stop_after = Some(2);
    first.loss_curve = false;
    train(&tiny_config(), &settings(), &eps, first).expect("first part");

    // The run was then killed while writing both checkpoints; another live process (pid 1 always
    // runs) is writing a third file into the folder.
    let dead = dead_pid();
    let partial_best = d.join(format!(".{BEST_CHECKPOINT}.tmp-{dead}"));
    let partial_last = d.join(format!(".{LAST_CHECKPOINT}.tmp-{dead}"));
    let live = d.join(".notes.txt.tmp-1");
    for p in [&partial_best, &partial_last, &live] {
        std::fs::write(p, b"partial").expect("write");
    }

    let mut second = TrainOptions::new(d);
    second.resume = true;
    second.loss_curve = false;
    let report = train(&tiny_config(), &settings(), &eps, second).expect("resume");
    assert_eq!(report.steps, 4);
    assert_eq!(
        names(d),
        [
            ".notes.txt.tmp-1",
            BEST_CHECKPOINT,
            LAST_CHECKPOINT,
            METRICS
        ]
    );
    assert_eq!(
        Checkpoint::read(d.join(LAST_CHECKPOINT))
            .expect("last")
            .meta
            .step,
        4
    );
}
