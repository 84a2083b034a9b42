//! `skil validate` refuses every number a later command would trip over, naming its key and
//! line, and runs the checks `render` and `collect` make, so a spec that validates is not
//! refused later for a reason `validate` could have found.

mod common;

use std::path::{Path, PathBuf};

use common::{root, skil, stdout, text};

/// Writes `body` as `name` in `dir`, extending the repository's grasp-the-handle task.
fn child_of_task(dir: &Path, name: &str, body: &str) -> PathBuf {
    let base = root().join("tasks/real/grasp_cup_handle.toml");
    let path = dir.join(name);
    std::fs::write(
        &path,
        format!("extends = {:?}\n{body}", base.display().to_string()),
    )
    .expect("write spec");
    path
}

/// Runs `skil validate` on `spec` and returns its output, asserting it was refused.
fn refused(spec: &Path) -> String {
    let out = skil(&["validate", &spec.display().to_string()]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    stdout(&out)
}

/// The message of the error `validate` printed for `key` at `line` of `spec` (any column).
fn message_at<'a>(out: &'a str, spec: &Path, line: usize, key: &str) -> Option<&'a str> {
    let file = format!("  {}:{line}:", spec.display());
    let key = format!("`{key}`: ");
    out.lines()
        .filter_map(|l| l.strip_prefix(&file))
        .find_map(|rest| rest.split_once(&key).map(|(_, message)| message))
}

#[test]
fn non_finite_numbers_are_refused_at_their_key_and_line() {
    let dir = tempfile::tempdir().unwrap();
    // (body after the `extends` line, line of the value, key, what the message says)
    let cases = [
        (
            "[camera]\nlook_at = [0, inf, 0.1]\n",
            3,
            "camera.look_at[1]",
            "expected a finite number, found inf",
        ),
        (
            "[camera]\nposition = [0.5, nan, 0.6]\n",
            3,
            "camera.position[1]",
            "expected a finite number, found NaN",
        ),
        (
            "[camera]\nfov_y_deg = nan\n",
            3,
            "camera.fov_y_deg",
            "expected a finite number, found NaN",
        ),
        (
            "[safety]\nmax_ee_speed = inf\n",
            3,
            "safety.max_ee_speed",
            "expected a finite number, found inf",
        ),
        (
            "[safety]\nworkspace = { min = [0.2, -0.4, -inf], max = [0.8, 0.4, 0.6] }\n",
            3,
            "safety.workspace.min[2]",
            "expected a finite number, found -inf",
        ),
        (
            "[policy.train]\nlr = nan\n",
            3,
            "policy.train.lr",
            "expected a finite number, found NaN",
        ),
    ];
    for (i, (body, line, key, message)) in cases.iter().enumerate() {
        let spec = child_of_task(dir.path(), &format!("case{i}.toml"), body);
        let out = refused(&spec);
        assert_eq!(message_at(&out, &spec, *line, key), Some(*message), "{out}");
        // The NaN must not be blamed on another key (a NaN position once read as a camera
        // whose `look_at` sees nothing).
        assert_eq!(out.matches("\n  ").count(), 1, "one error only: {out}");
    }
}

#[test]
fn a_non_finite_expert_offset_is_refused_in_an_array_of_tables() {
    let dir = tempfile::tempdir().unwrap();
    // The task's expert is replaced: arrays of tables replace their base's.
    let spec = child_of_task(
        dir.path(),
        "offset.toml",
        "[[expert.phase]]\nname = \"above\"\nmove_to = { frame = \"cup.handle\", offset = [0.0, nan, 0.1] }\n",
    );
    let out = refused(&spec);
    assert_eq!(
        message_at(&out, &spec, 4, "expert.phase[0].move_to.offset[1]"),
        Some("expected a finite number, found NaN"),
        "{out}"
    );
}

#[test]
fn an_object_size_outside_its_category_limits_is_refused_by_validate() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("zone.toml");
    let base = root().join("tasks/base/franka_table.toml");
    std::fs::write(
        &spec,
        format!(
            "extends = {:?}\n[[scene.objects]]\nname = \"target\"\ncategory = \"zone\"\nparams = {{ size = [1e9, 0.12] }}\n",
            base.display().to_string()
        ),
    )
    .unwrap();
    let out = refused(&spec);
    assert_eq!(
        message_at(&out, &spec, 5, "scene.objects[0].params.size"),
        Some("components must lie in [0.01, 2], found [1000000000.0, 0.12]"),
        "{out}"
    );
}

#[test]
fn typed_numbers_outside_their_documented_limits_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "[scene.table]\nsize = [1e9, 1.0, 0.04]\n",
            3,
            "scene.table.size[0]",
            "must lie in (0, 10] m, found 1000000000",
        ),
        (
            "[camera]\nposition = [0.5, 1e4, 0.6]\n",
            3,
            "camera.position[1]",
            "must lie in [-100, 100] m, found 10000",
        ),
    ];
    for (i, (body, line, key, message)) in cases.iter().enumerate() {
        let spec = child_of_task(dir.path(), &format!("limit{i}.toml"), body);
        let out = refused(&spec);
        assert_eq!(message_at(&out, &spec, *line, key), Some(*message), "{out}");
    }
}

#[test]
fn validate_runs_the_simulator_checks_of_render() {
    let dir = tempfile::tempdir().unwrap();
    // Each is found only by building the scene: a part the cup does not have, and a camera
    // turned away from the table.
    let part = child_of_task(
        dir.path(),
        "part.toml",
        "[[expert.phase]]\nname = \"above\"\nmove_to = { frame = \"cup.spout\", offset = [0.0, 0.0, 0.1] }\n",
    );
    let out = refused(&part);
    let message = message_at(&out, &part, 4, "expert.phase[0].move_to.frame");
    assert!(message.is_some_and(|m| m.contains("cup.spout")), "{out}");
    let away = child_of_task(
        dir.path(),
        "away.toml",
        "[camera]\nlook_at = [3.0, 0.0, 2.0]\n",
    );
    let out = refused(&away);
    let message = message_at(&out, &away, 3, "camera.look_at");
    assert!(message.is_some_and(|m| m.contains("sees nothing")), "{out}");
    // `render` refuses them the same way.
    for spec in [&part, &away] {
        let out = skil(&[
            "render",
            &spec.display().to_string(),
            "--out",
            &dir.path().join("render").display().to_string(),
        ]);
        assert!(!out.status.success(), "{}", text(&out));
    }
}

#[test]
fn a_spec_that_validates_renders() {
    let dir = tempfile::tempdir().unwrap();
    // A small camera keeps the render quick.
    let spec = child_of_task(
        dir.path(),
        "small.toml",
        "[camera]\nwidth = 48\nheight = 48\n",
    );
    let out = skil(&["validate", &spec.display().to_string()]);
    assert!(out.status.success(), "{}", text(&out));
    let render = dir.path().join("render");
    let out = skil(&[
        "render",
        &spec.display().to_string(),
        "--seed",
        "3",
        "--split",
        "test",
        "--situation",
        "3",
        "--out",
        &render.display().to_string(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(render.join("rgb.png").is_file());
}
