//! `skil collect` and `skil render` as a user runs them.

mod common;

use common::{root, skil, text};

use std::path::Path;

#[test]
fn collect_writes_a_dataset_and_refuses_to_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("button");
    let out_s = out.to_str().unwrap();
    let args = [
        "collect",
        "tasks/metaworld/button_press.toml",
        "--episodes",
        "2",
        "--seed",
        "3",
        "--out",
        out_s,
    ];
    let o = skil(&args);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("2 episodes written") && t.contains("frames") && t.contains("MB"),
        "{t}"
    );
    let data = skil_dataset::Dataset::open(&out).unwrap();
    assert_eq!(data.len(), 2);
    assert!(data.meta().episodes.iter().all(|e| e.success == Some(true)));

    let o = skil(&args);
    assert!(!o.status.success());
    assert!(text(&o).contains("not empty"), "{}", text(&o));
    let mut again = args.to_vec();
    again.push("--overwrite");
    let o = skil(&again);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn render_writes_the_first_frame_and_an_episode_gif() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let o = skil(&[
        "render",
        "tasks/metaworld/button_press.toml",
        "--seed",
        "1",
        "--episode",
        "--out",
        out,
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("success"), "{}", text(&o));
    for f in ["rgb.png", "depth.png", "seg.png", "episode.gif"] {
        let p = Path::new(out).join(f);
        assert!(
            std::fs::metadata(&p)
                .map(|m| m.len() > 100)
                .unwrap_or(false),
            "{}",
            p.display()
        );
    }
    let rgb = image::open(Path::new(out).join("rgb.png")).unwrap();
    assert_eq!((rgb.width(), rgb.height()), (128, 128));
}

#[test]
fn a_spec_without_an_expert_cannot_be_collected() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("no_expert.toml");
    let base = root().join("tasks/base/franka_table.toml");
    std::fs::write(
        &spec,
        format!(
            "extends = \"{}\"\n[[scene.objects]]\nname = \"mouse\"\ncategory = \"mouse\"\ntrain_instances = [0]\n",
            base.display()
        ),
    )
    .unwrap();
    let o = skil(&[
        "collect",
        spec.to_str().unwrap(),
        "--out",
        dir.path().join("out").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(text(&o).contains("no [[expert.phase]]"), "{}", text(&o));
}

/// One control path: the expert `skil collect` records and the same expert run by `skil eval
/// --expert` as the runtime's policy execute the same action from the same state and camera
/// frame at every tick.
#[test]
fn collected_and_evaluated_expert_episodes_are_identical_tick_by_tick() {
    let dir = tempfile::tempdir().unwrap();
    let demos = dir.path().join("demos");
    let o = skil(&[
        "collect",
        "tasks/metaworld/button_press.toml",
        "--episodes",
        "1",
        "--seed",
        "3",
        "--out",
        demos.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let demos = skil_dataset::Dataset::open(&demos).unwrap();
    let seed = demos.meta().episodes[0].seed.unwrap().to_string();

    let rollouts = dir.path().join("rollouts");
    let report = dir.path().join("report");
    let o = skil(&[
        "eval",
        "tasks/metaworld/button_press.toml",
        "--expert",
        "--split",
        "train",
        "--episodes",
        "1",
        "--seed",
        &seed,
        "--record",
        rollouts.to_str().unwrap(),
        "--out",
        report.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("1/1 = 100 %"), "{}", text(&o));
    let rollouts = skil_dataset::Dataset::open(&rollouts).unwrap();

    let (a, b) = (
        demos.load_episode(0).unwrap(),
        rollouts.load_episode(0).unwrap(),
    );
    assert!(a.frames() > 10, "{} ticks", a.frames());
    assert_eq!(a.frames(), b.frames(), "episode lengths");
    for t in 0..a.frames() {
        assert_eq!(a.action_at(t), b.action_at(t), "action of tick {t}");
        assert_eq!(a.state_at(t), b.state_at(t), "state of tick {t}");
    }
    assert!(a.rgb() == b.rgb() && a.depth() == b.depth() && a.seg() == b.seg());
    let (ma, mb) = (&demos.meta().episodes[0], &rollouts.meta().episodes[0]);
    assert_eq!(
        (ma.seed, ma.success, &ma.labels),
        (mb.seed, mb.success, &mb.labels)
    );
}
