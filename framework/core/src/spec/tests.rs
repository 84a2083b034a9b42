use super::*;
use crate::plugin::Registry;

fn parse(text: &str) -> Result<TaskSpec, SpecErrors> {
    TaskSpec::parse_str(text, Path::new("mem.toml"))
}

const MINIMAL: &str = "[task]\nname = \"t\"\n[robot]\nplugin = \"franka\"\n";

#[test]
fn minimal_spec_has_defaults() {
    let s = parse(MINIMAL).unwrap();
    assert_eq!(s.task.max_steps, 200);
    assert_eq!(s.task.control_hz, 10.0);
    assert!(s.policy.is_none());
}

#[test]
fn wrong_type_names_key_line_and_expectation() {
    let text = format!(
        "{MINIMAL}[policy]\nplugin = \"skil\"\nobs_horizon = 2\nprediction_horizon = 4\naction_horizon = 2\n[policy.train]\nbatch_size = \"big\"\n"
    );
    let e = parse(&text).unwrap_err();
    let e = &e.0[0];
    assert_eq!(e.key.as_deref(), Some("policy.train.batch_size"));
    assert_eq!(e.line, Some(11));
    assert!(e.message.contains("expected usize"), "{}", e.message);
}

#[test]
fn unknown_key_points_at_the_key() {
    let text = format!(
        "{MINIMAL}[camera]\nwidth = 64\nheight = 64\nfov_y_deg = 50.0\nposition = [1.0, 0.0, 1.0]\nlook_at = [0.0, 0.0, 0.0]\nfocus = 3\n"
    );
    let e = &parse(&text).unwrap_err().0[0];
    assert_eq!(e.key.as_deref(), Some("camera.focus"));
    assert_eq!(e.line, Some(11));
    assert!(e.message.contains("unknown field `focus`"), "{}", e.message);
}

#[test]
fn semantic_errors_are_all_reported() {
    let text = format!(
        "{MINIMAL}[keypoints]\nproposer = \"kmeans\"\ncount = 0\n[policy]\nplugin = \"skil\"\nobs_horizon = 2\nprediction_horizon = 4\naction_horizon = 8\n"
    );
    let errs = parse(&text).unwrap_err().0;
    let keys: Vec<_> = errs.iter().filter_map(|e| e.key.as_deref()).collect();
    assert_eq!(keys, ["keypoints.count", "policy.action_horizon"]);
    assert_eq!(errs[1].line, Some(12));
    assert_eq!(
        errs[1].message,
        "action horizon 8 exceeds the prediction horizon 4"
    );
}

#[test]
fn the_unread_eval_ensemble_key_is_refused_naming_the_policys_own() {
    // Lines 5–9: [policy] and its horizons; 10–12: [policy.eval] and its two keys.
    let text = format!(
        "{MINIMAL}[policy]\nplugin = \"skil\"\nobs_horizon = 2\nprediction_horizon = 4\naction_horizon = 2\n[policy.eval]\nepisodes_per_instance = 5\nensemble = 20\n"
    );
    let errs = located(&text);
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert_eq!(errs[0].0, "policy.eval.ensemble");
    assert_eq!(errs[0].1, Some(12));
    assert!(
        errs[0].2.contains("`[policy.params] ensemble`"),
        "{}",
        errs[0].2
    );
    // Without it the section parses.
    let text = text.replace("ensemble = 20\n", "");
    assert_eq!(
        parse(&text)
            .unwrap()
            .policy
            .unwrap()
            .eval
            .unwrap()
            .episodes_per_instance,
        5
    );
}

#[test]
fn extends_merges_tables_and_child_wins() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("base.toml"),
        "[task]\nname = \"base\"\nmax_steps = 50\n[robot]\nplugin = \"franka\"\n[robot.params]\naction = \"absolute\"\n",
    )
    .unwrap();
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let child = dir.path().join("sub/child.toml");
    std::fs::write(
        &child,
        "extends = \"../base.toml\"\n[task]\nname = \"child\"\n[robot.params]\nhome = [0.0]\n",
    )
    .unwrap();
    let s = TaskSpec::load(&child).unwrap();
    assert_eq!(s.task.name, "child");
    assert_eq!(s.task.max_steps, 50);
    assert_eq!(s.robot.params.len(), 2);
    assert_eq!(s.files().count(), 2);
}

