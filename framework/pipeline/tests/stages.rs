//! The stages through the library API, as a Rust program calls them: collect a couple of
//! episodes into a temporary folder, refuse to replace them unless told to, and name what is
//! wrong with a policy that cannot be trained.

use std::path::{Path, PathBuf};

use skil_core::plugin::Registry;
use skil_dataset::Dataset;
use skil_pipeline::{
    CollectOptions, Pipeline, TrainOptions, TrainableRegistry, collect, outputs, train,
};

/// The repository root (task specs are named relative to it).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// button_press without `[features]`, `[keypoints]` and `[policy]` (whose plugins this test
/// does not register), in `dir`.
fn expert_only_spec(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(root().join("tasks/metaworld/button_press.toml"))
        .expect("button_press.toml");
    let (head, rest) = text.split_once("[features]").expect("[features]");
    let (_, tail) = rest.split_once("[safety]").expect("[safety]");
    let spec = dir.join("button_press.toml");
    std::fs::write(&spec, format!("{head}[safety]{tail}")).expect("write spec");
    spec
}

/// The simulator and the Sawyer: all an expert-only spec needs.
fn pipeline() -> Pipeline {
    let registry = Registry::new();
    skil_robot_sawyer_sim::register(&registry).expect("sawyer");
    skil_sim::register(&registry).expect("sim");
    Pipeline::new(registry, TrainableRegistry::new())
}

#[test]
fn collect_writes_episodes_and_refuses_to_replace_them_unless_told() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = expert_only_spec(dir.path());
    let out = dir.path().join("data");
    let pipeline = pipeline();

    let report = collect(&pipeline, &CollectOptions::new(&spec, &out).episodes(2))
        .expect("collect through the library");
    assert_eq!(report.task, "button_press");
    assert_eq!(report.written, 2);
    assert!(report.successes >= 2 && report.attempts >= report.successes);
    assert!(report.frames > 0 && report.bytes > 0);
    let data = Dataset::open(&out).expect("a dataset");
    assert_eq!(data.len(), 2);
    assert_eq!(data.meta().total_frames(), report.frames);

    // A second run into the same folder is refused, naming the folder, and changes nothing.
    let before = std::fs::read(out.join("meta.json")).expect("meta.json");
    let err = collect(&pipeline, &CollectOptions::new(&spec, &out).episodes(1))
        .expect_err("a non-empty folder is refused");
    let msg = format!("{err:#}");
    assert!(msg.contains(&out.display().to_string()), "{msg}");
    assert_eq!(std::fs::read(out.join("meta.json")).expect("meta"), before);

    // With overwrite it is replaced.
    let again = collect(
        &pipeline,
        &CollectOptions::new(&spec, &out).episodes(1).overwrite(true),
    )
    .expect("overwrite");
    assert_eq!(again.written, 1);
    assert_eq!(Dataset::open(&out).expect("dataset").len(), 1);
}

#[test]
fn train_names_a_spec_without_a_trainable_policy() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = expert_only_spec(dir.path());
    let err = train(&pipeline(), &TrainOptions::new(&spec, dir.path()))
        .expect_err("no [policy] to train");
    assert!(
        format!("{err:#}").contains("no [policy] section"),
        "{err:#}"
    );
}

#[test]
fn refuse_existing_names_the_file_and_the_way_on() {
    let dir = tempfile::tempdir().expect("tempdir");
    let there = dir.path().join("best.safetensors");
    let missing = dir.path().join("last.safetensors");
    outputs::refuse_existing(std::slice::from_ref(&missing), "--overwrite").expect("none exists");
    std::fs::write(&there, b"x").expect("write");
    let err = outputs::refuse_existing(
        &[missing.clone(), there.clone()],
        "--overwrite to replace it",
    )
    .expect_err("one exists");
    let msg = err.to_string();
    assert!(
        msg.contains(&there.display().to_string()) && msg.contains("--overwrite to replace it"),
        "{msg}"
    );
    outputs::remove_existing(&[missing, there.clone()]).expect("remove");
    assert!(!there.exists());
}

#[test]
fn a_policy_plugin_that_is_not_trainable_is_named_with_the_trainable_ones() {
    let spec = skil_core::spec::TaskSpec::load(&root().join("tasks/metaworld/button_press.toml"))
        .expect("spec");
    let err = TrainableRegistry::new()
        .for_spec(&spec)
        .err()
        .expect("`skil` is not registered here");
    let msg = err.to_string();
    assert!(
        msg.contains("button_press.toml") && msg.contains("[policy] plugin `skil`"),
        "{msg}"
    );
}

#[test]
fn dataset_needs_combine_as_a_set() {
    use skil_pipeline::DatasetNeeds as N;
    let skil = N::DESCRIPTORS | N::TRAJECTORIES;
    assert!(skil.contains(N::DESCRIPTORS) && skil.contains(N::TRAJECTORIES));
    assert!(!skil.contains(N::IMAGES) && !skil.contains(N::DESCRIPTORS | N::POINT_CLOUDS));
    assert!(N::TRAJECTORIES.contains(N::NONE));
    assert!(!N::TRAJECTORIES.contains(N::DESCRIPTORS));
}
