//! Results are never overwritten or reported wrongly: a checkpoint is checked against the spec
//! it is run with, existing results are only replaced when asked, zero counts are usage errors,
//! and `--first-instance` past a split's list is an error. Each test builds what it needs in a
//! temporary folder (a checkpoint trained for one step) and none needs the backbone's weights:
//! every refusal comes before the backbone is loaded.

mod common;

use std::path::{Path, PathBuf};

use common::{ensure_weights, skil, skil_env, stderr, stdout, text};
use skil_core::plugin::{Registry, kind};
use skil_core::spec::TaskSpec;
use skil_policy_skil::{SkilPolicyConfig, TrainEpisode, TrainOptions, TrainSettings, train};

const PICK: &str = "tasks/real/pick_mouse.toml";
const BUTTON: &str = "tasks/metaworld/button_press.toml";
const CUP: &str = "tasks/real/grasp_cup_handle.toml";

/// A spec, and the policy configuration `skil train` builds for it.
struct Task {
    spec: TaskSpec,
    config: SkilPolicyConfig,
}

fn task(rel: &str) -> Task {
    let spec = TaskSpec::load(&common::root().join(rel)).expect("spec loads");
    let registry = Registry::new();
    skil_robot_franka::register(&registry).expect("franka");
    skil_robot_sawyer_sim::register(&registry).expect("sawyer");
    let robot = registry
        .create::<kind::RobotKind>(&spec.robot.plugin, &spec.robot.params)
        .expect("robot")
        .info();
    let n = spec.keypoints.as_ref().expect("[keypoints]").count;
    let p = spec.policy.as_ref().expect("[policy]");
    let config = SkilPolicyConfig::preset(
        p.preset.as_deref().unwrap_or("cpu"),
        n,
        robot.state_dim,
        robot.action_dim,
    )
    .expect("preset")
    .with_horizons(p.obs_horizon, p.prediction_horizon, p.action_horizon)
    .apply_params(&p.params, "policy.params")
    .expect("params");
    Task { spec, config }
}

fn spec_hash(t: &Task) -> String {
    skil_dataset::spec_hash(&t.spec).expect("hash")
}

