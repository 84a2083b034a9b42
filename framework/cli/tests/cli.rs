//! Runs the `skil` binary as a user would.

mod common;

use common::{root, skil, stdout, text};

use std::path::Path;

/// Every `*.toml` under `dir`, sorted.
fn specs_in(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for group in std::fs::read_dir(dir).expect("folder exists") {
        let group = group.expect("entry").path();
        if group.is_dir() {
            for f in std::fs::read_dir(&group).expect("folder") {
                let f = f.expect("entry").path();
                if f.extension().is_some_and(|e| e == "toml") {
                    out.push(f.strip_prefix(root()).unwrap_or(&f).display().to_string());
                }
            }
        }
    }
    out.sort();
    out
}

#[test]
fn validate_accepts_every_task_spec() {
    let specs = specs_in(&root().join("tasks"));
    assert!(specs.len() >= 6, "{specs:?}");
    let args: Vec<&str> = std::iter::once("validate")
        .chain(specs.iter().map(String::as_str))
        .collect();
    let out = skil(&args);
    assert!(out.status.success(), "{}", stdout(&out));
    assert_eq!(
        stdout(&out)
            .lines()
            .filter(|l| l.starts_with("ok "))
            .count(),
        specs.len()
    );
}

#[test]
fn validate_rejects_each_bad_spec_with_its_location() {
    let dir = "framework/core/tests/bad_specs";
    for (file, expect) in [
        (
            "wrong_type.toml",
            "wrong_type.toml:14:1: `policy.train.batch_size`: invalid type",
        ),
        (
            "unknown_key.toml",
            "unknown_key.toml:3:1: `task.max_step`: unknown field",
        ),
        (
            "action_horizon.toml",
            "`policy.action_horizon`: action horizon 17 exceeds",
        ),
        ("not_toml.toml", "not a TOML file"),
    ] {
        let path = format!("{dir}/{file}");
        let out = skil(&["validate", &path]);
        assert_eq!(out.status.code(), Some(1), "{file}: {}", stdout(&out));
        assert!(stdout(&out).contains(expect), "{file}: {}", stdout(&out));
    }
}

