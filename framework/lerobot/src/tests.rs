//! Round trips and refusals, on small datasets made here.

use std::path::Path;
use std::sync::Arc;

use arrow_array::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use skil_core::types::{CameraExtrinsics, CameraIntrinsics, SegmentLabel, SegmentLabels};
use skil_dataset::{
    CameraMeta, Dataset, DatasetHeader, DatasetWriter, EpisodeData, EpisodeInfo, META_FILE,
    episode_file_name,
};

use super::*;

const W: u32 = 24;
const H: u32 = 18;

/// A deterministic stream of pseudo-random numbers (an LCG), so images and depths do not
/// compress away.
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> u32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 33) as u32
    }
    fn f32(&mut self) -> f32 {
        self.next() as f32 / (1u64 << 31) as f32
    }
}

fn episode(noise: &mut Noise, frames: usize, actions: bool, seg: bool, poses: bool) -> EpisodeData {
    let n = (W * H) as usize;
    let mut ep = EpisodeData::new(W, H, 3, actions.then_some(2), seg);
    for t in 0..frames {
        let rgb: Vec<u8> = (0..3 * n).map(|_| noise.next() as u8).collect();
        let mut depth: Vec<f32> = (0..n).map(|_| 0.3 + noise.f32()).collect();
        // A hole, as depth cameras have: the round trip must keep its bits too.
        depth[t % n] = f32::NAN;
        let ids: Vec<u16> = (0..n).map(|_| (noise.next() % 4) as u16).collect();
        let state = [noise.f32(), -noise.f32(), t as f32];
        let action = [noise.f32(), 1e-30];
        ep.push_raw(
            &rgb,
            &depth,
            seg.then_some(&ids[..]),
            &state,
            actions.then_some(&action[..]),
        )
        .unwrap();
    }
    if poses {
        let rows: Vec<f32> = (0..frames * 2 * 7).map(|_| noise.f32()).collect();
        ep.set_segment_poses(2, rows).unwrap();
    }
    ep
}

fn header() -> DatasetHeader {
    let k = CameraIntrinsics::from_fov_y(W, H, 58.0);
    let e = CameraExtrinsics {
        camera_to_base: nalgebra::Isometry3::new(
            nalgebra::Vector3::new(0.5, -0.1, 0.9),
            nalgebra::Vector3::new(2.1, 0.1, -0.3),
        ),
    };
    DatasetHeader::new("feedc0de", "press", "franka", CameraMeta::new(&k, &e), 3, 2)
        .with_fps(15.0)
        .with_task_text("press the red button")
}

/// Three demonstrations with segmentation and poses, and one human video with neither actions
/// nor segmentation.
fn skil_dataset(dir: &Path) -> Dataset {
    let mut noise = Noise(7);
    let mut w = DatasetWriter::create(dir, header(), false).unwrap();
    let labels = SegmentLabels::new(vec![SegmentLabel {
        object: "button".into(),
        part: "cap".into(),
    }]);
    for i in 0..3 {
        let ep = episode(&mut noise, 4 + i, true, true, true);
        let info = EpisodeInfo {
            embodiment: "franka".into(),
            seed: Some(u64::MAX - i as u64),
            split: Some(if i == 2 { "test" } else { "train" }.into()),
            situation: Some(i as u8),
            success: Some(i != 1),
            labels: Some(labels.clone()),
        };
        w.write_episode(&ep, info).unwrap();
    }
    let human = episode(&mut noise, 3, false, false, false);
    w.write_episode(&human, EpisodeInfo::demo("human")).unwrap();
    Dataset::open(dir).unwrap()
}

fn files_equal(a: &Path, b: &Path, name: &str) {
    let (x, y) = (
        std::fs::read(a.join(name)).unwrap(),
        std::fs::read(b.join(name)).unwrap(),
    );
    assert!(x == y, "{name} differs after the round trip");
}

#[test]
fn export_then_import_is_bit_exact() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("skil");
    let data = skil_dataset(&src);
    let lerobot = tmp.path().join("lerobot");
    let summary = export(&data, &lerobot, &ExportOptions::default()).unwrap();
    assert_eq!((summary.episodes, summary.frames), (4, 4 + 5 + 6 + 3));
    assert_eq!(summary.data_files, ["data/chunk-000/file-000.parquet"]);
    let back = tmp.path().join("back");
    let meta = import(&lerobot, &back, &ImportOptions::default()).unwrap();
    assert_eq!(meta.episodes, data.meta().episodes);
    assert_eq!(Dataset::open(&back).unwrap().meta(), data.meta());
    files_equal(&src, &back, META_FILE);
    for i in 0..data.len() {
        files_equal(&src, &back, &episode_file_name(i));
    }
    // No staging folders are left beside the outputs.
    let names: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 3, "{names:?}");
}

