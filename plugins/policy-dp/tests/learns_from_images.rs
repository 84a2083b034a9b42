//! The image policy end to end on data whose action only the image tells: a red square on the
//! left of the frame means "move to −1", on the right "move to +1"; the robot state is the
//! same in both. Trained briefly, the policy must act by the image, through the runtime's
//! observation type (`ObsFrame::camera`) and a checkpoint read back from disk.

use std::sync::Arc;

use skil_core::plugin::Policy;
use skil_core::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, ObsFrame, ObsWindow, RgbImage,
};
use skil_policy_dp::{DpCheckpoint, DpEpisode, DpPolicy, DpPolicyConfig, DpTrainOptions, train};
use skil_policy_skil::TrainSettings;

const SIDE: u32 = 24;
/// A second action value that never changes (a gripper held closed): it must come back as
/// demonstrated, whatever the network outputs for it.
const GRIP: f32 = 0.7;

/// A grey frame with a red square on the left (`side < 0`) or the right.
fn image(side: f32) -> RgbImage {
    let mut px = vec![90u8; (SIDE * SIDE * 3) as usize];
    let x0 = if side < 0.0 { 2 } else { SIDE - 10 };
    for y in 8..16 {
        for x in x0..x0 + 8 {
            let i = ((y * SIDE + x) * 3) as usize;
            px[i..i + 3].copy_from_slice(&[230, 20, 20]);
        }
    }
    RgbImage::from_raw(SIDE, SIDE, px).expect("image")
}

fn config() -> DpPolicyConfig {
    DpPolicyConfig::cpu(1, 2)
        .with_image_size(SIDE as usize)
        .with_crop_size(20)
        .with_widths(vec![8, 16])
        .with_spatial_keypoints(8)
        .with_feature_dim(16)
        .with_down_dims(vec![16, 32])
        .with_diffusion_step_embed_dim(8)
        .with_horizons(2, 4, 2)
}

fn camera(side: f32) -> Arc<CameraFrame> {
    Arc::new(CameraFrame {
        rgb: image(side),
        depth: DepthImage::filled(SIDE, SIDE, 1.0),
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

#[test]
fn a_briefly_trained_policy_acts_by_what_it_sees() {
    let config = config();
    let episodes: Vec<DpEpisode> = (0..6)
        .map(|e| {
            let side = if e % 2 == 0 { -1.0 } else { 1.0 };
            let frames: Vec<RgbImage> = (0..12).map(|_| image(side)).collect();
            DpEpisode::new(
                format!("episode_{e:05}"),
                &frames,
                vec![0.0; 12],
                [side, GRIP].repeat(12),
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
            spec_hash: Some("hash".into()),
            progress: None,
            stop_after: None,
            device: burn::tensor::Device::flex(),
            parts: None,
        },
    )
    .expect("train");
    assert_eq!(report.steps, 300);
    let first = report.history.first().expect("history").train_loss;
    let last = report.history.last().expect("history").train_loss;
    assert!(last < 0.5 * first, "loss {first} → {last}");

    let ckpt = DpCheckpoint::read(&report.best_checkpoint).expect("checkpoint");
    assert_eq!(ckpt.meta.spec_hash.as_deref(), Some("hash"));
    let mut policy = DpPolicy::from_checkpoint(&ckpt).expect("policy");
    for side in [-1.0f32, 1.0] {
        policy.reset();
        let mut window = ObsWindow::new(2);
        window.push(ObsFrame {
            descriptors: None,
            robot_state: vec![0.0],
            stamp: 0.0,
            camera: Some(camera(side)),
        });
        let chunk = policy.act(&window).expect("act");
        assert_eq!((chunk.steps(), chunk.dim()), (2, 2));
        for a in chunk.as_slice().chunks(2) {
            assert!((a[0] - side).abs() < 0.5, "image side {side}: action {a:?}");
            assert_eq!(a[1], GRIP, "the constant action value");
        }
    }
    // Without a camera image the policy says what it lacks.
    let mut window = ObsWindow::new(2);
    window.push(ObsFrame {
        descriptors: None,
        robot_state: vec![0.0],
        stamp: 0.0,
        camera: None,
    });
    let err = policy.act(&window).expect_err("no camera");
    assert!(err.to_string().contains("camera frame"), "{err}");
}
