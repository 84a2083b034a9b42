//! TCP-relative positions (`tcp_relative_observations`, `tcp_relative_actions`): the policy is
//! equivariant to moving the whole scene, and a policy trained on scenes in one part of the
//! workspace acts right in another.
//!
//! The tiny task: the state is the TCP position `[x, y, z]`, keypoint 0 sits on a target, the
//! others on a second object, and the action is the absolute TCP position to go to, at most
//! 6 cm towards the target.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skil_core::types::{DescriptorFrame, ObsFrame};
use skil_policy_skil::{
    BEST_CHECKPOINT, Checkpoint, PolicyNormalizer, SkilModel, SkilPolicy, SkilPolicyConfig,
    TrainEpisode, TrainOptions, TrainSettings, train,
};

const N: usize = 4;
const S: usize = 3;
const A: usize = 3;
const T: usize = 16;

fn config(relative: bool) -> SkilPolicyConfig {
    SkilPolicyConfig::cpu(N, S, A)
        .with_horizons(2, 4, 2)
        .with_d_model(16)
        .with_n_heads(2)
        .with_d_ff(32)
        .with_fusion_hidden(64)
        .with_cond_dim(32)
        .with_down_dims(vec![16, 32])
        .with_diffusion_step_embed_dim(16)
        .with_ensemble(8)
        .with_tcp_relative_observations(relative)
        .with_tcp_relative_actions(relative)
}

/// One frame's descriptors: similarities ≈ identity, keypoint 0 at `target`, the others on a
/// second object at `other`, everything moved by `shift`.
fn descriptors(target: [f32; 3], other: [f32; 3], shift: [f32; 3]) -> Vec<f32> {
    let mut d = Vec::with_capacity(N * (N + 3));
    for i in 0..N {
        d.extend((0..N).map(|j| if i == j { 0.9 } else { 0.1 }));
        let p = if i == 0 {
            target
        } else {
            [
                other[0] + 0.05 * i as f32,
                other[1] - 0.05 * i as f32,
                other[2],
            ]
        };
        d.extend((0..3).map(|k| p[k] + shift[k]));
    }
    d
}

/// A target in [−0.4, 0.4]² × [0, 0.1] and the second object's place in [−0.4, 0.4]² × {0}.
fn scene(rng: &mut ChaCha8Rng) -> ([f32; 3], [f32; 3]) {
    let mut xy = || {
        [
            rng.random_range(-0.4..0.4f32),
            rng.random_range(-0.4..0.4f32),
        ]
    };
    let (t, o) = (xy(), xy());
    (
        [t[0], t[1], rng.random_range(0.0..0.1f32)],
        [o[0], o[1], 0.0],
    )
}

/// The expert: at most 6 cm a tick straight towards the target, as a scripted expert moves.
fn towards(state: [f32; 3], target: [f32; 3]) -> [f32; 3] {
    let d = [0, 1, 2].map(|k| target[k] - state[k]);
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let step = if len > 0.06 { 0.06 / len } else { 1.0 };
    [0, 1, 2].map(|k| state[k] + step * d[k])
}

/// An episode from the TCP at the origin to the target of a random [`scene`].
fn episode(index: usize) -> TrainEpisode {
    let mut rng = ChaCha8Rng::seed_from_u64(500 + index as u64);
    let (target, other) = scene(&mut rng);
    let mut state = [0.0f32; 3];
    let (mut desc, mut states, mut actions) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..T {
        desc.extend(descriptors(target, other, [0.0; 3]));
        states.extend_from_slice(&state);
        let next = towards(state, target);
        actions.extend_from_slice(&next);
        state = next;
    }
    TrainEpisode::new(
        format!("episode_{index:05}"),
        N,
        S,
        A,
        desc,
        states,
        actions,
    )
    .expect("episode")
}

fn frame(
    (target, other): ([f32; 3], [f32; 3]),
    state: [f32; 3],
    shift: [f32; 3],
    stamp: f64,
) -> ObsFrame {
    ObsFrame {
        descriptors: Some(
            DescriptorFrame::from_raw(N, descriptors(target, other, shift)).expect("descriptors"),
        ),
        robot_state: (0..3).map(|k| state[k] + shift[k]).collect(),
        stamp,
        camera: None,
    }
}

