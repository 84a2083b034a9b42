//! Inputs that once hung `skil robot` or gave misleading messages (an IK target far out of reach,
//! a seed of the wrong length, broken or oversized URDF files), and a damaged dataset that
//! `skil describe` once called up to date.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::{root, skil, stderr, stdout, text};
use skil_core::plugin::{EpisodeSetup, Split};
use skil_core::spec::TaskSpec;
use skil_dataset::{
    CameraMeta, DatasetHeader, DatasetWriter, EpisodeData, EpisodeInfo, episode_file_name,
    spec_hash,
};

const CUP: &str = "tasks/real/grasp_cup_handle.toml";

#[test]
fn ik_of_a_target_far_out_of_reach_fails_at_once() {
    let t = Instant::now();
    let out = skil(&[
        "robot", "franka", "--ik", "5e307", "0", "0.4", "0", "1", "0", "0",
    ]);
    let took = t.elapsed();
    assert!(!out.status.success(), "{}", text(&out));
    // Loading the plugin and the URDF takes well under a second; the solver is never started.
    assert!(took < Duration::from_secs(20), "{took:?}");
    let s = stdout(&out);
    assert!(
        s.contains("5.000e307 m from the base link") && s.contains("out of reach"),
        "{}",
        text(&out)
    );
}

#[test]
fn a_seed_of_the_wrong_length_is_only_a_seed_error() {
    let out = skil(&[
        "robot", "franka", "--ik", "0.5", "0", "0.4", "0", "1", "0", "0", "--seed", "1", "2",
    ]);
    assert!(!out.status.success(), "{}", text(&out));
    let all = format!("{}{}", stdout(&out), stderr(&out));
    assert!(
        all.contains("IK seed: expected 7 joint values, got 2"),
        "{}",
        text(&out)
    );
    assert!(
        !all.contains("not reachable") && !all.contains("no solution"),
        "{}",
        text(&out)
    );
}

#[test]
fn broken_and_oversized_urdfs_name_the_file_and_the_fault() {
    let dir = tempfile::tempdir().unwrap();
    let broken = dir.path().join("broken.urdf");
    std::fs::write(
        &broken,
        "<robot name='x'>\n  <link name='a'/>\n  <link name='b'>\n</robot>\n",
    )
    .unwrap();
    let out = skil(&["robot", broken.to_str().unwrap()]);
    assert!(!out.status.success(), "{}", text(&out));
    let e = stderr(&out);
    assert!(
        e.contains("broken.urdf") && e.contains("line 4"),
        "{}",
        text(&out)
    );
    assert!(!e.contains("No elements found"), "{}", text(&out));

    let huge = dir.path().join("huge.urdf");
    let file = std::fs::File::create(&huge).unwrap();
    file.set_len(64 << 20).unwrap();
    let out = skil(&["robot", huge.to_str().unwrap()]);
    assert!(!out.status.success(), "{}", text(&out));
    let e = stderr(&out);
    assert!(
        e.contains("huge.urdf") && e.contains("too large") && e.contains("limit is 33554432"),
        "{}",
        text(&out)
    );
}

/// A dataset of `episodes` episodes of 2 rendered frames of the cup task.
fn sim_dataset(dir: &Path, episodes: u64) {
    let r = skil_core::plugin::Registry::new();
    skil_robot_franka::register(&r).unwrap();
    skil_masks::register(&r).unwrap();
    skil_proposers::register(&r).unwrap();
    skil_backbone_dinov2::register(&r).unwrap();
    skil_sim::register(&r).unwrap();
    skil_policy_skil::register(&r).unwrap();
    let spec = TaskSpec::validate(&root().join(CUP), &r).unwrap();
    let mut task = skil_sim::SimRun::from_spec(&spec, &r).unwrap();
    let mut writer = None;
    for e in 0..episodes {
        let mut frames = Vec::new();
        for seed in [2 * e, 2 * e + 1] {
            task.reset(&EpisodeSetup {
                seed,
                split: Split::Train,
                situation: 0,
                instance: None,
            })
            .unwrap();
            frames.push(task.render());
        }
        let f0 = &frames[0];
        let w = writer.get_or_insert_with(|| {
            let header = DatasetHeader::new(
                &spec_hash(&spec).unwrap(),
                &spec.task.name,
                "franka",
                CameraMeta::new(&f0.intrinsics, &f0.extrinsics),
                1,
                1,
            );
            DatasetWriter::create(dir, header, true).unwrap()
        });
        let mut ep = EpisodeData::new(f0.rgb.width(), f0.rgb.height(), 1, Some(1), true);
        for f in &frames {
            ep.push_frame(f, &[0.0], Some(&[0.0])).unwrap();
        }
        let info = EpisodeInfo {
            labels: f0.labels.as_deref().cloned(),
            ..EpisodeInfo::demo("franka")
        };
        w.write_episode(&ep, info).unwrap();
    }
}

#[test]
fn describe_refuses_a_truncated_episode_even_with_a_fresh_cache() {
    // The DINOv2 weights must be in the cache (`skil weights fetch dinov2-small`); the keypoints
    // tests fetch them.
    let tmp = tempfile::tempdir().unwrap();
    let data_dir = tmp.path().join("data");
    sim_dataset(&data_dir, 2);
    let d = data_dir.to_str().unwrap();
    let out = skil(&["reference", CUP, "--dataset", d]);
    assert!(out.status.success(), "{}", text(&out));
    let out = skil(&["describe", CUP, "--dataset", d]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        stdout(&out).contains("described 2 episodes"),
        "{}",
        text(&out)
    );

    let episode = data_dir.join(episode_file_name(1));
    let len = std::fs::metadata(&episode).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&episode)
        .unwrap()
        .set_len(len / 2)
        .unwrap();
    let out = skil(&["describe", CUP, "--dataset", d]);
    assert!(!out.status.success(), "{}", text(&out));
    assert!(!stdout(&out).contains("up to date"), "{}", text(&out));
    let e = stderr(&out);
    assert!(
        e.contains(&episode_file_name(1)) && e.contains("the file changed"),
        "{}",
        text(&out)
    );
}
