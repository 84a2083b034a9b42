//! `--rerun FILE.rrd` on `collect`, `train`, `eval` and `keypoints` (a skil built with the
//! `rerun` feature): each file is read back by the rerun SDK's own decoder
//! (`python/scripts/rerun_recording.py`, `pip install -e 'python/[rerun]'`), which checks that it
//! holds the streams the command promises — camera frames with the matched keypoints and their
//! trails, the 3-D keypoints, the robot's links, commanded and executed actions, guard verdicts,
//! and during training the loss and learning-rate curves.
//!
//! Without the SDK the Python half says so and is skipped, unless `SKIL_REQUIRE_PYTHON_BRIDGE=1`
//! (as CI sets).

#![cfg(feature = "rerun")]

mod common;

use std::path::Path;
use std::process::Command;

use common::{ensure_weights, python_ready, root, skil, text};

/// Checks `rrd` with the rerun SDK against `require` (`ENTITY:ARCHETYPE[:MIN_ROWS]`); `false`
/// (after saying why) when the SDK is not installed.
fn check_recording(rrd: &Path, require: &[String]) -> bool {
    if !python_ready(
        "import rerun.experimental",
        "pip install -e 'python/[rerun]'",
    ) {
        return false;
    }
    let mut cmd = Command::new("python3");
    cmd.arg(root().join("python/scripts/rerun_recording.py"))
        .arg(rrd);
    for r in require {
        cmd.args(["--require", r]);
    }
    let o = cmd.output().expect("python3 runs");
    assert!(
        o.status.success(),
        "{} does not hold what it should:\n{}",
        rrd.display(),
        text(&o)
    );
    true
}

/// What every recording of a runtime holds after `ticks` ticks.
fn runtime_streams(ticks: usize) -> Vec<String> {
    [
        "world/camera:Transform3D",
        "world/camera/image:Pinhole",
        &format!("world/camera/image/rgb:Image:{ticks}"),
        &format!("world/camera/image/depth:DepthImage:{ticks}"),
        "world/camera/image/segmentation:SegmentationImage",
        // The links' poses per tick and their solids (the Sawyer URDF has cylinders).
        &format!("world/robot/*:Transform3D:{ticks}"),
        "world/robot/*:Cylinders3D",
        &format!("action/0/commanded:Scalars:{ticks}"),
        &format!("action/0/executed:Scalars:{ticks}"),
        &format!("guard/verdict:Scalars:{ticks}"),
        "episode:TextLog:2",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

#[test]
fn collect_train_eval_and_keypoints_write_recordings_the_rerun_sdk_reads() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = |name: &str| dir.path().join(name).display().to_string();
    let spec = "tasks/metaworld/button_press.toml";

    // The scripted expert: robot, camera, actions and guard; no keypoints (it needs none).
    let o = skil(&[
        "collect",
        spec,
        "--episodes",
        "1",
        "--seed",
        "3",
        "--out",
        &path("demos"),
        "--rerun",
        &path("collect.rrd"),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("rerun recording:"), "{}", text(&o));
    check_recording(&dir.path().join("collect.rrd"), &runtime_streams(10));

    ensure_weights();
    let o = skil(&["reference", spec, "--dataset", &path("demos")]);
    assert!(o.status.success(), "{}", text(&o));

    // Training: the loss and learning-rate curves, one row per step.
    let o = skil(&[
        "train",
        spec,
        "--dataset",
        &path("demos"),
        "--max-steps",
        "4",
        "--rerun",
        &path("train.rrd"),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    check_recording(
        &dir.path().join("train.rrd"),
        &[
            "train/loss:Scalars:4".to_string(),
            "train/lr:Scalars:4".to_string(),
        ],
    );

    // A trained policy: everything above plus the matched keypoints, on the image and in 3-D.
    let ticks = 12;
    let o = skil(&[
        "eval",
        spec,
        "--checkpoint",
        &path("demos/policy/best.safetensors"),
        "--reference",
        &path("demos/reference.safetensors"),
        "--episodes",
        "1",
        "--max-steps",
        &ticks.to_string(),
        "--out",
        &path("eval"),
        "--rerun",
        &path("eval.rrd"),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let mut streams = runtime_streams(ticks);
    streams.extend([
        format!("world/camera/image/keypoints:Points2D:{ticks}"),
        format!("world/camera/image/trails:LineStrips2D:{ticks}"),
        format!("world/keypoints:Points3D:{ticks}"),
        format!("world/keypoint_trails:LineStrips3D:{ticks}"),
    ]);
    check_recording(&dir.path().join("eval.rrd"), &streams);

    // A dataset episode's frames with their matched keypoints.
    let o = skil(&[
        "keypoints",
        spec,
        "--dataset",
        &path("demos"),
        "--episode",
        "0",
        "--out",
        &path("kp/episode.gif"),
        "--rerun",
        &path("keypoints.rrd"),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    check_recording(
        &dir.path().join("keypoints.rrd"),
        &[
            "world/camera/image/rgb:Image:10".to_string(),
            "world/camera/image/keypoints:Points2D:10".to_string(),
            "world/camera/image/trails:LineStrips2D:10".to_string(),
            "world/keypoints:Points3D".to_string(),
        ],
    );
}

/// `--rerun-connect` to an address where no viewer listens, or to a URL that is not a viewer's
/// proxy, is refused before any work.
#[test]
fn a_viewer_that_is_not_there_or_not_a_proxy_url_is_refused_before_any_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("demos").display().to_string();
    let collect = |address: &str| {
        skil(&[
            "collect",
            "tasks/metaworld/button_press.toml",
            "--episodes",
            "1",
            "--out",
            &out,
            "--rerun-connect",
            address,
        ])
    };
    // A port nobody listens on: the one a listener had before it closed.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let o = collect(&format!("127.0.0.1:{port}"));
    assert!(!o.status.success());
    assert!(
        text(&o).contains("no rerun viewer listens at 127.0.0.1:"),
        "{}",
        text(&o)
    );
    // Something listens, but the URL is not a viewer's proxy endpoint.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let o = collect(&format!("rerun+http://127.0.0.1:{port}/not-proxy"));
    assert!(!o.status.success());
    assert!(
        text(&o).contains("cannot stream to the rerun viewer"),
        "{}",
        text(&o)
    );
    assert!(!dir.path().join("demos").exists(), "nothing is written");

    // `keypoints --accuracy` writes tables, not frames: a recording is a usage error.
    let rrd = dir.path().join("accuracy.rrd");
    let o = skil(&[
        "keypoints",
        "tasks/metaworld/button_press.toml",
        "--dataset",
        &out,
        "--accuracy",
        "--rerun",
        &rrd.display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("cannot be used with"), "{}", text(&o));
    assert!(!rrd.exists(), "nothing is written");
}
