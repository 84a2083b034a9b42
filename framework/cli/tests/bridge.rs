//! The commands over the gRPC bridge, with `python -m skil_bridge.envs.reach` as the env server
//! (`tasks/bridge/reach.toml`): `skil run` end to end (collect from the server's expert,
//! reference, describe, train, evaluate), `skil collect` on a server that dies every few dozen
//! steps (only whole episodes reach the dataset), and `skil serve` driven by the Python
//! `PolicyClient`.
//!
//! Needs Python with grpcio and numpy (`pip install -e python/`); without them the tests say so
//! and pass, unless `SKIL_REQUIRE_PYTHON_BRIDGE=1` (as CI sets).

mod common;

use std::path::Path;
use std::process::Command;

use common::{ensure_weights, root, skil_env, text};
use serde_json::Value;

fn python_path() -> String {
    root().join("python").display().to_string()
}

/// Whether Python can run the bridge's servers and client (and, if not, why).
fn python_ready() -> bool {
    python_imports(
        "skil_bridge.envs.reach, skil_bridge.client",
        "pip install -e python/",
    )
}

/// Whether python3 imports `modules` (and, if not, why: `install` says how to fix it).
fn python_imports(modules: &str, install: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .env("PYTHONPATH", python_path())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        let msg = format!("python3 cannot import {modules}: run `{install}`");
        if std::env::var("SKIL_REQUIRE_PYTHON_BRIDGE").is_ok_and(|v| v == "1") {
            panic!("{msg}");
        }
        eprintln!("skipped: {msg}");
    }
    ok
}

fn json(path: &Path) -> Value {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&s).expect("valid JSON")
}

#[test]
fn run_over_the_bridge_trains_evaluates_and_serves_the_policy_to_python() {
    if !python_ready() {
        return;
    }
    ensure_weights();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let out_s = out.display().to_string();
    let py = python_path();
    let o = skil_env(
        &[
            "run",
            "tasks/bridge/reach.toml",
            "--out",
            &out_s,
            "--demos",
            "2",
            "--max-steps",
            "20",
            "--eval-episodes",
            "1",
            "--eval-max-steps",
            "20",
        ],
        &[("PYTHONPATH", &py)],
    );
    assert!(o.status.success(), "{}", text(&o));
    let meta = json(&out.join("data/meta.json"));
    assert_eq!(meta["episodes"].as_array().map(Vec::len), Some(2), "{meta}");
    // The camera in the dataset is the server's (64×64), not a spec section's.
    assert_eq!(meta["camera"]["width"], 64, "{meta}");
    let report = json(&out.join("eval/report.json"));
    let end = report["episodes"][0]["end"]
        .as_str()
        .expect("end")
        .to_string();
    assert!(
        ["success", "timeout", "failed"].contains(&end.as_str()),
        "{end}"
    );

    // The trained policy, served by `skil serve`, answers the Python client.
    let checkpoint = out.join("data/policy/best.safetensors");
    let skil = env!("CARGO_BIN_EXE_skil");
    let test = root().join("python/tests/test_policy_client_skil_serve.py");
    let o = Command::new("python3")
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(&test)
        .current_dir(root())
        .env("PYTHONPATH", &py)
        .env("SKIL_BIN", skil)
        .env("SKIL_CHECKPOINT", &checkpoint)
        .env("SKIL_SPEC", root().join("tasks/bridge/reach.toml"))
        .output()
        .expect("pytest runs");
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("passed") && !stdout.contains("skipped"),
        "{stdout}"
    );
}

#[test]
fn collect_on_a_dying_server_writes_only_whole_episodes() {
    if !python_ready() {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    // The server exits at the 50th step of each process: about every second episode.
    let spec = dir.path().join("dying.toml");
    std::fs::write(
        &spec,
        format!(
            "extends = {:?}\n\n[task]\nname = \"bridge_reach\"\ncontrol_hz = 80\nenvironment = \
             \"remote\"\n\n[task.params]\nlaunch = \"python3 -m skil_bridge.envs.reach --port \
             {{port}} --die-at-step 50\"\n",
            root().join("tasks/bridge/reach.toml").display().to_string()
        ),
    )
    .expect("spec");
    let data = dir.path().join("data");
    let o = skil_env(
        &[
            "collect",
            &spec.display().to_string(),
            "--episodes",
            "3",
            "--out",
            &data.display().to_string(),
        ],
        &[("PYTHONPATH", &python_path())],
    );
    assert!(o.status.success(), "{}", text(&o));
    let meta = json(&data.join("meta.json"));
    let episodes = meta["episodes"].as_array().expect("episodes");
    assert_eq!(episodes.len(), 3, "{meta}");
    // Every written episode is a whole, successful one.
    for e in episodes {
        assert_eq!(e["success"], true, "{e}");
    }
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        !stdout.contains("3 of 3 expert attempts succeeded"),
        "the server died during collection, so some attempts failed: {}",
        text(&o)
    );
}

#[test]
fn metaworld_button_press_demonstrations_come_through_the_bridge() {
    if !python_imports(
        "skil_bridge.metaworld",
        "pip install -e 'python/[metaworld]'",
    ) {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let data = dir.path().join("data");
    let o = skil_env(
        &[
            "collect",
            "tasks/metaworld-mujoco/button_press.toml",
            "--episodes",
            "1",
            "--out",
            &data.display().to_string(),
        ],
        &[("PYTHONPATH", &python_path())],
    );
    assert!(o.status.success(), "{}", text(&o));
    let meta = json(&data.join("meta.json"));
    // MetaWorld's corner camera at 128², its segmentation labels, and a successful episode.
    assert_eq!(meta["camera"]["width"], 128, "{meta}");
    let episode = &meta["episodes"][0];
    assert_eq!(episode["success"], true, "{episode}");
    let labels = episode["labels"].as_array().expect("labels");
    assert!(
        labels
            .iter()
            .any(|l| l["object"] == "box" && l["part"] == "button"),
        "{episode}"
    );
}
