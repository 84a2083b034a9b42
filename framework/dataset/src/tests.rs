use nalgebra::{Isometry3, Vector3};

use super::*;
use skil_core::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, RgbImage, SegmentationImage,
};

const W: u32 = 5;
const H: u32 = 4;

fn header() -> DatasetHeader {
    let k = CameraIntrinsics::from_fov_y(W, H, 60.0);
    let e = CameraExtrinsics {
        camera_to_base: Isometry3::new(Vector3::new(1.0, 0.0, 0.7), Vector3::new(0.1, -2.0, 0.3)),
    };
    DatasetHeader::new("abc123", "pick", "franka", CameraMeta::new(&k, &e), 8, 7)
}

/// A deterministic frame whose every value depends on `t`.
fn frame(t: usize) -> CameraFrame {
    let n = (W * H) as usize;
    let rgb = (0..3 * n).map(|i| (i * 7 + t * 13) as u8).collect();
    let depth = (0..n).map(|i| 0.5 + (i + t) as f32 * 0.01).collect();
    let seg = (0..n).map(|i| ((i + t) % 5) as u16).collect();
    let k = CameraIntrinsics::from_fov_y(W, H, 60.0);
    CameraFrame {
        rgb: RgbImage::from_raw(W, H, rgb).unwrap(),
        depth: DepthImage::from_raw(W, H, depth).unwrap(),
        segmentation: Some(SegmentationImage::from_raw(W, H, seg).unwrap()),
        labels: None,
        segment_poses: None,
        intrinsics: k,
        extrinsics: CameraExtrinsics {
            camera_to_base: Isometry3::identity(),
        },
        stamp: t as f64 * 0.1,
    }
}

fn episode(frames: usize, actions: bool) -> EpisodeData {
    let mut ep = EpisodeData::new(W, H, 8, actions.then_some(7), true);
    for t in 0..frames {
        let state: Vec<f32> = (0..8).map(|i| (i + t) as f32 * 0.5).collect();
        let action: Vec<f32> = (0..7).map(|i| -(i as f32) + t as f32).collect();
        ep.push_frame(&frame(t), &state, actions.then_some(action.as_slice()))
            .unwrap();
    }
    ep
}

fn write(dir: &std::path::Path) -> DatasetMeta {
    let mut w = DatasetWriter::create(dir, header(), false).unwrap();
    w.write_episode(
        &episode(3, true),
        EpisodeInfo {
            embodiment: "franka".into(),
            seed: Some(7),
            split: Some("train".into()),
            situation: Some(0),
            success: Some(true),
            labels: Some(skil_core::types::SegmentLabels::new(vec![
                skil_core::types::SegmentLabel {
                    object: "cup".into(),
                    part: "body".into(),
                },
            ])),
        },
    )
    .unwrap();
    w.write_episode(&episode(2, false), EpisodeInfo::demo("human"))
        .unwrap();
    w.finish()
}

#[test]
fn reloads_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let meta = write(dir.path());
    let data = Dataset::open(dir.path()).unwrap();
    assert_eq!(data.meta(), &meta);
    assert_eq!(data.len(), 2);
    assert_eq!(data.load_episode(0).unwrap(), episode(3, true));
    let human = data.load_episode(1).unwrap();
    assert_eq!(human, episode(2, false));
    assert_eq!(human.action_at(0), None);
    assert!(!data.meta().episodes[1].has_actions);
    assert_eq!(data.meta().episodes[1].embodiment, "human");
    let (rgb, depth, seg) = human.images_at(1);
    let f = frame(1);
    assert_eq!((rgb, depth, seg), (f.rgb, f.depth, f.segmentation));
    let ep0 = data.load_episode(0).unwrap();
    let cf = data.camera_frame(0, &ep0, 2, 0.1).unwrap();
    assert_eq!(cf.rgb, frame(2).rgb);
    assert_eq!(cf.labels.as_ref().unwrap().ids_of("cup").unwrap(), vec![1]);
    assert!((cf.stamp - 0.2).abs() < 1e-12);
    assert!(data.camera_frame(0, &ep0, 3, 0.1).is_err());
    let (k, e) = data.meta().camera.model();
    let (k0, e0) = header().camera.model();
    assert_eq!(k, k0);
    assert!(
        (e.camera_to_base.translation.vector - e0.camera_to_base.translation.vector).norm() < 1e-12
    );
}

