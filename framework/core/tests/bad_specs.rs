//! The malformed-spec corpus: each file must yield its own clear error (file, key path, line,
//! what was expected) and never a panic.

use std::path::{Path, PathBuf};

use skil_core::plugin::Registry;
use skil_core::spec::{SpecError, TaskSpec};

fn corpus(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/bad_specs")
        .join(name)
}

fn first_error(name: &str) -> SpecError {
    let path = corpus(name);
    let result = TaskSpec::validate(&path, &Registry::new());
    let errors = result.expect_err("a bad spec was accepted").0;
    assert!(!errors.is_empty());
    errors.into_iter().next().unwrap()
}

/// (file, key path, line, substring of the message)
const CASES: &[(&str, Option<&str>, Option<usize>, &str)] = &[
    (
        "wrong_type.toml",
        Some("policy.train.batch_size"),
        Some(14),
        "invalid type: string \"two hundred\", expected usize",
    ),
    (
        "unknown_key.toml",
        Some("task.max_step"),
        Some(3),
        "unknown field `max_step`, expected one of",
    ),
    (
        "missing_section.toml",
        None,
        None,
        "missing field `task` (a required section)",
    ),
    (
        "cycle_a.toml",
        Some("extends"),
        Some(1),
        "`extends` forms a cycle",
    ),
    (
        "unknown_plugin.toml",
        Some("robot.plugin"),
        Some(5),
        "no robot plugin named `no-such-robot` (registered: none)",
    ),
    (
        "zero_keypoints.toml",
        Some("keypoints.count"),
        Some(9),
        "must be ≥ 1",
    ),
    (
        "action_horizon.toml",
        Some("policy.action_horizon"),
        Some(11),
        "action horizon 17 exceeds the prediction horizon 16",
    ),
    (
        "file_not_found.toml",
        Some("keypoints.reference.image"),
        Some(10),
        "file not found",
    ),
    (
        "not_toml.toml",
        None,
        None,
        "not a TOML file: invalid UTF-8",
    ),
    ("not_toml_text.toml", None, Some(1), "not valid TOML"),
    (
        "missing_base.toml",
        Some("extends"),
        Some(1),
        "cannot read the file",
    ),
];

#[test]
fn every_bad_spec_gets_its_own_located_error() {
    for &(file, key, line, message) in CASES {
        let e = first_error(file);
        assert!(
            e.file.ends_with(file) || file.starts_with("cycle"),
            "{file}: error names {}",
            e.file.display()
        );
        assert_eq!(e.key.as_deref(), key, "{file}: {e}");
        assert_eq!(e.line, line, "{file}: {e}");
        assert!(
            e.message.contains(message),
            "{file}: expected `{message}` in `{}`",
            e.message
        );
        // The rendered message carries the file and, when known, line:column and key.
        let text = e.to_string();
        assert!(text.contains(file) || file.starts_with("cycle"), "{text}");
        if let (Some(l), Some(k)) = (line, key) {
            assert!(
                text.contains(&format!(":{l}:")) && text.contains(&format!("`{k}`")),
                "{text}"
            );
        }
    }
}

#[test]
fn ten_megabyte_file_is_refused_without_parsing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.toml");
    let line = "# padding padding padding padding padding padding padding padding padding\n";
    let text = line.repeat(10 * 1024 * 1024 / line.len() + 1);
    std::fs::write(&path, &text).unwrap();
    let e = TaskSpec::load(&path).unwrap_err().0.remove(0);
    assert!(
        e.message.contains("larger than the 1048576 byte limit"),
        "{e}"
    );
    let e = TaskSpec::parse_str(&text, &path).unwrap_err().0.remove(0);
    assert!(e.message.contains("byte limit"), "{e}");
}

#[test]
fn a_missing_file_is_an_error_not_a_panic() {
    let e = TaskSpec::load(Path::new("/no/such/dir/spec.toml"))
        .unwrap_err()
        .0
        .remove(0);
    assert!(e.message.starts_with("cannot read the file"), "{e}");
}

#[test]
fn several_semantic_errors_are_reported_together() {
    let text = "[task]\nname = \"\"\nmax_steps = 0\ncontrol_hz = 0.0\n[robot]\nplugin = \"r\"\n[camera]\nwidth = 0\nheight = 10\nfov_y_deg = 200.0\nposition = [0.0, 0.0, 1.0]\nlook_at = [0.0, 0.0, 1.0]\n";
    let errs = TaskSpec::parse_str(text, Path::new("many.toml"))
        .unwrap_err()
        .0;
    let keys: Vec<_> = errs
        .iter()
        .map(|e| e.key.clone().unwrap_or_default())
        .collect();
    assert_eq!(
        keys,
        [
            "task.name",
            "task.max_steps",
            "task.control_hz",
            "camera.width",
            "camera.fov_y_deg",
            "camera.look_at"
        ]
    );
}
