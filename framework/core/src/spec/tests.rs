use super::*;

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
}
