//! The simulator's sections: parse errors and checks located at file, line and key, as the
//! framework's own sections' are.

use std::path::Path;

use super::*;

const MINIMAL: &str = "[task]\nname = \"t\"\n[robot]\nplugin = \"franka\"\n";

/// The (key, line, message) of every error of the simulator's sections of `text`.
fn located(text: &str) -> Vec<(String, Option<usize>, String)> {
    let spec =
        TaskSpec::parse_str(text, Path::new("mem.toml")).expect("the framework's sections parse");
    SimSpec::from_task(&spec)
        .unwrap_err()
        .0
        .into_iter()
        .map(|e| (e.key.unwrap_or_default(), e.line, e.message))
        .collect()
}

#[test]
fn numbers_outside_their_limits_are_refused_with_the_limit() {
    let cases = [
        (
            "[scene]\ntable = { size = [1e9, 1.0, 0.04] }\n",
            "scene.table.size[0]",
            Some(6),
            "must lie in (0, 10] m, found 1000000000",
        ),
        (
            "[scene]\ntable = { size = [1.0, 1.0, 0.04], position = [0.5, 0.0, -1e4] }\n",
            "scene.table.position[2]",
            Some(6),
            "must lie in [-100, 100] m, found -10000",
        ),
        (
            "[scene]\n[[scene.objects]]\nname = \"a\"\ncategory = \"cup\"\nyaw_deg = [0.0, 1e5]\n",
            "scene.objects[0].yaw_deg[1]",
            Some(9),
            "must lie in [-360, 360] degrees, found 100000",
        ),
        (
            "[scene]\n[[scene.objects]]\nname = \"a\"\ncategory = \"cup\"\n[[expert.phase]]\nname = \"p\"\nmove_to = { frame = \"a\", offset = [0.0, 0.0, 50.0] }\n",
            "expert.phase[0].move_to.offset[2]",
            Some(11),
            "must lie in [-10, 10] m, found 50",
        ),
        (
            "[[expert.phase]]\nname = \"p\"\nmove_by = [0.0, 0.0, 0.1]\nspeed = 100.0\n",
            "expert.phase[0].speed",
            Some(8),
            "must lie in (0, 10] m/s, found 100",
        ),
        (
            "[success]\nall = [{ lifted = { object = \"a\", height = 0.0 } }]\n",
            "success.all[0].lifted.height",
            Some(6),
            "must lie in (0, 10] m, found 0",
        ),
    ];
    for (extra, key, line, message) in cases {
        let errs = located(&format!("{MINIMAL}{extra}"));
        assert!(
            errs.iter()
                .any(|(k, l, m)| k == key && *l == line && m == message),
            "{key}: {errs:?}"
        );
    }
}

/// The malformed-spec corpus of the simulator's sections (`tests/bad_specs`).
#[test]
fn bad_sections_get_their_own_located_error() {
    let cases = [
        (
            "bad_enum.toml",
            "expert.phase[0].gripper",
            Some(9),
            "unknown variant `squeeze`, expected `open` or `close`",
        ),
        (
            "unknown_object.toml",
            "success.all[0].object",
            Some(13),
            "no object named `mug` in [scene] (objects: cup)",
        ),
        ("expert_noise.toml", "expert.noise.position", Some(9), "0.5"),
    ];
    for (file, key, line, message) in cases {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/bad_specs")
            .join(file);
        let spec = TaskSpec::load(&path).expect("the framework's sections parse");
        let errors = SimSpec::from_task(&spec)
            .expect_err("a bad section was accepted")
            .0;
        let e = &errors[0];
        assert!(e.file.ends_with(file), "{e}");
        assert_eq!(e.key.as_deref(), Some(key), "{e}");
        assert_eq!(e.line, line, "{e}");
        assert!(e.message.contains(message), "{e}");
    }
}

#[test]
fn a_section_the_simulator_does_not_read_is_an_error_at_its_line() {
    let errs = located(&format!("{MINIMAL}[secne]\nobjects = []\n"));
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert_eq!(errs[0].0, "secne");
    assert_eq!(errs[0].1, Some(5));
    assert!(errs[0].2.contains("unknown section `[secne]`"), "{errs:?}");
}

#[test]
fn every_task_spec_of_the_repository_parses() {
    let tasks = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tasks");
    let mut n = 0;
    for group in std::fs::read_dir(&tasks).expect("tasks/") {
        for f in std::fs::read_dir(group.expect("a task group").path()).expect("a task group") {
            let f = f.expect("a task file").path();
            if f.extension().is_some_and(|e| e == "toml") {
                let spec = TaskSpec::load(&f).unwrap_or_else(|e| panic!("{e}"));
                SimSpec::from_task(&spec).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
    }
    assert!(n >= 6);
}