#[test]
fn identical_input_gives_identical_bytes() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    write(a.path());
    write(b.path());
    let mut names: Vec<_> = std::fs::read_dir(a.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    assert_eq!(
        names.len(),
        3,
        "meta.json and two episodes, no temporaries: {names:?}"
    );
    for n in names {
        let x = std::fs::read(a.path().join(&n)).unwrap();
        let y = std::fs::read(b.path().join(&n)).unwrap();
        assert!(x == y, "{n:?} differs between two identical writes");
    }
}

#[test]
fn meta_keys_are_sorted() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path());
    let text = std::fs::read_to_string(dir.path().join(META_FILE)).unwrap();
    // serde_json's `Value` keeps objects in a sorted map, so written back it has every key in
    // sorted order: the file must equal that text.
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    let sorted = serde_json::to_string_pretty(&value).unwrap() + "\n";
    assert_eq!(text, sorted, "meta.json's keys are not in sorted order");
    assert!(!text.contains("time"), "no timestamps in meta.json");
}

#[test]
fn refuses_a_non_empty_folder_unless_asked() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path());
    std::fs::write(dir.path().join("notes.txt"), "keep me").unwrap();
    let err = DatasetWriter::create(dir.path(), header(), false).unwrap_err();
    assert!(
        matches!(err, DatasetError::NotEmpty { entries: 4, .. }),
        "{err}"
    );
    let w = DatasetWriter::create(dir.path(), header(), true).unwrap();
    assert!(w.meta().episodes.is_empty());
    assert!(!dir.path().join("episode_00000.safetensors").exists());
    assert!(
        dir.path().join("notes.txt").exists(),
        "foreign files are left alone"
    );
    assert!(Dataset::open(dir.path()).unwrap().is_empty());
}

#[cfg(unix)]
fn dead_pid() -> u32 {
    crate::unheld_pid()
}

#[cfg(unix)]
#[test]
fn a_new_writer_removes_what_killed_writers_left() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A collect killed while writing meta.json before its first episode: only the temporary.
    let dead = dead_pid();
    let meta_tmp = d.join(format!(".meta.json.tmp-{dead}"));
    std::fs::write(&meta_tmp, b"{\"format\": \"skil-data").unwrap();
    let w = DatasetWriter::create(d, header(), false).expect("only a dead writer's temporary");
    drop(w);
    assert!(!meta_tmp.exists());

    // One killed while writing its second episode, then collect --overwrite.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d);
    let ep_tmp = d.join(format!(".episode_00002.safetensors.tmp-{dead}"));
    std::fs::write(&ep_tmp, b"partial").unwrap();
    // A writer that is alive (pid 1 always is) keeps its temporary.
    let live_tmp = d.join(".episode_00009.safetensors.tmp-1");
    std::fs::write(&live_tmp, b"being written").unwrap();
    let mut w = DatasetWriter::create(d, header(), true).unwrap();
    assert!(!ep_tmp.exists());
    assert!(live_tmp.exists());
    std::fs::remove_file(&live_tmp).unwrap();
    w.write_episode(&episode(2, true), EpisodeInfo::demo("franka"))
        .unwrap();
    let mut names: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, ["episode_00000.safetensors", "meta.json"]);
}

#[test]
fn a_changed_episode_file_is_detected() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path());
    let p = dir.path().join(episode_file_name(0));
    let mut bytes = std::fs::read(&p).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&p, bytes).unwrap();
    let err = Dataset::open(dir.path())
        .unwrap()
        .load_episode(0)
        .unwrap_err();
    assert!(err.to_string().contains("sha256"), "{err}");
}

