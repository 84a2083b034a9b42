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

    // `skil dataset info` reads it back: the counts, the features' shapes and, with --stats,
    // a row per state and action dimension.
    let o = skil(&["dataset", "info", out_s, "--episodes", "--stats"]);
    assert!(o.status.success(), "{}", text(&o));
    let info = text(&o);
    let frames = data.meta().total_frames();
    for want in [
        "task      button_press · robot sawyer-sim".to_string(),
        format!("episodes  2 · {frames} frames"),
        "state [T, 8] f32".to_string(),
        "action [T, 4] f32 in 2 episode(s)".to_string(),
        "split train situation 0: 2".to_string(),
        "success yes: 2".to_string(),
        "seeds 3–".to_string(),
        "| action dim | min | mean | max |".to_string(),
        "| 3 |".to_string(),
    ] {
        assert!(info.contains(&want), "{want:?} missing from:\n{info}");
    }
    let o = skil(&["dataset", "info", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("meta.json"), "{}", text(&o));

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

/// `skil eval --min-success` fails the command (after writing the report) when a split's
/// success rate is below the bar, and names the cell.
#[test]
fn eval_min_success_fails_below_the_bar_and_keeps_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let report_s = report.to_str().unwrap();
    let eval = |extra: &[&str]| {
        let mut args = vec![
            "eval",
            "tasks/metaworld/button_press.toml",
            "--expert",
            "--split",
            "train",
            "--episodes",
            "1",
            "--out",
            report_s,
            "--overwrite",
        ];
        args.extend_from_slice(extra);
        skil(&args)
    };
    let o = eval(&["--min-success", "100%"]);
    assert!(o.status.success(), "{}", text(&o));
    // Three ticks are too few for the expert to press the button.
    let o = eval(&["--max-steps", "3", "--min-success", "0.5"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("success below --min-success 50 %: train situation 0: 0 % (0/1)"),
        "{}",
        text(&o)
    );
    assert!(report.join("report.json").is_file());
    let o = eval(&["--min-success", "1.5"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("outside 0–1"), "{}", text(&o));
}

/// The scripted expert's episodes two at a time end as they do one at a time; recording a
/// dataset with more than one worker is refused, and the error says why.
#[test]
fn eval_workers_give_the_same_episodes_and_refuse_to_record() {
    let dir = tempfile::tempdir().unwrap();
    let eval = |workers: &str, extra: &[&str]| {
        let out = dir.path().join(format!("report-{workers}"));
        let mut args = vec![
            "eval",
            "tasks/metaworld/button_press.toml",
            "--expert",
            "--split",
            "train",
            "--episodes",
            "3",
            "--workers",
            workers,
        ];
        args.extend_from_slice(extra);
        let out_s = out.display().to_string();
        args.extend_from_slice(&["--out", &out_s]);
        (skil(&args), out)
    };
    let episodes = |out: &std::path::Path| {
        let report = std::fs::read_to_string(out.join("report.json")).expect("report");
        let report: serde_json::Value = serde_json::from_str(&report).expect("JSON");
        report["episodes"].clone()
    };
    let (o, one) = eval("1", &[]);
    assert!(o.status.success(), "{}", text(&o));
    let (o, two) = eval("2", &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(episodes(&one), episodes(&two));
    let rollouts = dir.path().join("rollouts").display().to_string();
    let (o, _) = eval("2", &["--record", &rollouts]);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        text(&o)
            .contains("--workers 2: the episodes run one at a time because recording a dataset"),
        "{}",
        text(&o)
    );
}

/// Human videos join a robot dataset (`--embodiment human --append`); training skips them with
/// a message, and `skil dataset info` counts them.
#[test]
fn human_videos_append_to_a_robot_dataset_and_training_skips_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mixed");
    let out_s = out.to_str().unwrap();
    let spec = "tasks/baselines/button_press_dp.toml";
    let collect = |extra: &[&str]| {
        let mut args = vec!["collect", spec, "--episodes", "2", "--out", out_s];
        args.extend_from_slice(extra);
        skil(&args)
    };
    let o = collect(&[]);
    assert!(o.status.success(), "{}", text(&o));
    let o = collect(&["--embodiment", "human", "--seed", "100", "--append"]);
    assert!(o.status.success(), "{}", text(&o));
    let data = skil_dataset::Dataset::open(&out).unwrap();
    let who: Vec<(&str, bool)> = data
        .meta()
        .episodes
        .iter()
        .map(|e| (e.embodiment.as_str(), e.has_actions))
        .collect();
    assert_eq!(
        who,
        [
            ("sawyer-sim", true),
            ("sawyer-sim", true),
            ("human", false),
            ("human", false)
        ]
    );
    let o = skil(&["dataset", "info", out_s]);
    let info = text(&o);
    for want in [
        "embodiment human: 2, sawyer-sim: 2",
        "state [T, 8] f32 in 2 episode(s)",
        "action [T, 4] f32 in 2 episode(s)",
    ] {
        assert!(info.contains(want), "{want:?} missing from:\n{info}");
    }
    // Appending to another task's dataset is refused, naming the difference.
    let o = skil(&[
        "collect",
        "tasks/metaworld/button_press.toml",
        "--episodes",
        "1",
        "--out",
        out_s,
        "--append",
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("cannot append: the dataset's task"),
        "{}",
        text(&o)
    );

    let policy = dir.path().join("policy");
    let o = skil(&[
        "train",
        spec,
        "--dataset",
        out_s,
        "--out",
        policy.to_str().unwrap(),
        "--max-steps",
        "2",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("skipping 2 of 4 episodes that have no robot state or actions")
            && text(&o).contains("another embodiment: human"),
        "{}",
        text(&o)
    );
    assert!(text(&o).contains("1 train, 1 validation"), "{}", text(&o));
    // `--demos` counts demonstrations: there are two.
    let o = skil(&[
        "train",
        spec,
        "--dataset",
        out_s,
        "--out",
        policy.to_str().unwrap(),
        "--max-steps",
        "2",
        "--demos",
        "3",
        "--overwrite",
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("has 2 episodes with actions"),
        "{}",
        text(&o)
    );
}
