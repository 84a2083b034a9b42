//! `collect`: datasets are reproducible, reload exactly, and expert failures name their phase.

mod common;

use std::path::Path;

use common::{registry, task_path};
use skil_core::plugin::{EpisodeSetup, Split};
use skil_core::spec::TaskSpec;
use skil_dataset::Dataset;
use skil_sim::{CollectOptions, SimRun, collect, run_expert_episode};

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (
                p.file_name().unwrap().to_string_lossy().to_string(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn same_spec_and_seed_give_byte_identical_datasets_that_reload() {
    let spec = TaskSpec::load(&task_path("metaworld/button_press.toml")).unwrap();
    let options = CollectOptions {
        episodes: 2,
        seed: 5,
        ..CollectOptions::default()
    };
    let dirs = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    let mut summaries = Vec::new();
    for d in &dirs {
        let mut task = SimRun::from_spec(&spec, &registry()).unwrap();
        summaries.push(collect(&spec, &mut task, d.path(), &options, |_, _, _| {}).unwrap());
    }
    assert_eq!(summaries[0].written, 2);
    assert_eq!(files(dirs[0].path()), files(dirs[1].path()));

    // The dataset reloads with the recorded frames, states, actions and labels.
    let data = Dataset::open(dirs[0].path()).unwrap();
    assert_eq!(data.len(), 2);
    let meta = &data.meta().episodes[0];
    assert_eq!((meta.seed, meta.success), (Some(5), Some(true)));
    let ep = data.load_episode(0).unwrap();
    assert_eq!(ep.frames(), meta.frames);
    assert_eq!(ep.action_dim(), Some(4));
    let f = data.camera_frame(0, &ep, 0, 1.0 / 80.0).unwrap();
    let ids = f.labels.as_ref().unwrap().ids_of("button_box").unwrap();
    let seg = f.segmentation.as_ref().unwrap();
    assert!(seg.as_slice().iter().any(|id| ids.contains(id)));

    // A non-empty folder is refused unless asked.
    let mut task = SimRun::from_spec(&spec, &registry()).unwrap();
    let err = collect(&spec, &mut task, dirs[0].path(), &options, |_, _, _| {}).unwrap_err();
    assert!(err.to_string().contains("not empty"), "{err}");
}

#[test]
fn an_unreachable_expert_target_fails_naming_the_phase() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(task_path("real/pick_mouse.toml"))
        .unwrap()
        .replace(
            "move_to = { frame = \"mouse\", offset = [0.0, 0.0, 0.10] }",
            "move_to = { frame = \"mouse\", offset = [0.0, 0.0, 1.50] }",
        )
        .replace("../base/", &format!("{}/", task_path("base").display()));
    let path = dir.path().join("far.toml");
    std::fs::write(&path, text).unwrap();
    let spec = TaskSpec::load(&path).unwrap();
    let mut task = SimRun::from_spec(&spec, &registry()).unwrap();
    let setup = EpisodeSetup {
        seed: 0,
        split: Split::Train,
        situation: 0,
        instance: None,
    };
    let ep = run_expert_episode(&mut task, &setup, false).unwrap();
    assert!(!ep.success);
    let reason = ep.failure.unwrap();
    assert!(
        reason.contains("phase `above mouse`") && reason.contains("did not reach"),
        "{reason}"
    );
}

#[test]
fn an_expert_episode_ends_in_success_through_the_runtime() {
    let spec = TaskSpec::load(&task_path("metaworld/button_press.toml")).unwrap();
    let mut run = SimRun::from_spec(&spec, &registry()).unwrap();
    assert!(run.has_expert());
    let setup = EpisodeSetup {
        seed: 3,
        split: Split::Train,
        situation: 0,
        instance: None,
    };
    run.reset(&setup).unwrap();
    // Ticks of the runtime alone, with the expert as its policy: the Evaluate set ends the
    // episode when the success predicate holds.
    let end = loop {
        if let Some(end) = run.runtime_mut().tick() {
            break end;
        }
    };
    assert_eq!(end, skil_runtime::EpisodeEnd::Success);
    assert!(run.runtime().steps() < u64::from(run.max_steps()));
    assert!(run.runtime().last_action().is_some());
}