#[test]
fn moving_the_whole_scene_moves_the_predicted_positions_by_as_much() {
    let config = config(true);
    let episodes: Vec<TrainEpisode> = (0..6).map(episode).collect();
    let refs: Vec<&TrainEpisode> = episodes.iter().collect();
    let fitted = PolicyNormalizer::fit(&refs, &config);
    // The demonstrations' absolute action limits clamp what a relative prediction may reach;
    // without them the translation is all there is between the two predictions.
    let limits = fitted.absolute_action.clone().expect("absolute limits");
    let normalizer = PolicyNormalizer {
        absolute_action: None,
        ..fitted.clone()
    };
    let model = || SkilModel::init(&config, &burn::tensor::Device::flex(), 3).expect("model");
    let target = ([0.2, -0.1, 0.05], [-0.1, 0.3, 0.0]);
    let (s0, s1) = ([0.0, 0.0, 0.0], [0.1, -0.05, 0.025]);
    let predict = |shift: [f32; 3]| {
        let mut policy = SkilPolicy::new(model(), config.clone(), normalizer.clone())
            .expect("policy")
            .with_seed(9);
        let (f0, f1) = (frame(target, s0, shift, 0.0), frame(target, s1, shift, 0.1));
        policy.predict(&[&f0, &f1]).expect("predict")
    };
    let base = predict([0.0; 3]);
    let shift = [0.35, -0.2, 0.1];
    let moved = predict(shift);
    assert_eq!(base.len(), 4 * A);
    for (step, (b, m)) in base.chunks(A).zip(moved.chunks(A)).enumerate() {
        for k in 0..3 {
            assert!(
                (m[k] - b[k] - shift[k]).abs() < 1e-5,
                "step {step} axis {k}: {} then {} (shift {})",
                b[k],
                m[k],
                shift[k]
            );
        }
    }
    // With the limits (the default), the moved prediction stays where the demonstrations went.
    let mut clamped = SkilPolicy::new(model(), config.clone(), fitted)
        .expect("policy")
        .with_seed(9);
    let (f0, f1) = (frame(target, s0, shift, 0.0), frame(target, s1, shift, 0.1));
    let chunk = clamped.predict(&[&f0, &f1]).expect("predict");
    let mut inside = chunk.clone();
    limits.clamp_to_limits(&mut inside).expect("dims");
    assert_eq!(chunk, inside);
    assert_ne!(
        chunk, moved,
        "the moved scene leaves the demonstrated range"
    );
    // In the base frame the same network sees a new scene and answers something else.
    let absolute = config
        .clone()
        .with_tcp_relative_observations(false)
        .with_tcp_relative_actions(false);
    let normalizer = PolicyNormalizer::fit(&refs, &absolute);
    let run = |shift: [f32; 3]| {
        let model = SkilModel::init(&absolute, &burn::tensor::Device::flex(), 3).expect("model");
        let mut policy = SkilPolicy::new(model, absolute.clone(), normalizer.clone())
            .expect("policy")
            .with_seed(9);
        let (f0, f1) = (frame(target, s0, shift, 0.0), frame(target, s1, shift, 0.1));
        policy.predict(&[&f0, &f1]).expect("predict")
    };
    let (b, m) = (run([0.0; 3]), run(shift));
    let off = (0..3)
        .map(|k| (m[k] - b[k] - shift[k]).abs())
        .fold(0.0f32, f32::max);
    assert!(
        off > 1e-3,
        "the base-frame policy moved with the scene too ({off})"
    );
}

/// Mean |position error| of the first action of `policy` on 8 unseen targets with the whole
/// scene moved by `shift`, and that of staying put.
fn first_action_error(policy: &mut SkilPolicy, shift: [f32; 3]) -> (f32, f32) {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let (mut err, mut zero) = (0.0f32, 0.0f32);
    for _ in 0..8 {
        let scene = scene(&mut rng);
        let f = frame(scene, [0.0; 3], shift, 0.0);
        let chunk = policy.predict(&[&f, &f]).expect("predict");
        // The window repeats its first frame: the chunk's step T_o − 1 = 1 is the first action.
        let want = towards([0.0; 3], scene.0);
        for k in 0..3 {
            err += (chunk[A + k] - shift[k] - want[k]).abs();
            zero += want[k].abs();
        }
    }
    (err / 24.0, zero / 24.0)
}

fn trained(relative: bool) -> SkilPolicy {
    let dir = tempfile::tempdir().expect("tempdir");
    let episodes: Vec<TrainEpisode> = (0..30).map(episode).collect();
    let settings = TrainSettings {
        epochs: 1000,
        batch_size: 32,
        lr: 3e-3,
        weight_decay: 1e-6,
        warmup_steps: 10,
        validation_fraction: 0.2,
        checkpoint_every: 200,
        validate_every: 100,
        seed: 11,
        max_steps: Some(2000),
    };
    let report = train(
        &config(relative),
        &settings,
        &episodes,
        TrainOptions::new(dir.path()),
    )
    .expect("train");
    let (best_val, _) = report.best_val.expect("validation");
    assert!(best_val < 0.05, "validation loss {best_val}");
    // What the network learned, without the clamp to the demonstrations' absolute range (which
    // would hold the hand inside it 0.6 m away).
    let ckpt = Checkpoint::read(dir.path().join(BEST_CHECKPOINT)).expect("checkpoint");
    assert_eq!(ckpt.meta.normalizer.absolute_action.is_some(), relative);
    let normalizer = PolicyNormalizer {
        absolute_action: None,
        ..ckpt.meta.normalizer.clone()
    };
    let model = ckpt
        .ema_model(&burn::tensor::Device::flex())
        .expect("model");
    SkilPolicy::new(model, ckpt.meta.config.clone(), normalizer)
        .expect("policy")
        .with_seed(1)
}

#[test]
fn a_policy_trained_in_one_part_of_the_workspace_acts_right_in_another() {
    // Scenes 0.6 m away from every demonstration, the hand starting next to them: in the base
    // frame no demonstration came near, relative to the hand they look like the training ones.
    let far = [0.6, 0.6, 0.0];
    let mut relative = trained(true);
    let (near, zero) = first_action_error(&mut relative, [0.0; 3]);
    let (away, _) = first_action_error(&mut relative, far);
    let mut base = trained(false);
    let (base_near, _) = first_action_error(&mut base, [0.0; 3]);
    let (base_away, _) = first_action_error(&mut base, far);
    eprintln!(
        "mean |position error| among the demonstrations / 0.6 m away: TCP-relative {near} / \
         {away}, base frame {base_near} / {base_away} (staying put: {zero})"
    );
    assert!(
        near < 0.8 * zero,
        "TCP-relative: error {near}, staying put {zero}"
    );
    assert!(
        (away - near).abs() < 0.1 * near + 1e-3,
        "TCP-relative: {near} among the demonstrations, {away} away from them"
    );
    assert!(
        base_away > 3.0 * away,
        "base frame {base_away} away from the demonstrations, TCP-relative {away}"
    );
}
