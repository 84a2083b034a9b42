//! Running the `skil` binary from the repository root, as a user would, in the CLI tests.

// Each test binary uses its own subset of these helpers.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root (task specs are named relative to it).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `skil ARGS` in the repository root with extra environment variables.
pub fn skil_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_skil"));
    cmd.args(args).current_dir(root());
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("skil runs")
}

/// Runs `skil ARGS` in the repository root.
pub fn skil(args: &[&str]) -> Output {
    skil_env(args, &[])
}

/// Exit status, stdout and stderr, for an assertion message.
pub fn text(o: &Output) -> String {
    format!(
        "status {:?}\n--- stdout\n{}--- stderr\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Whether `python3` runs `import_line` (e.g. `import pyarrow, pandas`). When it cannot, says
/// so with the `install` hint and returns `false` — or panics, where `SKIL_REQUIRE_PYTHON_BRIDGE=1`
/// (as CI sets) forbids skipping the Python half of a test.
pub fn python_ready(import_line: &str, install: &str) -> bool {
    let ready = Command::new("python3")
        .args(["-c", import_line])
        .status()
        .is_ok_and(|s| s.success());
    if !ready {
        let msg = format!("python3 cannot `{import_line}`: run `{install}`");
        if std::env::var("SKIL_REQUIRE_PYTHON_BRIDGE").is_ok_and(|v| v == "1") {
            panic!("{msg}");
        }
        eprintln!("skipped: {msg}");
    }
    ready
}

/// The DINOv2 weights in the cache the `skil` processes read, fetched when missing.
pub fn ensure_weights() {
    let home = skil_backbone_dinov2::weights::default_home();
    if let Err(e) = skil_backbone_dinov2::weights::fetch("dinov2-small", &home) {
        panic!(
            "this test needs the dinov2-small weights in {} and could not fetch them: {e}",
            home.display()
        );
    }
}