/// A simulated human video: no state, no actions, and poses of fewer segments (the hand's
/// links) than the robot's demonstration, which the export pads and the import trims again.
#[test]
fn a_human_video_without_state_and_with_fewer_segments_comes_back_bit_exact() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("skil");
    let mut noise = Noise(11);
    let mut w = DatasetWriter::create(&src, header(), false).unwrap();
    w.write_episode(
        &episode(&mut noise, 4, true, true, true),
        EpisodeInfo::demo("franka"),
    )
    .unwrap();
    let n = (W * H) as usize;
    let mut video = EpisodeData::new(W, H, 0, None, true);
    for _ in 0..3 {
        let rgb: Vec<u8> = (0..3 * n).map(|_| noise.next() as u8).collect();
        let depth: Vec<f32> = (0..n).map(|_| 0.3 + noise.f32()).collect();
        let ids: Vec<u16> = (0..n).map(|_| (noise.next() % 2) as u16).collect();
        video
            .push_raw(&rgb, &depth, Some(&ids[..]), &[], None)
            .unwrap();
    }
    let rows: Vec<f32> = (0..3 * 7).map(|_| noise.f32()).collect();
    video.set_segment_poses(1, rows).unwrap();
    w.write_episode(&video, EpisodeInfo::demo("human")).unwrap();
    let data = Dataset::open(&src).unwrap();
    assert_eq!(data.meta().features["segment_pose"].shape, [2, 7]);
    let lerobot = tmp.path().join("lerobot");
    export(&data, &lerobot, &ExportOptions::default()).unwrap();
    let back = tmp.path().join("back");
    import(&lerobot, &back, &ImportOptions::default()).unwrap();
    files_equal(&src, &back, META_FILE);
    for i in 0..data.len() {
        files_equal(&src, &back, &episode_file_name(i));
    }
    let video = Dataset::open(&back).unwrap().load_episode(1).unwrap();
    assert_eq!((video.state_dim(), video.segment_count()), (0, Some(1)));
}

#[test]
fn large_exports_split_into_data_files_and_still_come_back() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("skil");
    let mut noise = Noise(11);
    let mut w = DatasetWriter::create(&src, header(), false).unwrap();
    // About 0.3 MB of incompressible data per episode against a 1 MB limit.
    for _ in 0..8 {
        w.write_episode(
            &episode(&mut noise, 80, true, false, false),
            EpisodeInfo::demo("franka"),
        )
        .unwrap();
    }
    let data = Dataset::open(&src).unwrap();
    let out = tmp.path().join("lerobot");
    let options = ExportOptions {
        data_file_size_mb: 1,
        ..ExportOptions::default()
    };
    let summary = export(&data, &out, &options).unwrap();
    assert!(summary.data_files.len() >= 2, "{:?}", summary.data_files);
    let back = tmp.path().join("back");
    import(&out, &back, &ImportOptions::default()).unwrap();
    for i in 0..data.len() {
        files_equal(&src, &back, &episode_file_name(i));
    }
}