/// A policy of `config` trained for one step on random episodes, recording `spec_hash`;
/// returns its `best.safetensors`.
fn checkpoint(dir: &Path, config: &SkilPolicyConfig, spec_hash: Option<String>) -> PathBuf {
    let (n, s, a) = (config.num_keypoints, config.state_dim, config.action_dim);
    let frames = config.prediction_horizon + 2;
    let mut x = 0.25f32;
    let mut next = move || {
        // A small deterministic sequence in [−1, 1].
        x = (x * 3.7 + 0.13).fract();
        2.0 * x - 1.0
    };
    let episodes: Vec<TrainEpisode> = (0..2)
        .map(|i| {
            TrainEpisode::new(
                format!("episode_{i:05}"),
                n,
                s,
                a,
                (0..frames * n * (n + 3)).map(|_| next()).collect(),
                (0..frames * s).map(|_| next()).collect(),
                (0..frames * a).map(|_| next()).collect(),
            )
            .expect("episode")
        })
        .collect();
    // Every `[policy.train]` key at its default, then one step of one batch.
    let defaults: skil_core::spec::TrainSpec = toml::from_str("").expect("defaults");
    let mut settings = TrainSettings::from_spec(&defaults, 0);
    settings.batch_size = 2;
    settings.validation_fraction = 0.0;
    settings.max_steps = Some(1);
    let mut options = TrainOptions::new(dir);
    options.spec_hash = spec_hash;
    options.loss_curve = false;
    let report = train(config, &settings, &episodes, options).expect("train");
    report.best_checkpoint.expect("a best checkpoint")
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Environment that makes the backbone fail at once if a command gets that far: an empty
/// weights cache and no Python to fetch with.
fn no_backbone(home: &Path) -> [(&'static str, String); 2] {
    [
        ("SKIL_HOME", s(home)),
        ("SKIL_PYTHON", "/nonexistent/python".into()),
    ]
}

fn run_env(args: &[&str], env: &[(&'static str, String)]) -> std::process::Output {
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    skil_env(args, &env)
}

#[test]
fn eval_and_bench_refuse_a_checkpoint_of_another_task() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (pick, button) = (task(PICK), task(BUTTON));
    let ckpt = checkpoint(
        &dir.path().join("button"),
        &button.config,
        Some(spec_hash(&button)),
    );
    let out = dir.path().join("eval");
    let env = no_backbone(&dir.path().join("home"));
    // The first dimension in which the tasks differ is the one named.
    let dims = |c: &SkilPolicyConfig| {
        [
            ("keypoint count", c.num_keypoints),
            ("robot state dimension", c.state_dim),
            ("robot action dimension", c.action_dim),
        ]
    };
    let (what, theirs, ours) = dims(&button.config)
        .into_iter()
        .zip(dims(&pick.config))
        .find(|(b, p)| b.1 != p.1)
        .map(|(b, p)| (b.0, b.1, p.1))
        .expect("the tasks differ in a dimension");
    let expect =
        format!("{what} ([robot] plugin `franka`) is {theirs} in the checkpoint but {ours}");
    let o = run_env(
        &[
            "eval",
            PICK,
            "--checkpoint",
            &s(&ckpt),
            "--episodes",
            "1",
            "--out",
            &s(&out),
        ],
        &env,
    );
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        stderr(&o).contains(&expect),
        "want `{expect}`\n{}",
        text(&o)
    );
    assert!(!out.join("report.json").exists(), "{}", text(&o));

    let o = run_env(
        &[
            "bench",
            PICK,
            "--checkpoint",
            &s(&ckpt),
            "--ticks",
            "1",
            "--iters",
            "1",
        ],
        &env,
    );
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        stderr(&o).contains(&expect),
        "want `{expect}`\n{}",
        text(&o)
    );
}

#[test]
fn eval_refuses_a_checkpoint_whose_horizon_or_keypoint_count_differs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let pick = task(PICK);
    let env = no_backbone(&dir.path().join("home"));
    let cases = [
        (
            "obs",
            pick.config
                .clone()
                .with_obs_horizon(pick.config.obs_horizon - 1),
            format!(
                "[policy] obs_horizon is {} in the checkpoint but {}",
                pick.config.obs_horizon - 1,
                pick.config.obs_horizon
            ),
        ),
        (
            "count",
            SkilPolicyConfig {
                num_keypoints: pick.config.num_keypoints / 2,
                ..pick.config.clone()
            },
            format!(
                "the keypoint count ([keypoints] count) is {} in the checkpoint but {}",
                pick.config.num_keypoints / 2,
                pick.config.num_keypoints
            ),
        ),
        (
            "width",
            pick.config.clone().with_d_model(32).with_n_heads(4),
            "the network setting `d_model` ([policy] preset / [policy.params]) is 32 in the \
             checkpoint but 64"
                .to_string(),
        ),
    ];
    for (name, config, expect) in cases {
        let ckpt = checkpoint(&dir.path().join(name), &config, Some(spec_hash(&pick)));
        let o = run_env(
            &["eval", PICK, "--checkpoint", &s(&ckpt), "--episodes", "1"],
            &env,
        );
        assert!(!o.status.success(), "{name}: {}", text(&o));
        assert!(
            stderr(&o).contains(&expect),
            "{name}: want `{expect}`\n{}",
            text(&o)
        );
    }
}

#[test]
fn a_changed_spec_is_refused_unless_allowed_and_the_eval_overrides_may_differ() {
    let dir = tempfile::tempdir().expect("tempdir");
    let pick = task(PICK);
    let env = no_backbone(&dir.path().join("home"));
    // The eval-time settings differ from the spec's, the spec hash too.
    let config = pick.config.clone().with_ensemble(3).with_inference_steps(2);
    let old = "0123456789abcdef".repeat(4);
    let ckpt = checkpoint(&dir.path().join("old"), &config, Some(old.clone()));
    let args = [
        "eval",
        PICK,
        "--checkpoint",
        &s(&ckpt),
        "--episodes",
        "1",
        "--max-steps",
        "2",
    ];
    let o = run_env(&args, &env);
    assert!(!o.status.success(), "{}", text(&o));
    let err = stderr(&o);
    let now = &spec_hash(&pick)[..12];
    for want in [
        &old[..12],
        now,
        "--allow-spec-change",
        "spec changed since training",
    ] {
        assert!(err.contains(want), "want `{want}`\n{}", text(&o));
    }

    // Allowed: a warning names both hashes and evaluation goes on (to the backbone, which this
    // test leaves without weights).
    let mut allowed = args.to_vec();
    allowed.push("--allow-spec-change");
    let o = run_env(&allowed, &env);
    let err = stderr(&o);
    assert!(
        err.contains("warning:") && err.contains(&old[..12]) && err.contains(now),
        "{}",
        text(&o)
    );
    assert!(!err.contains("Retrain, or pass"), "{}", text(&o));

    // A checkpoint of this very spec passes without the flag (and fails at the backbone).
    let current = checkpoint(&dir.path().join("current"), &config, Some(spec_hash(&pick)));
    let o = run_env(
        &[
            "eval",
            PICK,
            "--checkpoint",
            &s(&current),
            "--episodes",
            "1",
        ],
        &env,
    );
    let err = stderr(&o);
    assert!(
        !err.contains("in the checkpoint but") && !err.contains("--allow-spec-change"),
        "{}",
        text(&o)
    );
}

