//! 3D Diffusion Policy end to end on data whose action only the depth tells: an object (a patch
//! 1 m from the camera, in front of a wall at 2 m that the crop box removes) on the left means
//! "move to −1", on the right "move to +1". The clouds are made from the frames by the same
//! code the policy runs at inference (`frame_points`), the policy acts through
//! `ObsFrame::camera` after a checkpoint round trip.

use std::sync::Arc;

use skil_core::plugin::Policy;
use skil_core::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, ObsFrame, ObsWindow, RgbImage,
};
use skil_policy_dp::{
    DpCheckpoint, DpEpisode, DpPolicy, DpPolicyConfig, DpTrainOptions, Observation, cropped_points,
    frame_points, train,
};
use skil_policy_skil::TrainSettings;

const SIDE: u32 = 24;
const MIN: [f64; 3] = [-5.0, -5.0, 0.5];
const MAX: [f64; 3] = [5.0, 5.0, 1.5];

/// The camera sits at the base frame's origin (identity extrinsics: x right, y down, z ahead).
fn frame(side: f32) -> Arc<CameraFrame> {
    let mut depth = vec![2.0f32; (SIDE * SIDE) as usize];
    let x0 = if side < 0.0 { 2 } else { SIDE - 8 };
    for y in 8..14 {
        for x in x0..x0 + 6 {
            depth[(y * SIDE + x) as usize] = 1.0;
        }
    }
    Arc::new(CameraFrame {
        rgb: RgbImage::filled(SIDE, SIDE, 0),
        depth: DepthImage::from_raw(SIDE, SIDE, depth).expect("depth"),
        segmentation: None,
        labels: None,
        segment_poses: None,
        intrinsics: CameraIntrinsics {
            fx: 20.0,
            fy: 20.0,
            cx: 12.0,
            cy: 12.0,
            width: SIDE,
            height: SIDE,
        },
        extrinsics: CameraExtrinsics {
            camera_to_base: nalgebra::Isometry3::identity(),
        },
        stamp: 0.0,
    })
}

fn config() -> DpPolicyConfig {
    DpPolicyConfig::cpu(1, 1)
        .with_observation(Observation::PointCloud)
        .with_points(16)
        .with_point_widths(vec![16, 32])
        .with_feature_dim(16)
        .with_point_crop_min(MIN)
        .with_point_crop_max(MAX)
        .with_down_dims(vec![16, 32])
        .with_diffusion_step_embed_dim(8)
        .with_horizons(2, 4, 2)
}

#[test]
fn the_crop_keeps_the_object_and_sampling_gives_k_points() {
    let f = frame(-1.0);
    let kept = cropped_points(&f, MIN, MAX);
    assert_eq!(kept.len(), 36, "the 6×6 patch, not the wall");
    assert!(kept.iter().all(|p| p[0] < 0.0 && (p[2] - 1.0).abs() < 1e-6));
    let cloud = frame_points(&f, 16, MIN, MAX).expect("points");
    assert_eq!(cloud.len(), 48);
    let err = frame_points(&f, 16, [-5.0, -5.0, 3.0], [5.0, 5.0, 4.0]).expect_err("empty box");
    assert!(err.to_string().contains("point_crop_min"), "{err}");
}

#[test]
fn a_briefly_trained_point_cloud_policy_acts_by_where_the_object_is() {
    let config = config();
    let episodes: Vec<DpEpisode> = (0..6)
        .map(|e| {
            let side = if e % 2 == 0 { -1.0 } else { 1.0 };
            let clouds = (0..12)
                .map(|_| frame_points(&frame(side), config.points, MIN, MAX).expect("points"))
                .collect();
            DpEpisode::from_point_clouds(
                format!("episode_{e:05}"),
                clouds,
                vec![0.0; 12],
                vec![side; 12],
                &config,
            )
            .expect("episode")
        })
        .collect();
    let settings = TrainSettings {
        epochs: 1000,
        batch_size: 16,
        lr: 3e-3,
        weight_decay: 1e-6,
        warmup_steps: 10,
        validation_fraction: 0.0,
        checkpoint_every: 100,
        validate_every: 50,
        seed: 1,
        max_steps: Some(300),
    };
    let dir = tempfile::tempdir().expect("dir");
    let report = train(
        &config,
        &settings,
        episodes,
        DpTrainOptions {
            out_dir: dir.path().to_path_buf(),
            resume: false,
            spec_hash: None,
            progress: None,
            stop_after: None,
            device: burn::tensor::Device::flex(),
            parts: None,
        },
    )
    .expect("train");
    let first = report.history.first().expect("history").train_loss;
    let last = report.history.last().expect("history").train_loss;
    assert!(last < 0.5 * first, "loss {first} → {last}");
    let ckpt = DpCheckpoint::read(&report.best_checkpoint).expect("checkpoint");
    assert!(ckpt.meta.normalizer.points.is_some());
    let mut policy = DpPolicy::from_checkpoint(&ckpt).expect("policy");
    for side in [-1.0f32, 1.0] {
        policy.reset();
        let mut window = ObsWindow::new(2);
        window.push(ObsFrame {
            descriptors: None,
            robot_state: vec![0.0],
            stamp: 0.0,
            camera: Some(frame(side)),
        });
        let chunk = policy.act(&window).expect("act");
        for a in chunk.as_slice() {
            assert!((a - side).abs() < 0.5, "object side {side}: action {a}");
        }
    }
}
