//! End-to-end tests of SKIL-H on a tiny synthetic task: the hand carries an object (keypoint
//! 0) towards a target (keypoint 1), half the remaining offset per frame. Robot
//! demonstrations record the hand's position as state and the step as action; human videos
//! show the same motion without either. The trajectory module must predict the object's
//! motion, the action module the step that produces it.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skil_core::plugin::Policy;
use skil_core::types::{DescriptorFrame, ObsFrame, ObsWindow};
use skil_policy_skil::{SkilPolicyConfig, TrainSettings};
use skil_policy_skil_h::{
    ACTION_LAST, BEST_CHECKPOINT, Demonstration, SkilHCheckpoint, SkilHConfig, SkilHEpisode,
    SkilHPolicy, TRAJECTORY_LAST, TrainOptions, train,
};

const N: usize = 3;
const S: usize = 2;
const A: usize = 2;
const T: usize = 14;

fn config() -> SkilHConfig {
    let mut c = SkilHConfig::new(
        SkilPolicyConfig::cpu(N, S, A)
            .with_horizons(2, 4, 2)
            .with_d_model(16)
            .with_n_heads(2)
            .with_d_ff(32)
            .with_fusion_hidden(32)
            .with_cond_dim(16)
            .with_down_dims(vec![16, 32])
            .with_diffusion_step_embed_dim(16)
            .with_ensemble(4),
    );
    c.trajectory_horizon = 4;
    c
}

fn settings(max_steps: usize) -> TrainSettings {
    TrainSettings {
        epochs: 1000,
        batch_size: 16,
        lr: 3e-3,
        weight_decay: 1e-6,
        warmup_steps: 5,
        validation_fraction: 0.25,
        checkpoint_every: 10,
        validate_every: 10,
        seed: 3,
        max_steps: Some(max_steps),
    }
}

/// Positions `[T, N, 3]` of the object (keypoint 0, carried), the target and a fixed point,
/// and the hand's positions `[T, 2]`.
fn motion(seed: u64) -> (Vec<f32>, Vec<[f32; 2]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let target = [
        rng.random_range(-0.4..0.4f32),
        rng.random_range(-0.4..0.4f32),
    ];
    let mut hand = [0.0f32, 0.0];
    let (mut tracks, mut hands) = (Vec::new(), Vec::new());
    for _ in 0..T {
        tracks.extend_from_slice(&[
            hand[0], hand[1], 0.05, target[0], target[1], 0.0, 0.3, 0.3, 0.0,
        ]);
        hands.push(hand);
        hand = [
            hand[0] + 0.5 * (target[0] - hand[0]),
            hand[1] + 0.5 * (target[1] - hand[1]),
        ];
    }
    (tracks, hands)
}

/// Descriptors `[T, N, N+3]`: similarities ≈ identity, positions those of `tracks`.
fn descriptors(tracks: &[f32]) -> Vec<f32> {
    let mut d = Vec::new();
    for frame in tracks.chunks_exact(N * 3) {
        for (i, p) in frame.chunks_exact(3).enumerate() {
            d.extend((0..N).map(|j| if i == j { 0.9 } else { 0.1 }));
            d.extend_from_slice(p);
        }
    }
    d
}

fn demonstration(index: usize) -> SkilHEpisode {
    let (tracks, hands) = motion(100 + index as u64);
    let states: Vec<f32> = hands.iter().flatten().copied().collect();
    let actions: Vec<f32> = hands
        .windows(2)
        .flat_map(|w| [w[1][0] - w[0][0], w[1][1] - w[0][1]])
        .chain([0.0, 0.0])
        .collect();
    SkilHEpisode::new(
        format!("episode_{index:05}"),
        "robot",
        &config(),
        descriptors(&tracks),
        tracks,
        Some(Demonstration { states, actions }),
    )
    .expect("demonstration")
}

fn video(index: usize) -> SkilHEpisode {
    let (tracks, _) = motion(500 + index as u64);
    SkilHEpisode::new(
        format!("episode_{index:05}"),
        "human",
        &config(),
        descriptors(&tracks),
        tracks,
        None,
    )
    .expect("video")
}

fn data() -> (Vec<SkilHEpisode>, Vec<SkilHEpisode>) {
    (
        (0..4).map(demonstration).collect(),
        (4..8).map(video).collect(),
    )
}