#[test]
fn train_refuses_to_replace_an_earlier_run_without_resume_or_overwrite() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("policy");
    std::fs::create_dir_all(&out).expect("mkdir");
    let best = out.join("best.safetensors");
    std::fs::write(&best, b"a 600-step policy").expect("write");
    let missing = dir.path().join("no-dataset");
    let o = skil(&["train", PICK, "--dataset", &s(&missing), "--out", &s(&out)]);
    assert!(!o.status.success(), "{}", text(&o));
    let err = stderr(&o);
    for want in [
        best.display().to_string().as_str(),
        "--resume",
        "--overwrite",
    ] {
        assert!(err.contains(want), "want `{want}`\n{}", text(&o));
    }
    assert_eq!(std::fs::read(&best).expect("kept"), b"a 600-step policy");

    // --overwrite passes the check; the earlier run's files stay until training starts (here
    // the dataset is missing, so they are kept).
    let o = skil(&[
        "train",
        PICK,
        "--dataset",
        &s(&missing),
        "--out",
        &s(&out),
        "--overwrite",
    ]);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(!stderr(&o).contains("would be replaced"), "{}", text(&o));
    assert!(best.exists(), "{}", text(&o));
    // --resume and --overwrite contradict each other.
    let o = skil(&[
        "train",
        PICK,
        "--dataset",
        &s(&missing),
        "--out",
        &s(&out),
        "--overwrite",
        "--resume",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

#[test]
fn eval_and_bench_refuse_to_replace_a_report() {
    let dir = tempfile::tempdir().expect("tempdir");
    let pick = task(PICK);
    let env = no_backbone(&dir.path().join("home"));
    let ckpt = checkpoint(&dir.path().join("p"), &pick.config, Some(spec_hash(&pick)));
    let out = dir.path().join("eval");
    std::fs::create_dir_all(&out).expect("mkdir");
    let md = out.join("report.md");
    std::fs::write(&md, "45/50 = 90 %").expect("write");
    let args = [
        "eval",
        PICK,
        "--checkpoint",
        &s(&ckpt),
        "--episodes",
        "1",
        "--out",
        &s(&out),
    ];
    let o = run_env(&args, &env);
    assert!(!o.status.success(), "{}", text(&o));
    let err = stderr(&o);
    assert!(
        err.contains(&md.display().to_string()) && err.contains("--overwrite"),
        "{}",
        text(&o)
    );
    assert_eq!(std::fs::read_to_string(&md).expect("kept"), "45/50 = 90 %");
    let mut again = args.to_vec();
    again.push("--overwrite");
    let o = run_env(&again, &env);
    assert!(!stderr(&o).contains("would be replaced"), "{}", text(&o));

    let json = dir.path().join("bench.json");
    std::fs::write(&json, "{}").expect("write");
    let o = run_env(
        &[
            "bench",
            PICK,
            "--checkpoint",
            &s(&ckpt),
            "--json",
            &s(&json),
        ],
        &env,
    );
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        stderr(&o).contains(&json.display().to_string()) && stderr(&o).contains("--overwrite"),
        "{}",
        text(&o)
    );
    assert_eq!(std::fs::read_to_string(&json).expect("kept"), "{}");
}

#[test]
fn reference_refuses_to_replace_a_reference_without_overwrite() {
    let dir = tempfile::tempdir().expect("tempdir");
    let env = no_backbone(&dir.path().join("home"));
    let out = dir.path().join("ref");
    std::fs::create_dir_all(&out).expect("mkdir");
    let file = out.join("reference.safetensors");
    std::fs::write(&file, b"the reference the policy was trained on").expect("write");
    let args = ["reference", CUP, "--seed", "5", "--out", &s(&out)];
    let o = run_env(&args, &env);
    assert!(!o.status.success(), "{}", text(&o));
    let err = stderr(&o);
    assert!(
        err.contains(&file.display().to_string()) && err.contains("--overwrite"),
        "{}",
        text(&o)
    );
    assert_eq!(
        std::fs::read(&file).expect("kept"),
        b"the reference the policy was trained on"
    );
    // With --overwrite it goes on, to the backbone this environment lacks.
    let mut again = args.to_vec();
    again.push("--overwrite");
    let o = run_env(&again, &env);
    assert!(!stderr(&o).contains("would be replaced"), "{}", text(&o));
}

#[test]
fn zero_counts_are_usage_errors_and_touch_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let env = no_backbone(&dir.path().join("home"));
    let out = dir.path().join("eval");
    std::fs::create_dir_all(&out).expect("mkdir");
    std::fs::write(out.join("report.md"), "45/50").expect("write");
    let data = dir.path().join("data");
    let ckpt = dir.path().join("best.safetensors");
    let runs: Vec<(Vec<String>, &str)> = vec![
        (
            [
                "eval",
                PICK,
                "--checkpoint",
                &s(&ckpt),
                "--episodes",
                "0",
                "--out",
                &s(&out),
            ]
            .map(String::from)
            .to_vec(),
            "--episodes",
        ),
        (
            ["collect", PICK, "--episodes", "0", "--out", &s(&data)]
                .map(String::from)
                .to_vec(),
            "--episodes",
        ),
        (
            ["train", PICK, "--dataset", &s(&data), "--max-steps", "0"]
                .map(String::from)
                .to_vec(),
            "--max-steps",
        ),
        (
            ["run", PICK, "--out", &s(&data), "--eval-episodes", "0"]
                .map(String::from)
                .to_vec(),
            "--eval-episodes",
        ),
        (
            ["run", PICK, "--out", &s(&data), "--demos", "0"]
                .map(String::from)
                .to_vec(),
            "--demos",
        ),
    ];
    for (args, flag) in runs {
        let words: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = run_env(&words, &env);
        assert_eq!(o.status.code(), Some(2), "{words:?}: {}", text(&o));
        assert!(stderr(&o).contains(flag), "{words:?}: {}", text(&o));
    }
    assert_eq!(
        std::fs::read_to_string(out.join("report.md")).expect("kept"),
        "45/50"
    );
    assert!(!data.exists(), "a zero count wrote {}", data.display());
}