#[test]
fn errors_in_a_base_point_into_the_base() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("base.toml"),
        "[task]\nname = \"b\"\ncontrol_hz = -1.0\n",
    )
    .unwrap();
    let child = dir.path().join("child.toml");
    std::fs::write(
        &child,
        "extends = \"base.toml\"\n[robot]\nplugin = \"franka\"\n",
    )
    .unwrap();
    let e = &TaskSpec::load(&child).unwrap_err().0[0];
    assert!(e.file.ends_with("base.toml"), "{}", e);
    assert_eq!(e.line, Some(3));
}

#[test]
fn extends_cycle_is_detected() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.toml"), "extends = \"b.toml\"\n").unwrap();
    std::fs::write(dir.path().join("b.toml"), "extends = \"a.toml\"\n").unwrap();
    let e = &TaskSpec::load(&dir.path().join("a.toml")).unwrap_err().0[0];
    assert!(e.message.contains("cycle"), "{e}");
    assert_eq!(e.key.as_deref(), Some("extends"));
}

#[test]
fn camera_model_from_fov_and_look_at() {
    let text = format!(
        "{MINIMAL}[camera]\nwidth = 64\nheight = 48\nfov_y_deg = 90.0\nposition = [1.0, 0.0, 1.0]\nlook_at = [0.0, 0.0, 0.0]\n"
    );
    let (k, e) = parse(&text).unwrap().camera_model().unwrap();
    assert!((k.fy - 24.0).abs() < 1e-9);
    assert!(
        (e.camera_to_base.translation.vector - nalgebra::Vector3::new(1.0, 0.0, 1.0)).norm()
            < 1e-12
    );
}

#[test]
fn unknown_plugins_are_reported_with_their_key() {
    let registry = Registry::new();
    let s = parse(MINIMAL).unwrap();
    let e = &s.check_plugins(&registry).unwrap_err().0[0];
    assert_eq!(e.key.as_deref(), Some("robot.plugin"));
    assert_eq!(e.line, Some(4));
    assert!(
        e.message.contains("no robot plugin named `franka`"),
        "{}",
        e.message
    );
    // The point tracker of `[tracker]` is checked as every other plugin.
    let tracked = parse(&format!(
        "{MINIMAL}[tracker]\nplugin = \"cotracker\"\nparams = {{ window = 15 }}\n"
    ))
    .unwrap();
    assert_eq!(
        tracked.tracker.as_ref().unwrap().params["window"].as_integer(),
        Some(15)
    );
    let errors = tracked.check_plugins(&registry).unwrap_err().0;
    let e = errors
        .iter()
        .find(|e| e.key.as_deref() == Some("tracker.plugin"))
        .expect("an error at tracker.plugin");
    assert!(
        e.message
            .contains("no point tracker plugin named `cotracker`"),
        "{}",
        e.message
    );
}

const CAMERA: &str = "[camera]\nwidth = 64\nheight = 48\nfov_y_deg = 50.0\nposition = [1.0, 0.0, 1.0]\nlook_at = [0.0, 0.0, 0.0]\n";

/// The (key, line) of every error of `text`.
fn located(text: &str) -> Vec<(String, Option<usize>, String)> {
    parse(text)
        .unwrap_err()
        .0
        .into_iter()
        .map(|e| (e.key.unwrap_or_default(), e.line, e.message))
        .collect()
}

#[test]
fn non_finite_numbers_are_named_at_their_element() {
    // MINIMAL is 4 lines; the camera starts on line 5.
    let text = format!(
        "{MINIMAL}{}",
        CAMERA.replace("[1.0, 0.0, 1.0]", "[0.5, nan, 0.6]")
    );
    let errs = located(&text);
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert_eq!(errs[0].0, "camera.position[1]");
    assert_eq!(errs[0].1, Some(9));
    assert_eq!(errs[0].2, "expected a finite number, found NaN");

    let text = format!(
        "{MINIMAL}{}",
        CAMERA.replace("[0.0, 0.0, 0.0]", "[0, inf, 0.1]")
    );
    let errs = located(&text);
    assert_eq!(errs[0].0, "camera.look_at[1]");
    assert_eq!(errs[0].1, Some(10));
    assert_eq!(errs[0].2, "expected a finite number, found inf");
}

#[test]
fn non_finite_numbers_in_plugin_params_are_refused() {
    let text =
        "[task]\nname = \"t\"\n[robot]\nplugin = \"franka\"\nparams = { home = [0.0, -inf] }\n";
    let errs = located(text);
    assert_eq!(
        errs,
        [(
            "robot.params.home[1]".to_string(),
            Some(5),
            "expected a finite number, found -inf".to_string()
        )]
    );
}

