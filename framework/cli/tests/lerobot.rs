//! `skil dataset export --format lerobot` and `skil dataset import` on a collected dataset: the
//! export reads in the reference reader (`python/scripts/lerobot_dataset.py check`: pyarrow and
//! pandas against LeRobot v3's layout, and LeRobot's own class when installed), comes back bit
//! for bit, and a copy written the way LeRobot's writer lays datasets out (JPEG frames, no camera
//! features, no SKIL records) imports with the camera given and trains SKIL.
//!
//! The Python half needs pyarrow, pandas and Pillow (`pip install -e 'python/[lerobot]'`);
//! without them it says so and skips that half, unless `SKIL_REQUIRE_PYTHON_BRIDGE=1` (as CI
//! sets).

mod common;

use std::path::Path;
use std::process::Command;

use common::{ensure_weights, python_ready, root, skil, stdout, text};

/// Runs the reference script; `None` (after saying why) when its modules are missing.
fn reference_script(args: &[&str]) -> Option<std::process::Output> {
    if !python_ready(
        "import pyarrow, pandas, PIL",
        "pip install -e 'python/[lerobot]'",
    ) {
        return None;
    }
    let script = root().join("python/scripts/lerobot_dataset.py");
    Some(
        Command::new("python3")
            .arg(script)
            .args(args)
            .output()
            .expect("python3 runs"),
    )
}

fn same_files(a: &Path, b: &Path) {
    let mut names: Vec<_> = std::fs::read_dir(a)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    for n in names {
        let (x, y) = (
            std::fs::read(a.join(&n)).unwrap(),
            std::fs::read(b.join(&n)),
        );
        assert!(
            y.is_ok_and(|y| y == x),
            "{n:?} differs after the round trip"
        );
    }
}

#[test]
fn export_reads_in_the_reference_reader_round_trips_and_a_lerobot_written_copy_trains_skil() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = |name: &str| dir.path().join(name).display().to_string();
    let spec = "tasks/metaworld/button_press.toml";
    let o = skil(&[
        "collect",
        spec,
        "--episodes",
        "2",
        "--seed",
        "5",
        "--out",
        &path("demos"),
    ]);
    assert!(o.status.success(), "{}", text(&o));

    let o = skil(&[
        "dataset",
        "export",
        &path("demos"),
        "--format",
        "lerobot",
        &path("lerobot"),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(stdout(&o).contains("exported 2 episodes"), "{}", text(&o));

    let o = skil(&["dataset", "import", &path("lerobot"), &path("back")]);
    assert!(o.status.success(), "{}", text(&o));
    same_files(&dir.path().join("demos"), &dir.path().join("back"));

    let Some(o) = reference_script(&["check", &path("lerobot")]) else {
        return;
    };
    assert!(o.status.success(), "{}", text(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON summary");
    assert_eq!(summary["codebase_version"], "v3.0", "{summary}");
    assert_eq!(summary["episodes"], 2, "{summary}");
    assert!(
        summary["images_decoded"].as_u64().unwrap_or(0) > 0,
        "{summary}"
    );
    for f in [
        "observation.image",
        "observation.depth",
        "observation.state",
        "action",
    ] {
        assert!(
            summary["features"]
                .as_array()
                .unwrap()
                .iter()
                .any(|v| v == f),
            "{summary}"
        );
    }

    let o = reference_script(&["rewrite", &path("lerobot"), &path("foreign")]).expect("ready");
    assert!(o.status.success(), "{}", text(&o));
    // A dataset LeRobot wrote carries no camera model: without one the import is refused, and
    // nothing is written.
    let o = skil(&["dataset", "import", &path("foreign"), &path("imported")]);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("observation.camera.intrinsics"),
        "{}",
        text(&o)
    );
    assert!(!dir.path().join("imported").exists());

    let demos = skil_dataset::Dataset::open(&dir.path().join("demos")).unwrap();
    assert!(demos.meta().fps.is_some(), "collect records the frame rate");
    let c = &demos.meta().camera;
    let intrinsics = format!("{},{},{},{}", c.fx, c.fy, c.cx, c.cy);
    let pose: Vec<String> = c.camera_to_base.iter().map(|v| v.to_string()).collect();
    let o = skil(&[
        "dataset",
        "import",
        &path("foreign"),
        &path("imported"),
        "--intrinsics",
        &intrinsics,
        "--camera-pose",
        &pose.join(","),
        "--task",
        "button_press",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let imported = skil_dataset::Dataset::open(&dir.path().join("imported")).unwrap();
    assert_eq!(imported.meta().camera, *c);
    assert_eq!(imported.meta().fps, demos.meta().fps);
    let (a, b) = (
        demos.load_episode(1).unwrap(),
        imported.load_episode(1).unwrap(),
    );
    assert_eq!(a.state(), b.state());
    assert_eq!(a.action(), b.action());
    assert_eq!(a.depth(), b.depth());
    // JPEG is lossy: the frames are close, not equal.
    let err = a
        .rgb()
        .iter()
        .zip(b.rgb())
        .map(|(x, y)| f64::from(x.abs_diff(*y)))
        .sum::<f64>()
        / a.rgb().len() as f64;
    assert!(err < 8.0, "mean JPEG error {err}");

    ensure_weights();
    // Without the simulator's segment labels, objects are found as what stands on the table.
    let mask = "keypoints.mask={ source = \"depth-plane\" }";
    let o = skil(&[
        "reference",
        spec,
        "--dataset",
        &path("imported"),
        "--set",
        mask,
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = skil(&[
        "train",
        spec,
        "--dataset",
        &path("imported"),
        "--max-steps",
        "3",
        // The device path: sets the policy's and the backbone's device keys.
        "--device",
        "cpu",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        dir.path()
            .join("imported/policy/best.safetensors")
            .is_file(),
        "{}",
        text(&o)
    );
}
