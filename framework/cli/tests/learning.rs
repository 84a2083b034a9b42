//! The main job `skil run` end to end at a tiny scale — collect 2 demonstrations, build the
//! reference, describe with the real DINOv2, train 20 steps, evaluate one episode — and
//! `skil bench` on the checkpoint it wrote.

mod common;

use common::{ensure_weights, root, skil, text};

use std::path::Path;

use serde_json::Value;

fn json(path: &Path) -> Value {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&s).expect("valid JSON")
}

#[test]
fn run_trains_and_evaluates_one_episode_and_bench_times_it() {
    ensure_weights();
    let dir = tempfile::tempdir().expect("tempdir");
    let spec_s = "tasks/metaworld/button_press.toml".to_string();
    let out = dir.path().join("run");
    let out_s = out.display().to_string();
    let o = skil(&[
        "run",
        &spec_s,
        "--out",
        &out_s,
        "--demos",
        "2",
        "--max-steps",
        "20",
        "--eval-episodes",
        "1",
        // An untrained policy's episode times out: keep it short.
        "--eval-max-steps",
        "30",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("report: "), "{}", text(&o));

    // Every stage left its output.
    let data = out.join("data");
    for f in [
        "reference.safetensors",
        "policy/best.safetensors",
        "policy/last.safetensors",
        "policy/loss.png",
    ] {
        assert!(data.join(f).is_file(), "missing {f}\n{}", text(&o));
    }
    // Captured stderr is not a terminal: progress comes as log lines, the last one of each
    // loop at its end.
    let stderr = String::from_utf8_lossy(&o.stderr);
    for line in ["collect 2/2 episodes (100 %)", "train 20/20 steps (100 %)"] {
        assert!(stderr.contains(line), "{line:?} missing from:\n{stderr}");
    }
    // metrics.jsonl: one record per validation point, the last at the final step.
    let metrics = std::fs::read_to_string(data.join("policy/metrics.jsonl")).expect("metrics");
    let records: Vec<Value> = metrics
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    assert!(!records.is_empty(), "{metrics}");
    let last = records.last().expect("a record");
    assert_eq!(last["step"], 20, "{metrics}");
    assert!(
        last["train_loss"].as_f64().is_some_and(f64::is_finite),
        "{metrics}"
    );

    // One evaluation episode on the test split, run through the whole tick.
    let report = json(&out.join("eval/report.json"));
    let cells = report["cells"].as_array().expect("cells");
    assert_eq!(cells.len(), 1, "{report}");
    assert_eq!(cells[0]["split"], "test");
    assert_eq!(cells[0]["episodes"], 1);
    let episodes = report["episodes"].as_array().expect("episodes");
    assert_eq!(episodes.len(), 1);
    let end = episodes[0]["end"].as_str().expect("end");
    // 20 training steps do not press the button, but the policy must run the whole episode
    // without a fault: its actions stay in the robot's action range.
    assert!(
        ["success", "timeout", "failed"].contains(&end),
        "episode ended with {end}"
    );
    let steps = episodes[0]["steps"].as_u64().expect("steps");
    assert!((1..=30).contains(&steps), "{steps} steps");
    let latency = report["latency"].as_array().expect("latency");
    for stage in [
        "render", "backbone", "matching", "policy", "guard", "physics",
    ] {
        let l = latency
            .iter()
            .find(|l| l["stage"] == stage)
            .unwrap_or_else(|| panic!("no {stage} latency in {report}"));
        assert!(l["count"].as_u64().unwrap_or(0) > 0, "{stage}: {l}");
        assert!(l["mean_ms"].as_f64().unwrap_or(-1.0) >= 0.0, "{stage}: {l}");
    }

    // skil replay: the demonstrations through the checkpoint, open loop, every frame counted.
    let replay_md = dir.path().join("replay.md");
    let o = skil(&[
        "replay",
        &spec_s,
        "--checkpoint",
        &data.join("policy/best.safetensors").display().to_string(),
        "--dataset",
        &data.display().to_string(),
        "--out",
        &replay_md.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r = json(&replay_md.with_extension("json"));
    let meta = json(&data.join("meta.json"));
    let frames: u64 = meta["episodes"]
        .as_array()
        .expect("episodes")
        .iter()
        .map(|e| e["frames"].as_u64().expect("frames"))
        .sum();
    assert_eq!(r["all"]["frames"].as_u64(), Some(frames), "{r}");
    assert_eq!(r["per_episode"].as_array().map(Vec::len), Some(2), "{r}");
    assert_eq!(r["start"]["episodes"], 2, "{r}");
    // The demonstrations move, so holding still is off by more than nothing.
    assert!(r["all"]["hold_mean"].as_f64().unwrap_or(0.0) > 0.0, "{r}");

    // Episodes two at a time, each in its own runtime, end exactly as one at a time: the same
    // ends and lengths, and the same frames (each episode's GIF, byte for byte).
    let ckpt_s = data.join("policy/best.safetensors").display().to_string();
    let eval_with = |workers: &str| {
        let report = dir.path().join(format!("eval-{workers}"));
        let o = skil(&[
            "eval",
            &spec_s,
            "--checkpoint",
            &ckpt_s,
            "--split",
            "test",
            "--episodes",
            "3",
            "--max-steps",
            "12",
            "--gifs",
            "--workers",
            workers,
            "--out",
            &report.display().to_string(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        report
    };
    let (one, two) = (eval_with("1"), eval_with("2"));
    let (r1, r2) = (
        json(&one.join("report.json")),
        json(&two.join("report.json")),
    );
    assert_eq!(
        (r1["workers"].clone(), r2["workers"].clone()),
        (1.into(), 2.into())
    );
    assert_eq!(r1["episodes"], r2["episodes"], "episode results");
    assert_eq!(r1["episodes"].as_array().map(Vec::len), Some(3), "{r1}");
    for seed in 10_000..10_003 {
        let gif = format!("test_s0_seed{seed}.gif");
        let (a, b) = (std::fs::read(one.join(&gif)), std::fs::read(two.join(&gif)));
        assert!(a.is_ok() && a.ok() == b.ok(), "{gif} differs or is missing");
    }
    let latency = |r: &Value| {
        r["latency"]
            .as_array()
            .and_then(|l| l.iter().find(|l| l["stage"] == "backbone"))
            .map(|l| l["count"].clone())
    };
    assert_eq!(
        latency(&r1),
        latency(&r2),
        "every runtime's ticks are counted"
    );

    // skil bench on the checkpoint: per-set and per-stage tick latency, then the policy alone.
    let bench_json = dir.path().join("bench.json");
    let o = skil(&[
        "bench",
        &spec_s,
        "--checkpoint",
        &data.join("policy/best.safetensors").display().to_string(),
        "--reference",
        &data.join("reference.safetensors").display().to_string(),
        "--ticks",
        "4",
        "--iters",
        "2",
        "--json",
        &bench_json.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    for heading in [
        "## Control tick",
        "## Per system set",
        "## Policy inference alone",
    ] {
        assert!(stdout.contains(heading), "{}", text(&o));
    }
    let b = json(&bench_json);
    assert_eq!(b["tick"]["count"], 4, "{b}");
    let sets: Vec<&str> = b["sets"]
        .as_array()
        .expect("sets")
        .iter()
        .filter_map(|s| s["stage"].as_str())
        .collect();
    assert_eq!(
        sets,
        [
            "sense", "perceive", "decide", "guard", "act", "step", "evaluate"
        ]
    );
    let backbone = b["stages"]
        .as_array()
        .expect("stages")
        .iter()
        .find(|s| s["stage"] == "backbone")
        .expect("backbone stage");
    assert_eq!(backbone["count"], 4, "{b}");
    let inference = b["inference"].as_array().expect("inference");
    let samples: Vec<u64> = inference
        .iter()
        .filter_map(|i| i["samples"].as_u64())
        .collect();
    assert_eq!(samples, [1, 20], "{b}");
    for i in inference {
        assert_eq!(i["latency"]["count"], 2, "{i}");
        assert!(i["latency"]["mean_ms"].as_f64().unwrap_or(0.0) > 0.0, "{i}");
    }
}

/// The baselines through the same commands: `skil run` collects, skips the reference and the
/// descriptors (the policies read images or depth), trains on the dataset's frames and
/// evaluates with the camera frames the runtime passes; `replay` rebuilds the frames from the
/// dataset, and `bench` times the policy alone.
#[test]
fn the_baselines_run_through_the_same_commands_without_keypoints() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec_s = "tasks/baselines/button_press_dp.toml".to_string();
    let out = dir.path().join("run");
    let o = skil(&[
        "run",
        &spec_s,
        "--out",
        &out.display().to_string(),
        "--demos",
        "2",
        "--max-steps",
        "5",
        "--eval-episodes",
        "1",
        "--eval-max-steps",
        "12",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let data = out.join("data");
    assert!(
        data.join("policy/best.safetensors").is_file(),
        "{}",
        text(&o)
    );
    assert!(
        !data.join("reference.safetensors").exists(),
        "a policy that reads images needs no reference\n{}",
        text(&o)
    );
    let report = json(&out.join("eval/report.json"));
    let episodes = report["episodes"].as_array().expect("episodes");
    assert_eq!(episodes.len(), 1, "{report}");
    let end = episodes[0]["end"].as_str().expect("end");
    // Five steps do not press the button; the policy must act on every tick without a fault.
    assert!(
        ["success", "timeout", "failed"].contains(&end),
        "episode ended with {end}: {report}"
    );
    assert_eq!(episodes[0]["steps"].as_u64(), Some(12), "{report}");

    let checkpoint = data.join("policy/best.safetensors").display().to_string();
    let replay_md = dir.path().join("replay.md");
    let o = skil(&[
        "replay",
        &spec_s,
        "--checkpoint",
        &checkpoint,
        "--dataset",
        &data.display().to_string(),
        "--episodes",
        "1",
        "--out",
        &replay_md.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r = json(&replay_md.with_extension("json"));
    assert!(r["all"]["frames"].as_u64().unwrap_or(0) > 0, "{r}");

    let bench_json = dir.path().join("bench.json");
    let o = skil(&[
        "bench",
        &spec_s,
        "--checkpoint",
        &checkpoint,
        "--ticks",
        "3",
        "--iters",
        "2",
        "--json",
        &bench_json.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let b = json(&bench_json);
    let inference = b["inference"].as_array().expect("inference");
    assert_eq!(inference.len(), 1, "{b}");
    assert_eq!(inference[0]["samples"], 1, "{b}");

    // The point-cloud baseline on the same scene: clouds from the dataset's depth at training,
    // from the runtime's camera frames at evaluation.
    let out3 = dir.path().join("run3");
    let o = skil(&[
        "run",
        "tasks/baselines/button_press_dp3.toml",
        "--out",
        &out3.display().to_string(),
        "--demos",
        "2",
        "--max-steps",
        "5",
        "--eval-episodes",
        "1",
        "--eval-max-steps",
        "12",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let report = json(&out3.join("eval/report.json"));
    let episodes = report["episodes"].as_array().expect("episodes");
    assert_eq!(episodes[0]["steps"].as_u64(), Some(12), "{report}");
}

/// `skil compare`: both baselines trained on one shared dataset and evaluated in two
/// situations on the same seeds, one row per policy in the table and the JSON.
#[test]
fn compare_trains_each_policy_on_one_dataset_and_evaluates_every_cell() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("cmp");
    let o = skil(&[
        "compare",
        "tasks/metaworld/button_press.toml",
        "--policies",
        "dp,dp3",
        "--demos",
        "2",
        "--max-steps",
        "3",
        "--episodes",
        "1",
        "--eval-max-steps",
        "8",
        "--situations",
        "0,3",
        "--out",
        &out.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let r = json(&out.join("compare.json"));
    let rows = r["rows"].as_array().expect("rows");
    let policies: Vec<&str> = rows.iter().filter_map(|r| r["policy"].as_str()).collect();
    assert_eq!(policies, ["dp", "dp3"], "{r}");
    for row in rows {
        let cells = row["cells"].as_array().expect("cells");
        let situations: Vec<u64> = cells
            .iter()
            .filter_map(|c| c["situation"].as_u64())
            .collect();
        assert_eq!(situations, [0, 3], "{row}");
        assert!(
            cells
                .iter()
                .all(|c| c["episodes"] == 1 && c["split"] == "test"),
            "{row}"
        );
        assert!(row["policy_ms"].as_f64().unwrap_or(0.0) > 0.0, "{row}");
    }
    let datasets: Vec<_> = std::fs::read_dir(&out)
        .expect("out")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("data-"))
        .collect();
    assert_eq!(datasets.len(), 1, "one dataset shared by both policies");
    let md = std::fs::read_to_string(out.join("compare.md")).expect("md");
    assert!(
        md.contains("| dp | 2 |") && md.contains("test · situation 3"),
        "{md}"
    );
    assert!(out.join("compare.svg").is_file());
    assert!(out.join("compare.png").is_file());
}

#[test]
fn bench_without_a_checkpoint_says_how_to_make_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("nope.safetensors");
    let o = skil(&[
        "bench",
        "tasks/metaworld/button_press.toml",
        "--checkpoint",
        &missing.display().to_string(),
    ]);
    assert!(!o.status.success(), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no checkpoint at") && err.contains("skil run"),
        "{}",
        text(&o)
    );
}

/// `skil sweep` at a tiny scale: two demonstration counts share one dataset of 2 episodes and
/// one descriptor cache; each point trains on its own number of demonstrations; one table row
/// and one plot point per grid point.
#[test]
fn sweep_shares_the_dataset_and_writes_one_row_per_point() {
    ensure_weights();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("sweep");
    let out_s = out.display().to_string();
    let o = skil(&[
        "sweep",
        "tasks/metaworld/button_press.toml",
        "--set",
        "policy.train.demos=1,2",
        "--set",
        "keypoints.count=6",
        "--out",
        &out_s,
        "--max-steps",
        "4",
        "--episodes",
        "1",
        "--eval-max-steps",
        "5",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let report = json(&out.join("sweep.json"));
    let points = report["points"].as_array().expect("points");
    assert_eq!(points.len(), 2, "{report}");
    assert_eq!(points[0]["demos"], 1);
    assert_eq!(points[1]["demos"], 2);
    assert_eq!(
        points[0]["dataset"], points[1]["dataset"],
        "one shared dataset"
    );
    let data = Path::new(points[0]["dataset"].as_str().expect("dataset"));
    let meta = json(&data.join("meta.json"));
    assert_eq!(meta["episodes"].as_array().map(Vec::len), Some(2), "{meta}");
    let caches = std::fs::read_dir(data.join("descriptors")).expect("descriptor caches");
    assert_eq!(caches.count(), 1, "the points share one descriptor cache");
    for p in points {
        assert_eq!(p["episodes"], 1, "{p}");
        let spec = Path::new(p["spec"].as_str().expect("spec"));
        let text = std::fs::read_to_string(spec).expect("point spec");
        assert!(text.contains("extends = "), "{text}");
    }
    let md = std::fs::read_to_string(out.join("sweep.md")).expect("sweep.md");
    assert_eq!(
        md.matches("\n| 1 | 6 |").count() + md.matches("\n| 2 | 6 |").count(),
        2,
        "{md}"
    );
    assert!(out.join("sweep.svg").is_file());
}

/// `--set` reaches every stage, and `skil run` redoes only what a change affects (its datasets
/// and checkpoints record hashes of the parsed spec): a comment and an evaluation setting rerun
/// the evaluation alone; a training setting retrains on the same data.
#[test]
fn run_redoes_only_what_a_spec_change_affects() {
    ensure_weights();
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = dir.path().join("task.toml");
    let base = root().join("tasks/metaworld/button_press.toml");
    let body = format!("extends = {:?}\n", base.display().to_string());
    std::fs::write(&spec, &body).expect("spec");
    let (spec_s, out_s) = (
        spec.display().to_string(),
        dir.path().join("run").display().to_string(),
    );
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            &spec_s,
            "--out",
            &out_s,
            "--demos",
            "2",
            "--eval-episodes",
            "1",
            "--eval-max-steps",
            "10",
            "--set",
            "policy.train.epochs=2",
        ];
        args.extend_from_slice(extra);
        let o = skil(&args);
        assert!(o.status.success(), "{}", text(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let first = run(&[]);
    assert!(first.contains("collect    2 demonstrations"), "{first}");
    assert!(!first.contains("skipped"), "{first}");

    std::fs::write(&spec, format!("# the same task, with a comment\n{body}")).expect("spec");
    let again = run(&["--set", "policy.eval.episodes_per_instance=1"]);
    for stage in ["collect ", "reference", "train "] {
        assert!(
            again
                .lines()
                .any(|l| l.trim_start().starts_with(stage) && l.contains("skipped")),
            "{stage} was redone:\n{again}"
        );
    }
    assert!(again.contains("eval       "), "{again}");
    // The report says how the spec was changed.
    let report = json(&dir.path().join("run/eval/report.json"));
    assert_eq!(
        report["overrides"],
        serde_json::json!([
            "policy.train.epochs=2",
            "policy.eval.episodes_per_instance=1"
        ]),
        "{report}"
    );

    let retrained = run(&["--set", "policy.train.epochs=3"]);
    assert!(retrained.contains("collect    skipped"), "{retrained}");
    assert!(retrained.contains("reference  skipped"), "{retrained}");
    assert!(
        retrained
            .lines()
            .any(|l| l.trim_start().starts_with("train ") && !l.contains("skipped")),
        "{retrained}"
    );
}