#[test]
fn trains_both_modules_and_the_policy_acts_on_an_observation_window() {
    let dir = tempfile::tempdir().expect("dir");
    let (demos, videos) = data();
    let report = train(
        &config(),
        &settings(30),
        &demos,
        &videos,
        TrainOptions::new(dir.path()),
    )
    .expect("train");
    assert_eq!(report.trajectory_steps, (30, 30));
    assert_eq!(report.action_steps, (30, 30));
    assert_eq!(report.steps, 60);
    // Videos train the trajectory module: they are among its episodes.
    assert!(
        report.train_episodes.iter().any(|l| l == "episode_00005"),
        "{:?}",
        report.train_episodes
    );
    for file in [BEST_CHECKPOINT, TRAJECTORY_LAST, ACTION_LAST] {
        assert!(dir.path().join(file).is_file(), "{file}");
    }
    let ckpt = SkilHCheckpoint::read(dir.path().join(BEST_CHECKPOINT)).expect("read");
    assert_eq!(ckpt.meta.config, config());
    // The policy file round-trips tensor for tensor.
    let copy = dir.path().join("copy.safetensors");
    ckpt.save(&copy).expect("save");
    let again = SkilHCheckpoint::read(&copy).expect("read copy");
    assert_eq!(
        (again.trajectory, again.action, again.meta),
        (ckpt.trajectory, ckpt.action, ckpt.meta)
    );

    let mut policy = SkilHPolicy::load(dir.path().join(BEST_CHECKPOINT)).expect("policy");
    let (tracks, hands) = motion(999);
    let desc = descriptors(&tracks);
    let mut window = ObsWindow::new(2);
    for t in 0..2 {
        window.push(ObsFrame {
            descriptors: Some(
                DescriptorFrame::from_raw(N, desc[t * N * (N + 3)..(t + 1) * N * (N + 3)].to_vec())
                    .expect("descriptors"),
            ),
            robot_state: hands[t].to_vec(),
            stamp: t as f64,
            camera: None,
        });
    }
    let chunk = policy.act(&window).expect("act");
    assert_eq!((chunk.steps(), chunk.dim()), (2, A));
    let last = policy.last_prediction().expect("prediction");
    assert_eq!(last.trajectory.len(), 4 * N * 3);
    assert!(
        last.trajectory
            .iter()
            .chain(&last.actions)
            .all(|v| v.is_finite())
    );
    // A frame without descriptors is an error that names it.
    let mut bad = ObsWindow::new(2);
    bad.push(ObsFrame {
        descriptors: None,
        robot_state: vec![0.0; S],
        stamp: 0.0,
        camera: None,
    });
    bad.push(ObsFrame {
        descriptors: None,
        robot_state: vec![0.0; S],
        stamp: 1.0,
        camera: None,
    });
    let e = SkilHPolicy::load(dir.path().join(BEST_CHECKPOINT))
        .expect("policy")
        .act(&bad)
        .expect_err("no descriptors");
    assert!(
        e.to_string().contains("observation frame 0 descriptors"),
        "{e}"
    );
}

#[test]
fn a_human_video_given_to_the_trajectory_to_action_module_is_an_error_naming_it() {
    let dir = tempfile::tempdir().expect("dir");
    let (mut demos, videos) = data();
    demos.push(video(9));
    let e = train(
        &config(),
        &settings(5),
        &demos,
        &videos,
        TrainOptions::new(dir.path()),
    )
    .expect_err("a video among the demonstrations");
    let message = e.to_string();
    assert!(message.contains("episode_00009"), "{message}");
    assert!(
        message.contains("human video without robot state or actions"),
        "{message}"
    );
}