#[test]
fn info_and_stats_follow_lerobot_v3() {
    let tmp = tempfile::tempdir().unwrap();
    let data = skil_dataset(&tmp.path().join("skil"));
    let out = tmp.path().join("lerobot");
    export(&data, &out, &ExportOptions::default()).unwrap();
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join(info::INFO_PATH)).unwrap()).unwrap();
    assert_eq!(info["codebase_version"], "v3.0");
    assert_eq!(info["fps"], serde_json::json!(15));
    assert_eq!(info["total_episodes"], 4);
    assert_eq!(info["total_frames"], 18);
    assert_eq!(info["features"]["observation.image"]["dtype"], "image");
    assert_eq!(
        info["features"]["observation.image"]["shape"],
        serde_json::json!([H, W, 3])
    );
    assert_eq!(
        info["features"]["observation.depth"]["shape"],
        serde_json::json!([H, W])
    );
    assert_eq!(
        info["features"]["observation.segment_pose"]["shape"],
        serde_json::json!([2, 7])
    );
    assert_eq!(
        info["features"]["observation.camera.intrinsics"]["dtype"],
        "float64"
    );
    let stats: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join(info::STATS_PATH)).unwrap()).unwrap();
    // The human video's NaN actions are not in the action statistics.
    assert_eq!(stats["action"]["count"], serde_json::json!([4 + 5 + 6]));
    assert_eq!(
        stats["action"]["max"][1].as_f64(),
        Some(f64::from(1e-30f32))
    );
    assert_eq!(stats["observation.state"]["count"], serde_json::json!([18]));
    assert_eq!(
        stats["observation.image"]["mean"].as_array().unwrap().len(),
        3
    );
    assert!(stats["observation.image"]["q99"][0][0][0].as_f64().unwrap() <= 1.0);
    // SKIL's own meta.json has the statistics too, in its units.
    let ours = &data.meta().stats;
    assert_eq!(ours["action"].count, 15);
    assert_eq!(ours["depth"].count, 18 * u64::from(W * H) - 18);
    assert_eq!(data.meta().fps, Some(15.0));
    assert_eq!(
        data.meta().task_text.as_deref(),
        Some("press the red button")
    );
    assert_eq!(data.meta().features["segment_pose"].shape, [2, 7]);
}

/// Exports the test dataset and edits one JSON field of its `info.json`.
fn exported_with(tmp: &Path, edit: impl FnOnce(&mut serde_json::Value)) -> std::path::PathBuf {
    let data = skil_dataset(&tmp.join("skil"));
    let out = tmp.join("lerobot");
    export(&data, &out, &ExportOptions::default()).unwrap();
    let path = out.join(info::INFO_PATH);
    let mut info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    edit(&mut info);
    std::fs::write(&path, serde_json::to_vec_pretty(&info).unwrap()).unwrap();
    out
}

/// Imports `src` expecting a refusal; checks that nothing was written.
fn refused(src: &Path, options: &ImportOptions) -> String {
    let out = src.parent().unwrap().join("imported");
    let err = import(src, &out, options).unwrap_err().to_string();
    assert!(!out.exists(), "a refused import wrote {}", out.display());
    let leftovers: Vec<_> = std::fs::read_dir(src.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "staging folders left: {leftovers:?}");
    err
}

#[test]
fn a_wrong_codebase_version_is_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let src = exported_with(tmp.path(), |i| i["codebase_version"] = "v2.1".into());
    let err = refused(&src, &ImportOptions::default());
    assert!(
        err.contains("info.json: `codebase_version`: \"v2.1\" is not a v3 dataset"),
        "{err}"
    );
}

#[test]
fn a_missing_feature_is_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let src = exported_with(tmp.path(), |i| {
        i["features"]
            .as_object_mut()
            .unwrap()
            .remove("observation.state");
    });
    let err = refused(&src, &ImportOptions::default());
    assert!(
        err.contains("`features.observation.state`: missing"),
        "{err}"
    );
    let src2 = tmp.path().join("b");
    std::fs::create_dir(&src2).unwrap();
    let src2 = exported_with(&src2, |i| {
        i["features"]
            .as_object_mut()
            .unwrap()
            .remove("observation.depth");
    });
    let err = refused(&src2, &ImportOptions::default());
    assert!(
        err.contains("`features.observation.depth`: missing: SKIL lifts keypoints"),
        "{err}"
    );
}

#[test]
fn a_mistyped_field_is_refused_with_its_path() {
    let tmp = tempfile::tempdir().unwrap();
    let src = exported_with(tmp.path(), |i| {
        i["features"]["action"]["shape"] = "two".into()
    });
    let err = refused(&src, &ImportOptions::default());
    assert!(err.contains("`features.action.shape`"), "{err}");
}

#[test]
fn video_features_are_refused_saying_there_is_no_decoder() {
    let tmp = tempfile::tempdir().unwrap();
    let src = exported_with(tmp.path(), |i| {
        i["features"]["observation.image"]["dtype"] = "video".into()
    });
    let err = refused(&src, &ImportOptions::default());
    assert!(
        err.contains("`features.observation.image`: a video feature"),
        "{err}"
    );
    assert!(err.contains("no video decoder"), "{err}");
}

#[test]
fn a_truncated_data_file_is_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let src = exported_with(tmp.path(), |_| {});
    let data = src.join("data/chunk-000/file-000.parquet");
    let bytes = std::fs::read(&data).unwrap();
    std::fs::write(&data, &bytes[..bytes.len() / 2]).unwrap();
    let err = refused(&src, &ImportOptions::default());
    assert!(
        err.contains("file-000.parquet: `(file)`: not a readable parquet file"),
        "{err}"
    );
}

