//! The inputs mutations start from: the repository's task specs and URDFs, and a tiny dataset
//! and checkpoint written by the real writers.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Vector3};
use skil_core::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, RgbImage, SegmentLabel,
    SegmentLabels, SegmentationImage,
};
use skil_dataset::{CameraMeta, DatasetHeader, DatasetWriter, EpisodeData, EpisodeInfo, META_FILE};
use skil_kinematics::ModelLayout;
use skil_policy_skil::{Checkpoint, PolicyNormalizer, SkilModel, SkilPolicyConfig, TrainEpisode};

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the repository")
        .to_path_buf()
}

/// Every task spec under `tasks/`, sorted: (path, text).
pub fn task_specs() -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let tasks = repo_root().join("tasks");
    for group in std::fs::read_dir(&tasks).expect("tasks/ exists") {
        let group = group.expect("entry").path();
        if !group.is_dir() {
            continue;
        }
        for file in std::fs::read_dir(&group).expect("folder") {
            let file = file.expect("entry").path();
            if file.extension().is_some_and(|e| e == "toml") {
                let text = std::fs::read(&file).expect("readable spec");
                out.push((file, text));
            }
        }
    }
    out.sort();
    out
}

/// The in-tree robots' URDFs with the layouts their plugins load them with: (name, text, layout).
pub fn urdfs() -> Vec<(&'static str, Vec<u8>, ModelLayout)> {
    let root = repo_root().join("robots");
    let read = |p: &str| std::fs::read(root.join(p)).expect("readable URDF");
    vec![
        (
            "franka",
            read("franka/urdf/panda.urdf"),
            skil_robot_franka::layout(),
        ),
        (
            "sawyer",
            read("sawyer-sim/urdf/sawyer.urdf"),
            skil_robot_sawyer_sim::layout(),
        ),
        (
            "allegro",
            read("allegro-sim/urdf/xarm6_allegro.urdf"),
            skil_robot_allegro_sim::layout(),
        ),
    ]
}

const W: u32 = 5;
const H: u32 = 4;
const STATE: usize = 8;
const ACTION: usize = 7;

fn frame(t: usize) -> CameraFrame {
    let n = (W * H) as usize;
    let k = CameraIntrinsics::from_fov_y(W, H, 60.0);
    CameraFrame {
        rgb: RgbImage::from_raw(W, H, (0..3 * n).map(|i| (i * 7 + t * 13) as u8).collect())
            .expect("sizes match"),
        depth: DepthImage::from_raw(W, H, (0..n).map(|i| 0.5 + (i + t) as f32 * 0.01).collect())
            .expect("sizes match"),
        segmentation: Some(
            SegmentationImage::from_raw(W, H, (0..n).map(|i| ((i + t) % 3) as u16).collect())
                .expect("sizes match"),
        ),
        labels: None,
        segment_poses: None,
        intrinsics: k,
        extrinsics: CameraExtrinsics {
            camera_to_base: Isometry3::identity(),
        },
        stamp: t as f64 * 0.1,
    }
}

/// Writes a dataset of two tiny episodes (3 frames with actions and labelled segmentation, 2
/// frames without actions) into `dir`.
pub fn write_tiny_dataset(dir: &Path) {
    let k = CameraIntrinsics::from_fov_y(W, H, 60.0);
    let e = CameraExtrinsics {
        camera_to_base: Isometry3::new(Vector3::new(1.0, 0.0, 0.7), Vector3::new(0.1, -2.0, 0.3)),
    };
    let header = DatasetHeader::new(
        "abc123",
        "pick",
        "franka",
        CameraMeta::new(&k, &e),
        STATE,
        ACTION,
    );
    let mut writer = DatasetWriter::create(dir, header, true).expect("dataset folder");
    for (frames, actions) in [(3, true), (2, false)] {
        let mut ep = EpisodeData::new(W, H, STATE, actions.then_some(ACTION), true);
        for t in 0..frames {
            let state: Vec<f32> = (0..STATE).map(|i| (i + t) as f32 * 0.5).collect();
            let action: Vec<f32> = (0..ACTION).map(|i| t as f32 - i as f32).collect();
            ep.push_frame(&frame(t), &state, actions.then_some(action.as_slice()))
                .expect("consistent frame");
        }
        let info = EpisodeInfo {
            labels: Some(SegmentLabels::new(vec![
                SegmentLabel {
                    object: "cup".into(),
                    part: "body".into(),
                },
                SegmentLabel {
                    object: "cup".into(),
                    part: "handle".into(),
                },
            ])),
            ..EpisodeInfo::demo("franka")
        };
        writer.write_episode(&ep, info).expect("episode written");
    }
    writer.finish();
}

/// The tiny dataset's files: `meta.json` and the episode files, by name.
pub fn tiny_dataset() -> (Vec<u8>, Vec<(String, Vec<u8>)>) {
    let dir = tempfile::tempdir().expect("temp dir");
    write_tiny_dataset(dir.path());
    let meta = std::fs::read(dir.path().join(META_FILE)).expect("meta.json");
    let mut episodes = Vec::new();
    for entry in std::fs::read_dir(dir.path()).expect("dataset folder") {
        let path = entry.expect("entry").path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name != META_FILE {
            episodes.push((name.to_string(), std::fs::read(&path).expect("episode")));
        }
    }
    episodes.sort();
    (meta, episodes)
}

/// The smallest configuration the SKIL policy accepts with two U-Net levels.
fn tiny_config() -> SkilPolicyConfig {
    SkilPolicyConfig::cpu(3, 2, 2)
        .with_horizons(2, 4, 2)
        .with_d_model(8)
        .with_n_heads(2)
        .with_d_ff(8)
        .with_fusion_hidden(8)
        .with_cond_dim(8)
        .with_down_dims(vec![8, 8])
        .with_diffusion_step_embed_dim(8)
        .with_ensemble(2)
}

/// The bytes of an inference checkpoint of a freshly initialised tiny policy.
pub fn tiny_checkpoint() -> Vec<u8> {
    let config = tiny_config();
    let (n, s, a, frames) = (3, 2, 2, 6);
    let episode = TrainEpisode::new(
        "episode_00000",
        n,
        s,
        a,
        (0..frames * n * (n + 3))
            .map(|i| (i % 7) as f32 * 0.1)
            .collect(),
        (0..frames * s).map(|i| i as f32 * 0.2).collect(),
        (0..frames * a).map(|i| 1.0 - i as f32 * 0.1).collect(),
    )
    .expect("consistent episode");
    let normalizer = PolicyNormalizer::fit(&[&episode], &config);
    let model = SkilModel::init(&config, &burn::tensor::Device::flex(), 3).expect("tiny model");
    let checkpoint = Checkpoint::from_model(&model, &config, &normalizer, Some("abc".into()))
        .expect("checkpoint");
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("policy.safetensors");
    checkpoint.save(&path).expect("checkpoint written");
    std::fs::read(&path).expect("checkpoint")
}