#[test]
fn validate_reports_all_files_and_fails_if_any_is_bad() {
    let out = skil(&[
        "validate",
        "tasks/real/pick_mouse.toml",
        "framework/core/tests/bad_specs/zero_keypoints.toml",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let text = stdout(&out);
    assert!(
        text.contains("ok      tasks/real/pick_mouse.toml"),
        "{text}"
    );
    assert!(text.contains("`keypoints.count`: must be ≥ 1"), "{text}");
    assert!(text.contains("1 of 2 specs are invalid"), "{text}");
}

#[test]
fn plugins_lists_every_kind_with_origin() {
    let out = skil(&["plugins"]);
    assert!(out.status.success());
    let text = stdout(&out);
    for kind in [
        "feature extractor:",
        "keypoint proposer:",
        "mask source:",
        "policy:",
        "robot:",
        "environment:",
        "point tracker:",
    ] {
        assert!(text.contains(kind), "{kind} missing from:\n{text}");
    }
    for tracker in ["lucas-kanade", "ground-truth"] {
        assert!(text.contains(tracker), "{tracker} missing from:\n{text}");
    }
    assert!(text.contains("[built in]"), "{text}");
}

#[test]
fn plugins_load_of_a_missing_library_is_an_error() {
    let out = skil(&["plugins", "--load", "no/such/libplugin.so"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no/such/libplugin.so"), "{err}");
}

#[test]
fn tasks_lists_every_spec_with_its_robot_and_splits() {
    let specs = specs_in(&root().join("tasks"));
    let out = skil(&["tasks"]);
    assert!(out.status.success(), "{}", stdout(&out));
    let text = stdout(&out);
    for spec in &specs {
        assert!(text.contains(spec.as_str()), "{spec} missing from:\n{text}");
    }
    assert!(text.contains(&format!("{} spec(s)", specs.len())), "{text}");
    assert!(
        text.contains("grasp_cup_handle · robot franka · env sim · policy skil")
            && text.contains("cup: 2 train / 10 unseen"),
        "{text}"
    );
    assert!(
        text.contains("Press the button on the front of the box."),
        "{text}"
    );
    // A base spec has no policy; a folder without specs is an error.
    assert!(text.contains("no policy (a base spec to extend)"), "{text}");
    let empty = tempfile::tempdir().expect("dir");
    let out = skil(&["tasks", empty.path().to_str().expect("utf-8")]);
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn completions_cover_every_command() {
    let out = skil(&["completions", "bash"]);
    assert!(out.status.success());
    let script = stdout(&out);
    for cmd in [
        "run", "train", "eval", "compare", "tasks", "dataset", "serve",
    ] {
        assert!(
            script.contains(cmd),
            "{cmd} missing from the bash completions"
        );
    }
    assert!(script.contains("--min-success"));
    for shell in ["zsh", "fish", "elvish", "powershell"] {
        assert!(skil(&["completions", shell]).status.success(), "{shell}");
    }
}

#[test]
fn top_level_help_describes_every_command() {
    let out = skil(&["--help"]);
    assert!(out.status.success());
    let help = stdout(&out);
    for cmd in [
        "tasks",
        "validate",
        "plugins",
        "robot",
        "collect",
        "render",
        "train",
        "eval",
        "run",
        "bench",
        "weights",
        "reference",
        "keypoints",
        "describe",
        "sweep",
        "compare",
        "replay",
        "dataset",
        "completions",
        "serve",
    ] {
        assert!(
            help.lines()
                .any(|l| l.trim_start().starts_with(&format!("{cmd} "))),
            "{cmd} missing from:\n{help}"
        );
    }
    assert!(
        help.contains("skil run tasks/metaworld/button_press.toml"),
        "{help}"
    );
}

#[test]
fn set_overrides_are_validated_like_the_file_and_named_in_errors() {
    let spec = "tasks/metaworld/button_press.toml";
    let out = skil(&["validate", spec, "--set", "policy.train.epochs=40"]);
    assert!(out.status.success(), "{}", stdout(&out));
    let out = skil(&["validate", spec, "--set", "policy.train.epochs=many"]);
    assert_eq!(out.status.code(), Some(1));
    let text = stdout(&out);
    assert!(
        text.contains("--set policy.train.epochs=many: `policy.train.epochs`: invalid type"),
        "{text}"
    );
    let out = skil(&["validate", spec, "--set", "policy.train.epochz=4"]);
    assert!(
        stdout(&out).contains("unknown field `epochz`"),
        "{}",
        stdout(&out)
    );
    // A malformed override is a usage error (status 2) before anything runs.
    let out = skil(&[
        "train",
        spec,
        "--dataset",
        "x",
        "--set",
        "policy.train.epochs",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("expected KEY=VALUE"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn version_and_help() {
    let out = skil(&["--version"]);
    assert_eq!(
        stdout(&out).trim(),
        format!("skil {}", env!("CARGO_PKG_VERSION"))
    );
    for cmd in ["validate", "plugins"] {
        let out = skil(&[cmd, "--help"]);
        assert!(
            out.status.success() && stdout(&out).contains("Usage: skil"),
            "{cmd}"
        );
    }
}

/// `--device` names a device this build can open; a GPU backend left out of the build is
/// refused before any work, naming the feature to build with.
#[test]
fn a_device_whose_backend_is_not_built_is_refused_naming_the_feature() {
    let spec = "tasks/metaworld/button_press.toml";
    let o = skil(&["validate", spec, "--device", "cpu"]);
    assert!(o.status.success(), "{}", text(&o));
    #[cfg(not(feature = "cuda"))]
    {
        let o = skil(&["validate", spec, "--device", "cuda:1"]);
        assert!(!o.status.success(), "{}", text(&o));
        let t = text(&o);
        assert!(
            t.contains("`cuda:1` needs the `cuda` backend") && t.contains("--features cuda"),
            "{t}"
        );
    }
    let o = skil(&["validate", spec, "--device", "tpu"]);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("unknown device `tpu` (expected one of cpu, cuda[:N], wgpu[:N])"),
        "{}",
        text(&o)
    );
}

/// `--rerun` on a build without the rerun SDK is refused before any work, naming the feature
/// (the recordings themselves are tested in `tests/rerun.rs`, built with it).
#[cfg(not(feature = "rerun"))]
#[test]
fn a_rerun_recording_without_the_feature_is_refused_naming_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("demos");
    let rrd = dir.path().join("x.rrd");
    let o = skil(&[
        "collect",
        "tasks/metaworld/button_press.toml",
        "--episodes",
        "1",
        "--out",
        &out.display().to_string(),
        "--rerun",
        &rrd.display().to_string(),
    ]);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("--features rerun"), "{}", text(&o));
    assert!(!out.exists() && !rrd.exists(), "nothing is written");
}