#[test]
fn every_non_finite_number_is_reported_in_file_order() {
    let text = format!(
        "{MINIMAL}{CAMERA}[policy]\nplugin = \"skil\"\nobs_horizon = 2\nprediction_horizon = 4\naction_horizon = 2\n[policy.train]\nlr = nan\n[safety]\nmax_ee_speed = inf\n"
    )
    .replace("fov_y_deg = 50.0", "fov_y_deg = -nan");
    let keys: Vec<_> = located(&text).into_iter().map(|(k, l, _)| (k, l)).collect();
    assert_eq!(
        keys,
        [
            ("camera.fov_y_deg".to_string(), Some(8)),
            ("policy.train.lr".to_string(), Some(17)),
            ("safety.max_ee_speed".to_string(), Some(19)),
        ]
    );
}

#[test]
fn non_finite_numbers_in_a_base_point_into_the_base() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("base.toml"),
        "[task]\nname = \"b\"\n[robot]\nplugin = \"franka\"\n[safety]\nmargin = 0.01\nmax_joint_speed = nan\n",
    )
    .unwrap();
    let child = dir.path().join("child.toml");
    std::fs::write(&child, "extends = \"base.toml\"\n[task]\nname = \"c\"\n").unwrap();
    let e = &TaskSpec::load(&child).unwrap_err().0[0];
    assert!(e.file.ends_with("base.toml"), "{e}");
    assert_eq!(e.key.as_deref(), Some("safety.max_joint_speed"));
    assert_eq!(e.line, Some(7));
}

#[test]
fn numbers_outside_their_limits_are_refused_with_the_limit() {
    let cases = [(
        "[safety]\nobstacles = [{ sphere = { radius = 0.1, position = [0.0, 1e3, 0.0] } }]\n",
        "safety.obstacles[0].sphere.position[1]",
        Some(6),
        "must lie in [-100, 100] m, found 1000",
    )];
    let rate = (
        MINIMAL.replace("name = \"t\"\n", "name = \"t\"\ncontrol_hz = 1e6\n"),
        "task.control_hz",
        Some(3),
        "must lie in (0, 1000] Hz, found 1000000",
    );
    let cases = cases
        .map(|(extra, key, line, message)| (format!("{MINIMAL}{extra}"), key, line, message))
        .into_iter()
        .chain([rate]);
    for (text, key, line, message) in cases {
        let errs = located(&text);
        assert!(
            errs.iter()
                .any(|(k, l, m)| k == key && *l == line && m == message),
            "{key}: {errs:?}"
        );
    }
}

/// Sections the framework does not define are kept, as written, for the environment.
#[test]
fn environment_sections_are_kept_for_the_environment() {
    let s = parse(&format!(
        "{MINIMAL}[scene]\ntable = {{ size = [1.0, 1.0, 0.04], position = [0.5, 0.0, 0.02] }}\n[polciy]\nplugin = \"x\"\n"
    ))
    .unwrap();
    assert_eq!(s.section_names().collect::<Vec<_>>(), ["polciy", "scene"]);
    assert_eq!(
        s.section_value("scene.table.position[2]")
            .and_then(|v| v.as_float()),
        Some(0.02)
    );
    let e = s.unclaimed_sections("sim", &["scene"]);
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].key.as_deref(), Some("polciy"));
    assert_eq!(e[0].line, Some(7));
    assert!(
        e[0].message.contains("unknown section `[polciy]`"),
        "{}",
        e[0]
    );
    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Table {
        size: [f64; 3],
        position: [String; 3],
    }
    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Scene {
        table: Table,
    }
    let e = s.section::<Scene>("scene").unwrap_err();
    assert_eq!(e.key.as_deref(), Some("scene.table.position[0]"));
    assert_eq!(e.line, Some(6));
    assert!(s.section::<Scene>("expert").unwrap().is_none());
}