#[test]
fn wrong_shapes_are_named() {
    let mut ep = EpisodeData::new(W, H, 8, Some(7), false);
    let n = (W * H) as usize;
    let err = ep
        .push_raw(
            &vec![0; 3 * n],
            &vec![0.0; n],
            None,
            &[0.0; 3],
            Some(&[0.0; 7]),
        )
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "frame 0 state: expected 8 values, got 3 values"
    );
    let err = ep
        .push_raw(&vec![0; 3 * n], &vec![0.0; n], None, &[0.0; 8], None)
        .unwrap_err();
    assert!(err.to_string().contains("frame 0 action"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let mut w = DatasetWriter::create(dir.path(), header(), false).unwrap();
    let mut other = EpisodeData::new(W, H, 9, None, false);
    other
        .push_raw(&vec![0; 3 * n], &vec![0.0; n], None, &[0.0; 9], None)
        .unwrap();
    let err = w
        .write_episode(&other, EpisodeInfo::demo("human"))
        .unwrap_err();
    assert!(
        err.to_string().contains("the dataset's state size"),
        "{err}"
    );
    let empty = EpisodeData::new(W, H, 8, None, false);
    assert!(w.write_episode(&empty, EpisodeInfo::demo("x")).is_err());
    assert!(
        Dataset::open(dir.path()).unwrap().is_empty(),
        "failed writes add no entries"
    );
}

#[test]
fn not_a_dataset_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let err = Dataset::open(dir.path()).unwrap_err();
    assert!(err.to_string().contains("meta.json"), "{err}");
    std::fs::write(dir.path().join(META_FILE), "{\"format\": 3}").unwrap();
    let err = Dataset::open(dir.path()).unwrap_err();
    assert!(err.to_string().contains("not a dataset meta.json"), "{err}");
}

/// Segment poses of frame `t`: two segments, the second without a body.
fn poses(t: usize) -> skil_core::types::SegmentPoses {
    let p = Isometry3::new(
        Vector3::new(0.5 + t as f64 * 0.01, -0.1, 0.02),
        Vector3::new(0.0, 0.0, 0.1 * t as f64),
    );
    skil_core::types::SegmentPoses::new(vec![Some(p), None])
}

#[test]
fn segment_poses_round_trip_and_must_be_given_for_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let mut ep = EpisodeData::new(W, H, 8, Some(7), true);
    for t in 0..3 {
        let mut f = frame(t);
        f.segment_poses = Some(poses(t));
        ep.push_frame(&f, &[0.0; 8], Some(&[0.0; 7])).unwrap();
    }
    let mut w = DatasetWriter::create(dir.path(), header(), false).unwrap();
    w.write_episode(&ep, EpisodeInfo::demo("franka")).unwrap();
    let data = Dataset::open(dir.path()).unwrap();
    let back = data.load_episode(0).unwrap();
    assert!(back.has_segment_poses());
    let cf = data.camera_frame(0, &back, 2, 0.1).unwrap();
    let got = cf.segment_poses.unwrap();
    let want = poses(2);
    assert!(got.get(2).is_none());
    let (g, w) = (got.get(1).unwrap(), want.get(1).unwrap());
    assert!((g.translation.vector - w.translation.vector).norm() < 1e-6);
    assert!(g.rotation.angle_to(&w.rotation) < 1e-5);

    // A frame without poses after frames with them, or with another segment count, is refused.
    let e = ep
        .push_frame(&frame(3), &[0.0; 8], Some(&[0.0; 7]))
        .unwrap_err();
    assert!(e.to_string().contains("segment poses"), "{e}");
    let mut f = frame(3);
    f.segment_poses = Some(skil_core::types::SegmentPoses::new(vec![None]));
    assert!(ep.push_frame(&f, &[0.0; 8], Some(&[0.0; 7])).is_err());
    assert_eq!(ep.frames(), 3);
}