#[test]
fn resume_matches_an_uninterrupted_run_in_either_module() {
    let (demos, videos) = data();
    let whole = tempfile::tempdir().expect("dir");
    train(
        &config(),
        &settings(20),
        &demos,
        &videos,
        TrainOptions::new(whole.path()),
    )
    .expect("whole");
    let expected = SkilHCheckpoint::read(whole.path().join(BEST_CHECKPOINT)).expect("best");
    // Killed once in the trajectory module (step 7) and once in the action module (step 27).
    let parts = tempfile::tempdir().expect("dir");
    for (stop, resume) in [(Some(7), false), (Some(27), true), (None, true)] {
        let mut options = TrainOptions::new(parts.path());
        options.stop_after = stop;
        options.resume = resume;
        let report = train(&config(), &settings(20), &demos, &videos, options).expect("part");
        assert_eq!(report.stopped_early, stop.is_some());
    }
    let resumed = SkilHCheckpoint::read(parts.path().join(BEST_CHECKPOINT)).expect("best");
    assert_eq!(resumed.trajectory, expected.trajectory);
    assert_eq!(resumed.action, expected.action);
    assert_eq!(resumed.meta, expected.meta);
    // Resuming without a resume file says which.
    let empty = tempfile::tempdir().expect("dir");
    let mut options = TrainOptions::new(empty.path());
    options.resume = true;
    let e =
        train(&config(), &settings(20), &demos, &videos, options).expect_err("nothing to resume");
    assert!(e.to_string().contains(TRAJECTORY_LAST), "{e}");
}

/// The parts a step's batch is computed in (one per core) change the losses of both modules
/// only by float rounding: the parts draw their rows of the whole batch's dropout masks, noise
/// and token masks.
#[test]
fn one_part_and_two_parts_give_the_same_losses_in_both_modules() {
    let (demos, videos) = data();
    let run = |parts: usize| {
        let dir = tempfile::tempdir().expect("dir");
        let mut options = TrainOptions::new(dir.path());
        options.parts = Some(parts);
        train(&config(), &settings(20), &demos, &videos, options)
            .expect("train")
            .history
    };
    let (one, two) = (run(1), run(2));
    for (a, b) in [(&one.0, &two.0), (&one.1, &two.1)] {
        assert!(!a.is_empty());
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!(
                (x.train_loss - y.train_loss).abs() <= 1e-4 * x.train_loss.abs().max(1.0),
                "{x:?} vs {y:?}"
            );
        }
    }
}

#[test]
fn the_trajectory_module_learns_the_motion_from_videos() {
    // One robot demonstration, forty human videos: the object's motion is learnt from the
    // videos. On unseen scenes the predicted path of the carried object must beat "it stays".
    let dir = tempfile::tempdir().expect("dir");
    let demos = vec![demonstration(0)];
    let videos: Vec<SkilHEpisode> = (1..41).map(video).collect();
    let mut s = settings(1000);
    s.batch_size = 32;
    s.validation_fraction = 0.0;
    let mut c = config();
    c.skil = c
        .skil
        .with_d_model(32)
        .with_fusion_hidden(64)
        .with_cond_dim(32)
        .with_down_dims(vec![32, 64])
        // With 3 keypoints SKIL's 20 % dropout hides the object or the target in most frames.
        .with_token_dropout(0.0)
        .with_ensemble(1);
    train(&c, &s, &demos, &videos, TrainOptions::new(dir.path())).expect("train");
    let mut policy = SkilHPolicy::load(dir.path().join(BEST_CHECKPOINT)).expect("policy");
    let (mut predicted, mut stays) = (0.0f32, 0.0f32);
    for scene in 0..5 {
        let (tracks, hands) = motion(900 + scene);
        let desc = descriptors(&tracks);
        let w = N * (N + 3);
        let frames: Vec<ObsFrame> = (0..2)
            .map(|t| ObsFrame {
                descriptors: Some(
                    DescriptorFrame::from_raw(N, desc[t * w..(t + 1) * w].to_vec()).expect("d"),
                ),
                robot_state: hands[t].to_vec(),
                stamp: t as f64,
                camera: None,
            })
            .collect();
        let refs: Vec<&ObsFrame> = frames.iter().collect();
        let p = policy.predict(&refs).expect("predict");
        // Keypoint 0 over the next 4 frames (after frame 1), x and y.
        for q in 0..4 {
            let truth = &tracks[(2 + q) * N * 3..(2 + q) * N * 3 + 2];
            let guess = &p.trajectory[q * N * 3..q * N * 3 + 2];
            let now = &tracks[N * 3..N * 3 + 2];
            for a in 0..2 {
                predicted += (guess[a] - truth[a]).abs();
                stays += (now[a] - truth[a]).abs();
            }
        }
    }
    // Measured: 2.56 against 3.31 (the motion is learnt, its size is underestimated by about a
    // quarter at this data size; with 8 videos the same network reaches only 3.24).
    eprintln!("keypoint 0 path error: predicted {predicted}, staying {stays}");
    assert!(
        predicted < 0.85 * stays,
        "predicted {predicted} vs staying {stays}"
    );
}