#[test]
fn every_task_spec_of_the_repository_is_within_the_limits() {
    let tasks = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tasks");
    let mut n = 0;
    for group in std::fs::read_dir(&tasks).unwrap() {
        for f in std::fs::read_dir(group.unwrap().path()).unwrap() {
            let f = f.unwrap().path();
            if f.extension().is_some_and(|e| e == "toml") {
                TaskSpec::load(&f).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
    }
    assert!(n >= 6);
}

/// A spec file on disk for the `--set` tests.
fn spec_file(text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join("t.toml");
    std::fs::write(&path, text).expect("write");
    (dir, path)
}

fn set(text: &str) -> SpecOverride {
    SpecOverride::parse(text).expect("override")
}

const WITH_POLICY: &str = "[task]\nname = \"t\"\n[robot]\nplugin = \"franka\"\n[policy]\nplugin = \"skil\"\nobs_horizon = 2\nprediction_horizon = 4\naction_horizon = 2\n[policy.train]\nepochs = 5\n";

#[test]
fn an_inline_table_override_replaces_the_table_and_a_key_override_changes_one_key() {
    let text = format!("{WITH_POLICY}[policy.params]\nlayers = 2\nheads = 4\n");
    let (_dir, path) = spec_file(&text);
    let spec = TaskSpec::load_with(&path, &[set("policy.params={ layers = 3 }")]).expect("spec");
    let params = &spec.content()["policy"]["params"];
    assert_eq!(params.get("layers").and_then(|v| v.as_integer()), Some(3));
    assert!(
        params.get("heads").is_none(),
        "the inline table replaced the table: {params}"
    );
    let spec = TaskSpec::load_with(&path, &[set("policy.params.layers=3")]).expect("spec");
    let params = &spec.content()["policy"]["params"];
    assert_eq!(params.get("heads").and_then(|v| v.as_integer()), Some(4));
}

#[test]
fn overrides_set_keys_in_order_and_keep_the_files() {
    let (_dir, path) = spec_file(WITH_POLICY);
    let spec = TaskSpec::load_with(
        &path,
        &[
            set("policy.train.epochs=7"),
            set("task.max_steps = 50"),
            set("policy.train.epochs=9"),
            set("scene.background=[0.1, 0.2, 0.3]"),
        ],
    )
    .expect("spec");
    assert_eq!(
        spec.policy
            .as_ref()
            .and_then(|p| p.train.as_ref())
            .map(|t| t.epochs),
        Some(9)
    );
    assert_eq!(spec.task.max_steps, 50);
    // An environment section can be set too; it is kept for the environment.
    assert_eq!(
        spec.section_value("scene.background")
            .map(ToString::to_string)
            .as_deref(),
        Some("[0.1, 0.2, 0.3]")
    );
    assert_eq!(spec.path(), path.as_path());
    assert_eq!(spec.files().count(), 1);
    let given: Vec<&str> = spec.overrides().collect();
    assert_eq!(
        given,
        [
            "policy.train.epochs=7",
            "task.max_steps = 50",
            "policy.train.epochs=9",
            "scene.background=[0.1, 0.2, 0.3]"
        ]
    );
    assert_eq!(
        spec.content()["policy"]["train"]["epochs"].as_integer(),
        Some(9)
    );
}

#[test]
fn an_override_is_checked_like_the_file_and_named_in_the_error() {
    let (_dir, path) = spec_file(WITH_POLICY);
    let e = TaskSpec::load_with(&path, &[set("policy.train.epochs=many")]).unwrap_err();
    let e = &e.0[0];
    assert_eq!(
        e.file,
        std::path::PathBuf::from("--set policy.train.epochs=many")
    );
    assert_eq!(e.key.as_deref(), Some("policy.train.epochs"));
    assert_eq!(e.line, None);
    assert!(e.message.contains("expected usize"), "{}", e.message);
    assert!(
        e.to_string()
            .starts_with("--set policy.train.epochs=many: `policy.train.epochs`: "),
        "{e}"
    );
    // Unknown keys and the documented limits are refused as in a file.
    let e = TaskSpec::load_with(&path, &[set("policy.train.epochz=3")]).unwrap_err();
    assert!(e.to_string().contains("--set policy.train.epochz=3"), "{e}");
    assert!(e.to_string().contains("unknown field `epochz`"), "{e}");
    let e = TaskSpec::load_with(&path, &[set("task.control_hz=-1")]).unwrap_err();
    assert!(e.to_string().contains("--set task.control_hz=-1"), "{e}");
}

#[test]
fn malformed_overrides_say_what_is_wrong() {
    for (text, want) in [
        ("policy.train.epochs", "expected KEY=VALUE"),
        ("policy..epochs=1", "not a dotted key"),
        ("scene.objects[0].category=cup", "array items cannot be set"),
        ("extends=base.toml", "cannot be overridden"),
        ("task.seed=", "no value after"),
    ] {
        let e = SpecOverride::parse(text).unwrap_err();
        assert_eq!(e.file, std::path::PathBuf::from(format!("--set {text}")));
        assert!(e.message.contains(want), "{text}: {}", e.message);
    }
    // A value that is not TOML is a string; one that is keeps its type.
    assert_eq!(
        set("keypoints.proposer=kmeans").value().as_str(),
        Some("kmeans")
    );
    assert_eq!(set("task.seed=3").value().as_integer(), Some(3));
    assert_eq!(set("policy.train.lr=1e-4").value().as_float(), Some(1e-4));
}