/// A video of another embodiment: frames only, no state, no actions.
fn video(frames: usize) -> EpisodeData {
    let mut ep = EpisodeData::new(W, H, 0, None, true);
    for t in 0..frames {
        ep.push_frame(&frame(t + 10), &[], None).unwrap();
    }
    ep
}

#[test]
fn a_video_episode_has_no_state_or_action_tensors_and_fits_a_robot_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = DatasetWriter::create(dir.path(), header(), false).unwrap();
    w.write_episode(&episode(3, true), EpisodeInfo::demo("franka"))
        .unwrap();
    w.write_episode(&video(4), EpisodeInfo::demo("human"))
        .unwrap();
    // A state-less episode that claims actions is not a video: its state is the wrong size.
    let mut bad = EpisodeData::new(W, H, 0, Some(7), true);
    bad.push_frame(&frame(0), &[], Some(&[0.0; 7])).unwrap();
    let err = w
        .write_episode(&bad, EpisodeInfo::demo("franka"))
        .unwrap_err();
    assert!(err.to_string().contains("state size"), "{err}");
    let meta = w.finish();
    let e = &meta.episodes[1];
    assert!(!e.has_state && !e.has_actions && e.embodiment == "human");
    // Robot episodes keep `meta.json` as before: `has_state` is written only when false.
    let text = std::fs::read_to_string(dir.path().join(META_FILE)).unwrap();
    assert_eq!(text.matches("has_state").count(), 1, "{text}");
    // The file holds images only; the state statistics are the robot episode's.
    let bytes = std::fs::read(dir.path().join(&e.file)).unwrap();
    let file = skil_tensor_io::TensorFile::parse(&bytes).unwrap();
    assert!(file.contains("rgb") && !file.contains("state") && !file.contains("action"));
    assert_eq!(meta.stats["state"].count, 3);
    let data = Dataset::open(dir.path()).unwrap();
    let back = data.load_episode(1).unwrap();
    assert_eq!(back, video(4));
    assert_eq!((back.state_dim(), back.action_dim()), (0, None));
    assert!(back.state().is_empty());
}

#[test]
fn appending_continues_a_dataset_and_refuses_another_task() {
    let (one, two) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let mut w = DatasetWriter::create(one.path(), header(), false).unwrap();
    for frames in [3, 5] {
        w.write_episode(&episode(frames, true), EpisodeInfo::demo("franka"))
            .unwrap();
    }
    w.write_episode(&video(2), EpisodeInfo::demo("human"))
        .unwrap();
    let whole = w.finish();
    let mut w = DatasetWriter::create(two.path(), header(), false).unwrap();
    w.write_episode(&episode(3, true), EpisodeInfo::demo("franka"))
        .unwrap();
    drop(w);
    let mut w = DatasetWriter::append(two.path(), header()).unwrap();
    w.write_episode(&episode(5, true), EpisodeInfo::demo("franka"))
        .unwrap();
    w.write_episode(&video(2), EpisodeInfo::demo("human"))
        .unwrap();
    let appended = w.finish();
    assert_eq!(appended.episodes, whole.episodes);
    // The statistics continue from the recorded ones (exact up to a square root's rounding).
    for (name, a) in &whole.stats {
        let b = &appended.stats[name];
        assert_eq!(
            (a.count, &a.min, &a.max),
            (b.count, &b.min, &b.max),
            "{name}"
        );
        for (x, y) in a.mean.iter().zip(&b.mean).chain(a.std.iter().zip(&b.std)) {
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(1.0),
                "{name}: {x} vs {y}"
            );
        }
    }
    let mut other = header();
    other.task = "place".into();
    let err = DatasetWriter::append(two.path(), other).unwrap_err();
    assert!(
        err.to_string().contains("dataset's task is `pick`"),
        "{err}"
    );
    let empty = tempfile::tempdir().unwrap();
    assert!(DatasetWriter::append(empty.path(), header()).is_err());
}