#[test]
fn first_instance_past_the_split_is_an_error_naming_its_instances() {
    let dir = tempfile::tempdir().expect("tempdir");
    let ckpt = dir.path().join("best.safetensors");
    let train_count = 2; // grasp_cup_handle: train_instances = [0, 1]
    let o = skil(&[
        "eval",
        CUP,
        "--checkpoint",
        &s(&ckpt),
        "--episodes",
        "1",
        "--split",
        "train",
        "--first-instance",
        "99",
    ]);
    assert!(!o.status.success(), "{}", text(&o));
    let want = format!(
        "--first-instance 99: the train split of {CUP} has {train_count} object instances (indices 0..=1)"
    );
    assert!(stderr(&o).contains(&want), "want `{want}`\n{}", text(&o));
    // The last index of the test split's 10 cups is accepted (and the missing checkpoint named).
    let o = skil(&[
        "eval",
        CUP,
        "--checkpoint",
        &s(&ckpt),
        "--episodes",
        "1",
        "--split",
        "test",
        "--first-instance",
        "9",
    ]);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(!stderr(&o).contains("--first-instance"), "{}", text(&o));
    assert!(
        stderr(&o).contains(&ckpt.display().to_string()),
        "{}",
        text(&o)
    );
}

#[test]
fn max_steps_help_says_the_schedule_is_fitted_to_the_shortened_run() {
    for cmd in ["train", "run"] {
        let o = skil(&[cmd, "--help"]);
        assert!(o.status.success(), "{}", text(&o));
        let help = stdout(&o);
        assert!(
            !help.contains("the schedule is the full run's"),
            "{cmd}: {help}"
        );
        assert!(help.contains("schedule is fitted to"), "{cmd}: {help}");
    }
}

#[test]
fn run_reruns_over_its_own_results() {
    ensure_weights();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let run = |demos: &str| {
        let o = skil(&[
            "run",
            BUTTON,
            "--out",
            &s(&out),
            "--demos",
            demos,
            "--max-steps",
            "4",
            "--eval-episodes",
            "1",
            "--eval-max-steps",
            "3",
        ]);
        assert!(o.status.success(), "demos {demos}: {}", text(&o));
        stdout(&o)
    };
    run("2");
    let report = out.join("eval/report.json");
    let episodes = || -> usize {
        let text = std::fs::read_to_string(&report).expect("report");
        let v: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        v["episodes"].as_array().map_or(0, Vec::len)
    };
    assert_eq!(episodes(), 1);
    // Rerun as it was: current stages are skipped, training resumes (it is done), and the
    // evaluation's report is rewritten.
    let again = run("2");
    assert!(again.contains("collect    skipped"), "{again}");
    assert!(again.contains("reference  skipped"), "{again}");
    assert!(again.contains("eval       "), "{again}");
    assert_eq!(episodes(), 1);
    // More demonstrations: a new dataset, so the earlier policy and report are replaced.
    let more = run("3");
    assert!(more.contains("collect    3 demonstrations"), "{more}");
    assert!(out.join("data/policy/best.safetensors").is_file());
}
