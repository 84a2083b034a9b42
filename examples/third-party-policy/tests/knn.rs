//! The third-party `knn` policy trained on a tiny collected dataset and evaluated for one
//! episode through the pipeline's library API, then through its own `skil-knn` binary
//! (`train`, `eval`), as a policy author would use them.

use std::path::{Path, PathBuf};
use std::process::Command;

use knn_policy::{CHECKPOINT, KnnCheckpoint, KnnModel};
use skil_core::plugin::Split;
use skil_pipeline::{
    BenchOptions, CollectOptions, EvalOptions, Pipeline, RunOptions, TrainOptions,
    TrainableEpisode, bench, collect, eval, run, train,
};

fn spec() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/button_press_knn.toml")
}

/// `skil`'s built-in plugins plus the `knn` policy.
fn pipeline() -> Pipeline {
    let registry = skil_cli::registry().expect("built-in plugins");
    let mut trainables = skil_cli::trainables().expect("built-in trainables");
    knn_policy::register(&registry, &mut trainables).expect("register knn");
    Pipeline::new(registry, trainables)
}

fn text(o: &std::process::Output) -> String {
    format!(
        "status {:?}\n--- stdout\n{}--- stderr\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn knn_is_trained_and_evaluated_through_the_pipeline_and_its_binary() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = dir.path().join("data");
    let pipeline = pipeline();
    collect(&pipeline, &CollectOptions::new(spec(), &data).episodes(3)).expect("collect");

    // Training fits the model, holds out one episode and writes its own checkpoint.
    let report = train(&pipeline, &TrainOptions::new(spec(), &data)).expect("train");
    assert_eq!(report.plugin, "knn");
    let best = data.join("policy").join(CHECKPOINT);
    assert_eq!(
        report.summary.best_checkpoint.as_deref(),
        Some(best.as_path())
    );
    assert_eq!(report.summary.train_episodes.len(), 2);
    assert_eq!(report.summary.val_episodes, ["episode_00002"]);
    let (val, _) = report.summary.best_val.expect("a validation loss");
    assert!(val.is_finite() && report.summary.last_loss.is_finite());
    let ckpt = KnnCheckpoint::read(&best).expect("its checkpoint");
    assert_eq!(ckpt.model.k, 3);
    assert_eq!((ckpt.model.state_dim, ckpt.model.action_dim), (8, 4));
    // The spec's training needs no backbone, so nothing was described.
    assert!(!data.join("descriptors").exists());

    // A second training without resume or overwrite is refused.
    let err = train(&pipeline, &TrainOptions::new(spec(), &data)).expect_err("refused");
    assert!(format!("{err:#}").contains("knn.json exists"), "{err:#}");

    // One evaluation episode on the test split, through the whole tick, without perception.
    let report = eval(
        &pipeline,
        &EvalOptions::new(spec(), &best)
            .episodes(1)
            .split(Split::Test)
            .max_steps(30)
            .out(dir.path().join("eval")),
    )
    .expect("eval");
    assert_eq!(report.cells.len(), 1);
    assert_eq!(report.cells[0].split, "test");
    let end = &report.episodes[0].end;
    assert!(
        ["success", "timeout", "failed"].contains(&end.as_str()),
        "episode ended with {end}"
    );
    assert!((1..=30).contains(&report.episodes[0].steps));
    assert!(dir.path().join("eval/report.json").is_file());

    // `bench` times the tick and the policy alone (one variant: a fit draws no samples).
    let mut options = BenchOptions::new(spec());
    options.checkpoint = Some(best.clone());
    options.ticks = 3;
    options.iters = 2;
    let b = bench(&pipeline, &options).expect("bench");
    assert_eq!(b.tick.count, 3);
    assert_eq!(b.inference.len(), 1);
    assert_eq!(
        (b.inference[0].samples, b.inference[0].latency.count),
        (1, 2)
    );
    assert!(skil_pipeline::bench::markdown(&b).contains("## Policy inference alone (one chunk)"));

    // The same through the example's `skil` binary.
    let bin = env!("CARGO_BIN_EXE_skil-knn");
    let spec_s = spec().display().to_string();
    let out = dir.path().join("cli-policy");
    let o = Command::new(bin)
        .args(["train", &spec_s, "--dataset"])
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("skil-knn runs");
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("trained 1 of 1 steps"),
        "{}",
        text(&o)
    );
    let o = Command::new(bin)
        .args(["eval", &spec_s, "--checkpoint"])
        .arg(out.join(CHECKPOINT))
        .args(["--episodes", "1", "--split", "test", "--max-steps", "20"])
        .output()
        .expect("skil-knn runs");
    assert!(o.status.success(), "{}", text(&o));
    assert!(out.join("eval/report.md").is_file(), "{}", text(&o));
}

#[test]
fn the_main_job_runs_every_stage_for_knn_and_skips_what_is_current() {
    let dir = tempfile::tempdir().expect("tempdir");
    let pipeline = pipeline();
    let mut options = RunOptions::new(spec());
    options.out = Some(dir.path().join("run"));
    options.demos = Some(2);
    options.eval_episodes = 1;
    options.eval_max_steps = Some(10);
    let first = run(&pipeline, &options).expect("run");
    assert!(
        first.log[0].starts_with("collect    2 demonstrations"),
        "{:?}",
        first.log
    );
    // No keypoints: no reference stage.
    assert!(first.log[1].starts_with("train "), "{:?}", first.log);
    assert!(dir.path().join("run/data/policy/knn.json").is_file());
    assert_eq!(first.eval.episodes.len(), 1);
    let second = run(&pipeline, &options).expect("run again");
    assert!(second.log[0].contains("skipped"), "{:?}", second.log);
    assert!(second.log[1].contains("skipped"), "{:?}", second.log);
}

#[test]
fn the_regressor_returns_the_chunk_of_the_nearest_demonstrated_states() {
    // Two one-dimensional episodes: the action is +1 below 0.5 and −1 above.
    let episode = |label: &str, states: Vec<f32>| {
        let actions = states
            .iter()
            .map(|s| if *s < 0.5 { 1.0 } else { -1.0 })
            .collect();
        TrainableEpisode {
            label: label.into(),
            index: 0,
            frames: states.len(),
            descriptors: None,
            states,
            actions,
            tracks: None,
            embodiment: "robot".into(),
        }
    };
    let episodes = [
        episode("a", vec![0.0, 0.1, 0.2, 0.3]),
        episode("b", vec![0.7, 0.8, 0.9, 1.0]),
    ];
    let model = KnnModel::fit(&episodes, 2, 1, 1, 1).expect("fit");
    assert_eq!(model.predict(&[0.05]).expect("predict"), [1.0]);
    assert_eq!(model.predict(&[0.95]).expect("predict"), [-1.0]);
    assert_eq!(model.mse(&episodes).expect("mse"), 0.0);
    // A state of another dimension is an error naming both.
    let err = model.predict(&[0.0, 1.0]).expect_err("two values");
    assert!(err.to_string().contains("2 values") && err.to_string().contains("fitted on 1"));
}