#[test]
fn an_episode_shorter_than_its_length_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let src = exported_with(tmp.path(), |_| {});
    // Drop the last frame of the data file: the last episode is one frame short.
    let data = src.join("data/chunk-000/file-000.parquet");
    let batches = read_batches(&data);
    let all = arrow_select_concat(&batches);
    let cut = all.slice(0, all.num_rows() - 1);
    write_batch(&data, &cut);
    let err = refused(&src, &ImportOptions::default());
    assert!(
        err.contains("`frame_index`: episode 3 has 2 of its 3 frames"),
        "{err}"
    );
}

#[test]
fn the_output_must_be_new_or_empty() {
    let tmp = tempfile::tempdir().unwrap();
    let src = exported_with(tmp.path(), |_| {});
    let out = tmp.path().join("imported");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    let err = import(&src, &out, &ImportOptions::default()).unwrap_err();
    assert!(matches!(err, LerobotError::OutputExists { .. }), "{err}");
    assert_eq!(
        std::fs::read_to_string(out.join("keep.txt")).unwrap(),
        "mine"
    );
}

#[test]
fn a_foreign_dataset_without_skil_records_imports_with_the_camera_given() {
    let tmp = tempfile::tempdir().unwrap();
    let src = exported_with(tmp.path(), |i| {
        i.as_object_mut().unwrap().remove("skil");
        let f = i["features"].as_object_mut().unwrap();
        f.remove("observation.camera.intrinsics");
        f.remove("observation.camera.pose");
    });
    // Without SKIL's records and camera features the camera model must be given.
    let err = refused(&src, &ImportOptions::default());
    assert!(
        err.contains("`features.observation.camera.intrinsics`: missing"),
        "{err}"
    );
    // Strip the `skil/*` episode columns too, as a dataset LeRobot wrote has none.
    let episodes = src.join(info::episodes_file(0, 0));
    let batches = read_batches(&episodes);
    let b = &batches[0];
    let keep: Vec<usize> = (0..b.num_columns())
        .filter(|&c| !b.schema().field(c).name().starts_with("skil/"))
        .collect();
    write_batch(&episodes, &b.project(&keep).unwrap());
    let options = ImportOptions {
        intrinsics: Some([30.0, 30.0, 11.5, 8.5]),
        camera_pose: Some([0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]),
        task: Some("press".into()),
        ..ImportOptions::default()
    };
    let out = tmp.path().join("imported");
    let meta = import(&src, &out, &options).unwrap();
    assert_eq!(meta.robot, "franka");
    assert_eq!(meta.task, "press");
    assert_eq!(meta.task_text.as_deref(), Some("press the red button"));
    assert_eq!(meta.fps, Some(15.0));
    assert_eq!(meta.camera.fx, 30.0);
    assert_eq!((meta.camera.width, meta.camera.height), (W, H));
    assert_eq!(meta.episodes.len(), 4);
    assert!(
        meta.episodes
            .iter()
            .all(|e| e.embodiment == "franka" && e.has_actions)
    );
    // The tensors themselves are the exported ones.
    let original = Dataset::open(&tmp.path().join("skil")).unwrap();
    let imported = Dataset::open(&out).unwrap();
    let (a, b) = (
        original.load_episode(0).unwrap(),
        imported.load_episode(0).unwrap(),
    );
    assert_eq!(a.rgb(), b.rgb());
    assert_eq!(a.state(), b.state());
    assert_eq!(a.action(), b.action());
    assert_eq!(a.seg(), b.seg());
}

fn read_batches(path: &Path) -> Vec<RecordBatch> {
    let file = std::fs::File::open(path).unwrap();
    ParquetRecordBatchReaderBuilder::try_new(file)
        .unwrap()
        .build()
        .unwrap()
        .map(|b| b.unwrap())
        .collect()
}

fn arrow_select_concat(batches: &[RecordBatch]) -> RecordBatch {
    assert_eq!(batches.len(), 1, "the test data is one batch");
    batches[0].clone()
}

fn write_batch(path: &Path, batch: &RecordBatch) {
    let file = std::fs::File::create(path).unwrap();
    let mut w =
        ArrowWriter::try_new(file, Arc::new(batch.schema().as_ref().clone()), None).unwrap();
    w.write(batch).unwrap();
    w.close().unwrap();
}
