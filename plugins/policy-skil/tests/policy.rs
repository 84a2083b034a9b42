//! End-to-end tests of the SKIL policy on a tiny synthetic task: the robot (state = its 2D
//! position) moves towards a target whose position is keypoint 0's; the action is half the
//! remaining offset. The policy must read the target off the descriptors.

use std::sync::OnceLock;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skil_core::plugin::{Policy, Registry, kind};
use skil_core::types::{DescriptorFrame, ObsFrame, ObsWindow};
use skil_policy_skil::{
    BEST_CHECKPOINT, Checkpoint, LAST_CHECKPOINT, PolicyError, SkilModel, SkilPolicy,
    SkilPolicyConfig, TrainEpisode, TrainOptions, TrainSettings, register, train,
};

const N: usize = 5;
const S: usize = 2;
const A: usize = 2;
const T: usize = 16;

fn tiny_config() -> SkilPolicyConfig {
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
}

/// Descriptors of one frame: similarities ≈ identity, keypoint 0 at the target, the others
/// at fixed distractor positions.
fn descriptors(target: [f32; 2], rng: &mut ChaCha8Rng) -> Vec<f32> {
    let mut d = Vec::with_capacity(N * (N + 3));
    for i in 0..N {
        for j in 0..N {
            d.push(if i == j { 0.9 } else { 0.1 } + 0.02 * rng.random::<f32>());
        }
        let p = if i == 0 {
            [target[0], target[1], 0.05]
        } else {
            [0.1 * i as f32, -0.1 * i as f32, 0.0]
        };
        d.extend_from_slice(&p);
    }
    d
}

fn expert_action(target: [f32; 2], state: [f32; 2]) -> [f32; 2] {
    [0.5 * (target[0] - state[0]), 0.5 * (target[1] - state[1])]
}

fn episode(index: usize, seed: u64) -> TrainEpisode {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let target = [
        rng.random_range(-0.5..0.5f32),
        rng.random_range(-0.5..0.5f32),
    ];
    let mut state = [0.0f32, 0.0];
    let (mut desc, mut states, mut actions) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..T {
        desc.extend(descriptors(target, &mut rng));
        states.extend_from_slice(&state);
        let a = expert_action(target, state);
        actions.extend_from_slice(&a);
        state = [state[0] + a[0], state[1] + a[1]];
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

fn dataset(count: usize) -> Vec<TrainEpisode> {
    (0..count).map(|i| episode(i, 100 + i as u64)).collect()
}

fn settings(max_steps: usize) -> TrainSettings {
    TrainSettings {
        epochs: 1000,
        batch_size: 32,
        lr: 3e-3,
        weight_decay: 1e-6,
        warmup_steps: 10,
        validation_fraction: 0.2,
        checkpoint_every: 50,
        validate_every: 50,
        seed: 7,
        max_steps: Some(max_steps),
    }
}

struct Trained {
    _dir: tempfile::TempDir,
    best: std::path::PathBuf,
    last: std::path::PathBuf,
    report: skil_policy_skil::TrainReport,
    /// Training loss of each step (from the progress callback).
    losses: Vec<f32>,
}

/// One training run shared by the tests: 2000 steps on 40 episodes (8 held out).
fn trained() -> &'static Trained {
    static CELL: OnceLock<Trained> = OnceLock::new();
    CELL.get_or_init(|| {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut seen = Vec::new();
        let mut cb = |p: &skil_policy_skil::Progress| seen.push((p.step, p.loss, p.lr));
        let mut options = TrainOptions::new(dir.path());
        options.progress = Some(&mut cb);
        let t0 = std::time::Instant::now();
        let report = train(&tiny_config(), &settings(2000), &dataset(40), options).expect("train");
        eprintln!(
            "trained {} steps in {:.1} s; history {:?}",
            report.steps,
            t0.elapsed().as_secs_f64(),
            report.history
        );
        assert_eq!(seen.len(), 2000);
        assert_eq!(seen.last().map(|s| s.0), Some(2000));
        Trained {
            best: dir.path().join(BEST_CHECKPOINT),
            last: dir.path().join(LAST_CHECKPOINT),
            report,
            losses: seen.iter().map(|s| s.1).collect(),
            _dir: dir,
        }
    })
}

fn frame(desc: Vec<f32>, state: [f32; 2], stamp: f64) -> ObsFrame {
    ObsFrame {
        descriptors: Some(DescriptorFrame::from_raw(N, desc).expect("descriptors")),
        robot_state: state.to_vec(),
        stamp,
        camera: None,
    }
}

#[test]
fn trains_to_a_loss_threshold_and_imitates_the_expert() {
    let t = trained();
    let h = &t.report.history;
    let first = t.losses[..5].iter().sum::<f32>() / 5.0;
    let last = h.last().expect("history").train_loss;
    let (best_val, best_step) = t.report.best_val.expect("validation");
    eprintln!("train loss {first} -> {last}, best val {best_val} at {best_step}");
    assert!(last < 0.5 * first, "train loss {first} -> {last}");
    assert!(best_val < 0.05, "validation loss {best_val}");
    assert_eq!(t.report.val_episodes.len(), 8);
    assert!(t.best.exists() && t.last.exists());
    assert!(t.last.with_file_name("loss.png").exists());

    // Closed loop on unseen targets: the policy's first action approximates the expert's.
    let mut policy = SkilPolicy::load(&t.best).expect("load").with_seed(1);
    let mut rng = ChaCha8Rng::seed_from_u64(999);
    let (mut err, mut zero) = (0.0f32, 0.0f32);
    let trials = 8;
    for _ in 0..trials {
        let target = [
            rng.random_range(-0.4..0.4f32),
            rng.random_range(-0.4..0.4f32),
        ];
        policy.reset();
        let mut w = ObsWindow::new(2);
        w.push(frame(descriptors(target, &mut rng), [0.0, 0.0], 0.0));
        let chunk = policy.act(&w).expect("act");
        let want = expert_action(target, [0.0, 0.0]);
        err += (chunk.step(0)[0] - want[0]).abs() + (chunk.step(0)[1] - want[1]).abs();
        zero += want[0].abs() + want[1].abs();
    }
    let (mean, zero) = (err / (2 * trials) as f32, zero / (2 * trials) as f32);
    eprintln!("mean |action error| on unseen targets: {mean} (zero action: {zero})");
    assert!(
        mean < 0.05 && mean < 0.5 * zero,
        "mean action error {mean}, zero action {zero}"
    );
}

#[test]
fn inference_shape_and_seeded_determinism() {
    let t = trained();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let d0 = descriptors([0.2, -0.1], &mut rng);
    let d1 = descriptors([0.2, -0.1], &mut rng);
    let mut w = ObsWindow::new(2);
    w.push(frame(d0, [0.0, 0.0], 0.0));
    w.push(frame(d1, [0.1, -0.05], 0.1));
    let mut p = SkilPolicy::load(&t.best).expect("load").with_seed(3);
    let info = p.info();
    assert_eq!(
        (info.obs_horizon, info.action_horizon, info.action_dim),
        (2, 2, A)
    );
    let a = p.act(&w).expect("act");
    assert_eq!((a.steps(), a.dim()), (2, A));
    assert!(a.as_slice().iter().all(|v| v.is_finite()));
    // Same seed after reset: bit-identical.
    p.reset();
    assert_eq!(p.act(&w).expect("act"), a);
    // Another seed: other noise and masks, another ensemble (but close: the policy is trained).
    let mut q = SkilPolicy::load(&t.best).expect("load").with_seed(4);
    let b = q.act(&w).expect("act");
    assert_ne!(a, b);
    // Without reset the generator advances: the next call differs too.
    let c = p.act(&w).expect("act");
    assert_ne!(a, c);
    // A single sample (no ensemble, no dropout) works too.
    let mut single = SkilPolicy::load(&t.best)
        .expect("load")
        .with_ensemble(1)
        .expect("ensemble");
    assert_eq!(single.act(&w).expect("act").steps(), 2);
}

#[test]
fn execute_steps_takes_a_prefix_of_the_same_chunk_and_checks_its_range() {
    let t = trained();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut w = ObsWindow::new(2);
    w.push(frame(descriptors([0.2, -0.1], &mut rng), [0.0, 0.0], 0.0));
    w.push(frame(descriptors([0.2, -0.1], &mut rng), [0.1, -0.05], 0.1));
    // T_p 4 from observation step 2: steps 2, 3 and 4 are ahead, so 1..=3 may be executed.
    let mut full = SkilPolicy::load(&t.best)
        .expect("load")
        .with_seed(3)
        .with_execute_steps(3)
        .expect("3 steps");
    assert_eq!(full.info().action_horizon, 3);
    let three = full.act(&w).expect("act");
    assert_eq!(three.steps(), 3);
    let mut one = SkilPolicy::load(&t.best)
        .expect("load")
        .with_seed(3)
        .with_execute_steps(1)
        .expect("1 step");
    let first = one.act(&w).expect("act");
    assert_eq!(
        first.as_slice(),
        &three.as_slice()[..A],
        "the same chunk, cut shorter"
    );
    for bad in [0, 4] {
        let err = SkilPolicy::load(&t.best)
            .expect("load")
            .with_execute_steps(bad)
            .expect_err("out of range");
        assert!(err.to_string().contains("execute_steps"), "{err}");
    }
}

#[test]
fn checkpoint_round_trip_gives_the_same_outputs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cfg = tiny_config();
    let model = SkilModel::init(&cfg, &burn::tensor::Device::flex(), 11).expect("init");
    let eps = dataset(3);
    let refs: Vec<&TrainEpisode> = eps.iter().collect();
    let norm = skil_policy_skil::PolicyNormalizer::fit(&refs, &cfg);
    let ckpt = Checkpoint::from_model(&model, &cfg, &norm, Some("abc".into())).expect("ckpt");
    let path = dir.path().join("policy.safetensors");
    ckpt.save(&path).expect("save");
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let f0 = frame(descriptors([0.3, 0.1], &mut rng), [0.0, 0.1], 0.0);
    let f1 = frame(descriptors([0.3, 0.1], &mut rng), [0.1, 0.1], 0.1);
    let mut mem = SkilPolicy::new(model, cfg.clone(), norm.clone())
        .expect("policy")
        .with_seed(2);
    let mut disk = SkilPolicy::load(&path).expect("load").with_seed(2);
    let a = mem.predict(&[&f0, &f1]).expect("predict");
    let b = disk.predict(&[&f0, &f1]).expect("predict");
    assert_eq!(a.len(), 4 * A);
    assert_eq!(a, b, "outputs differ after save/load");
    let again = Checkpoint::read(&path).expect("read");
    assert_eq!(again.meta, ckpt.meta);
    assert_eq!(again.ema, ckpt.ema);
    again.expect_spec_hash("abc").expect("hash");
    let err = again.expect_spec_hash("other").expect_err("hash");
    assert!(err.to_string().contains("spec_hash"), "{err}");
}

#[test]
fn resume_matches_an_uninterrupted_run() {
    let eps = dataset(6);
    let cfg = tiny_config();
    let mut s = settings(12);
    s.checkpoint_every = 4;
    s.validate_every = 4;
    let full_dir = tempfile::tempdir().expect("tempdir");
    let full = train(&cfg, &s, &eps, TrainOptions::new(full_dir.path())).expect("full");
    assert!(!full.stopped_early);

    let dir = tempfile::tempdir().expect("tempdir");
    let mut first = TrainOptions::new(dir.path());
    first.stop_after = Some(8);
    let part = train(&cfg, &s, &eps, first).expect("part");
    assert!(part.stopped_early);
    assert_eq!(part.steps, 8);
    let mut second = TrainOptions::new(dir.path());
    second.resume = true;
    let resumed = train(&cfg, &s, &eps, second).expect("resume");
    assert_eq!(resumed.steps, 12);

    let a = Checkpoint::read(full_dir.path().join(LAST_CHECKPOINT)).expect("a");
    let b = Checkpoint::read(dir.path().join(LAST_CHECKPOINT)).expect("b");
    let max_diff = |x: &skil_nn::params::NamedTensors, y: &skil_nn::params::NamedTensors| {
        assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>());
        x.iter()
            .flat_map(|(k, t)| t.values.iter().zip(&y[k].values))
            .map(|(p, q)| (p - q).abs())
            .fold(0.0f32, f32::max)
    };
    let dm = max_diff(
        a.model.as_ref().expect("model"),
        b.model.as_ref().expect("model"),
    );
    let de = max_diff(&a.ema, &b.ema);
    eprintln!("resume: max |Δ| weights {dm}, EMA {de}");
    assert!(dm <= 1e-6 && de <= 1e-6, "weights {dm}, ema {de}");
    assert_eq!(full.history.len(), resumed.history.len());
    for (x, y) in full.history.iter().zip(&resumed.history) {
        assert_eq!(x.step, y.step);
        assert!(
            (x.train_loss - y.train_loss).abs() <= 1e-6,
            "{x:?} vs {y:?}"
        );
    }
    assert_eq!(a.meta.ema_step, 12);
    assert_eq!(b.meta.ema_step, 12);

    // Resuming with other settings is an error naming the field.
    let mut other = s.clone();
    other.lr = 1e-4;
    let mut opts = TrainOptions::new(dir.path());
    opts.resume = true;
    let err = train(&cfg, &other, &eps, opts).expect_err("settings");
    assert!(err.to_string().contains("policy.train.lr"), "{err}");
    // … and so is resuming with another network.
    let mut opts = TrainOptions::new(dir.path());
    opts.resume = true;
    let err = train(&cfg.clone().with_cond_dim(16), &s, &eps, opts).expect_err("config");
    assert!(err.to_string().contains("cond_dim"), "{err}");
}

/// The number of parts a step's batch is computed in (one thread each) is not a training
/// setting: 12 steps in one part, and 12 steps in two parts interrupted at 8 and resumed in
/// three, end at the same weights up to float rounding (the parts draw their rows of the whole
/// batch's dropout masks, noise and token masks).
#[test]
fn the_parts_of_a_batch_do_not_change_training() {
    let eps = dataset(6);
    let cfg = tiny_config();
    let mut s = settings(12);
    s.checkpoint_every = 4;
    s.validate_every = 4;
    let whole_dir = tempfile::tempdir().expect("tempdir");
    let mut whole = TrainOptions::new(whole_dir.path());
    whole.parts = Some(1);
    let whole = train(&cfg, &s, &eps, whole).expect("one part");
    let dir = tempfile::tempdir().expect("tempdir");
    let mut first = TrainOptions::new(dir.path());
    first.parts = Some(2);
    first.stop_after = Some(8);
    train(&cfg, &s, &eps, first).expect("two parts");
    let mut second = TrainOptions::new(dir.path());
    second.parts = Some(3);
    second.resume = true;
    let split = train(&cfg, &s, &eps, second).expect("three parts");
    let a = Checkpoint::read(whole_dir.path().join(LAST_CHECKPOINT)).expect("a");
    let b = Checkpoint::read(dir.path().join(LAST_CHECKPOINT)).expect("b");
    let (x, y) = (
        a.model.as_ref().expect("model"),
        b.model.as_ref().expect("model"),
    );
    let worst = x
        .iter()
        .flat_map(|(k, t)| t.values.iter().zip(&y[k].values))
        .map(|(p, q)| (p - q).abs())
        .fold(0.0f32, f32::max);
    eprintln!("parts 1 against 2 then 3: max |Δ| weights {worst}");
    assert!(worst <= 1e-4, "weights differ by {worst}");
    for (p, q) in whole.history.iter().zip(&split.history) {
        assert!(
            (p.train_loss - q.train_loss).abs() <= 1e-4 * p.train_loss.abs().max(1.0),
            "{p:?} vs {q:?}"
        );
    }
    assert_eq!(whole.history.len(), split.history.len());
}

#[test]
fn nan_in_a_batch_names_step_episode_and_frame() {
    let mut eps = dataset(3);
    let bad = eps.remove(1);
    let mut states = bad.states().to_vec();
    states[2 * 7 + 1] = f32::NAN; // frame 7
    eps.insert(
        1,
        TrainEpisode::new(
            bad.label(),
            N,
            S,
            A,
            bad.descriptors().to_vec(),
            states,
            bad.actions().to_vec(),
        )
        .expect("episode"),
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let mut s = settings(50);
    s.validation_fraction = 0.0;
    let err = train(&tiny_config(), &s, &eps, TrainOptions::new(dir.path())).expect_err("nan");
    match &err {
        PolicyError::NonFinite {
            field,
            episode,
            frame,
            ..
        } => {
            assert_eq!(
                (field.as_str(), episode.as_str(), *frame),
                ("state", "episode_00001", 7)
            );
        }
        other => panic!("unexpected error {other}"),
    }
    assert!(err.to_string().contains("step "), "{err}");
}

#[test]
fn bad_inputs_are_errors_that_name_them() {
    let t = trained();
    let mut p = SkilPolicy::load(&t.best).expect("load");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // Wrong state dimension.
    let mut w = ObsWindow::new(2);
    let mut f = frame(descriptors([0.0, 0.0], &mut rng), [0.0, 0.0], 0.0);
    f.robot_state.push(1.0);
    w.push(f);
    let err = p.act(&w).expect_err("state dim");
    assert!(err.to_string().contains("robot state"), "{err}");
    // Wrong keypoint count.
    p.reset();
    let mut w = ObsWindow::new(2);
    w.push(ObsFrame {
        descriptors: Some(DescriptorFrame::from_raw(3, vec![0.0; 18]).expect("d")),
        robot_state: vec![0.0; S],
        stamp: 0.0,
        camera: None,
    });
    let err = p.act(&w).expect_err("keypoints");
    assert!(err.to_string().contains("[5, 8]"), "{err}");
    // Missing descriptors.
    p.reset();
    let mut w = ObsWindow::new(2);
    w.push(ObsFrame {
        descriptors: None,
        robot_state: vec![0.0; S],
        stamp: 0.0,
        camera: None,
    });
    assert!(p.act(&w).is_err());
    // Episode arrays of the wrong size.
    let err = TrainEpisode::new("e", N, S, A, vec![0.0; 10], vec![0.0; 4], vec![0.0; 4])
        .expect_err("sizes");
    assert!(err.to_string().contains("descriptors"), "{err}");
    // Dataset of another robot.
    let other = TrainEpisode::new(
        "e",
        N,
        3,
        A,
        vec![0.0; 2 * N * (N + 3)],
        vec![0.0; 6],
        vec![0.0; 4],
    )
    .expect("episode");
    let dir = tempfile::tempdir().expect("tempdir");
    let err = train(
        &tiny_config(),
        &settings(5),
        &[other],
        TrainOptions::new(dir.path()),
    )
    .expect_err("dims");
    assert!(err.to_string().contains("state dimension S"), "{err}");

    // A checkpoint with a missing tensor.
    let mut ckpt = Checkpoint::read(&t.best).expect("read");
    ckpt.ema.remove("unet.final_conv.weight").expect("tensor");
    let broken = dir.path().join("broken.safetensors");
    ckpt.save(&broken).expect("save");
    let err = SkilPolicy::load(&broken).expect_err("missing");
    assert!(matches!(err, PolicyError::MissingTensor { .. }), "{err}");
    assert!(
        err.to_string().contains("ema.unet.final_conv.weight"),
        "{err}"
    );
    // Not a checkpoint at all.
    std::fs::write(dir.path().join("junk.safetensors"), b"junk").expect("write");
    assert!(SkilPolicy::load(dir.path().join("junk.safetensors")).is_err());
}

#[test]
fn registers_as_the_skil_plugin() {
    let t = trained();
    let registry = Registry::new();
    register(&registry).expect("register");
    let params: toml::Table = format!(
        "checkpoint = {:?}\nseed = 3\nnum_keypoints = {N}\naction_horizon = 2\nd_model = 16",
        t.best.display().to_string()
    )
    .parse()
    .expect("toml");
    let mut p = registry
        .create::<kind::PolicyKind>("skil", &params)
        .expect("create");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut w = ObsWindow::new(2);
    w.push(frame(descriptors([0.1, 0.1], &mut rng), [0.0, 0.0], 0.0));
    assert_eq!(p.act(&w).expect("act").steps(), 2);

    let fails = |extra: &str| {
        let params: toml::Table =
            format!("checkpoint = {:?}\n{extra}", t.best.display().to_string())
                .parse()
                .expect("toml");
        registry
            .create::<kind::PolicyKind>("skil", &params)
            .map(|_| ())
            .expect_err(extra)
            .to_string()
    };
    assert!(fails("num_keypoints = 20").contains("num_keypoints"));
    assert!(fails("d_model = 64").contains("d_model"));
    assert!(fails("bogus = 1").contains("policy.params.bogus"));
    let none: toml::Table = toml::Table::new();
    let err = registry
        .create::<kind::PolicyKind>("skil", &none)
        .map(|_| ())
        .expect_err("checkpoint");
    assert!(
        err.to_string().contains("policy.params.checkpoint"),
        "{err}"
    );
}

#[test]
fn untrained_outputs_stay_within_the_demonstrated_action_range() {
    // The second action dimension is constant (a gripper held closed at 1.0), which the
    // normaliser only shifts: without clamping, an untrained network's outputs un-normalise to
    // values up to 2.0 and the robot's HAL refuses the action.
    let cfg = tiny_config();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let eps: Vec<TrainEpisode> = (0..3)
        .map(|i| {
            let mut desc = Vec::new();
            let mut actions = Vec::new();
            for _ in 0..T {
                desc.extend(descriptors([0.1, 0.2], &mut rng));
                actions.extend_from_slice(&[rng.random_range(-0.5..0.5f32), 1.0]);
            }
            TrainEpisode::new(
                format!("episode_{i:05}"),
                N,
                S,
                A,
                desc,
                vec![0.0; T * S],
                actions,
            )
            .expect("episode")
        })
        .collect();
    let refs: Vec<&TrainEpisode> = eps.iter().collect();
    let norm = skil_policy_skil::PolicyNormalizer::fit(&refs, &cfg);
    let model = SkilModel::init(&cfg, &burn::tensor::Device::flex(), 5).expect("init");
    let mut policy = SkilPolicy::new(model, cfg, norm).expect("policy");
    for k in 0..4 {
        let f0 = frame(descriptors([0.3, 0.1], &mut rng), [0.0, 0.0], 0.0);
        let f1 = frame(descriptors([0.3, 0.1], &mut rng), [0.0, 0.0], 0.1);
        let chunk = policy.predict(&[&f0, &f1]).expect("predict");
        for step in chunk.chunks_exact(A) {
            assert!((-0.5..=0.5).contains(&step[0]), "call {k}: {chunk:?}");
            assert_eq!(step[1], 1.0, "call {k}: {chunk:?}");
        }
    }
}

#[test]
fn the_ensemble_split_over_threads_gives_the_values_of_one_batch() {
    let t = trained();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let f0 = frame(descriptors([-0.2, 0.3], &mut rng), [0.0, 0.0], 0.0);
    let f1 = frame(descriptors([-0.2, 0.3], &mut rng), [-0.1, 0.1], 0.1);
    let predict = |threads: usize| {
        SkilPolicy::load(&t.best)
            .expect("load")
            .with_seed(6)
            .with_threads(threads)
            .predict(&[&f0, &f1])
            .expect("predict")
    };
    let one = predict(1);
    for threads in [2, 3] {
        let split = predict(threads);
        let worst = one
            .iter()
            .zip(&split)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(worst <= 1e-5, "{threads} threads differ by {worst}");
    }
}

/// The gradient of a batch equals the sum of its two halves' gradients taken on two copies of
/// the model (`Module::fork`, each with its own autodiff graph), each half's loss weighted ½:
/// the basis of a data-parallel training step. Checked through the parameters' ids (the halves
/// give gradients for exactly the batch's parameters) and through one SGD step of size 1 from
/// each, whose models must then agree.
mod half_batches {
    use burn::module::Module;
    use burn::optim::{GradientsAccumulator, GradientsParams, SgdConfig};
    use burn::tensor::{Device, Distribution, Tensor};
    use skil_policy_skil::{SkilModel, SkilPolicyConfig};

    #[test]
    fn two_half_batches_on_forked_copies_give_the_full_batch_gradient() {
        let (n, s, a, b) = (6, 5, 3, 8);
        let cfg = SkilPolicyConfig::cpu(n, s, a).with_horizons(2, 4, 2);
        let device = Device::flex().autodiff();
        let schedule = cfg.schedule_config().init().unwrap();
        let model = SkilModel::init(&cfg, &device, 0).unwrap();
        // The draws take the initialisation lock: burn's generator is process-wide, and drawing
        // from it while another test initialises a network would change that network.
        let guard = skil_nn::init_lock();
        let desc = Tensor::<4>::random([b, 2, n, n + 3], Distribution::Uniform(-1.0, 1.0), &device);
        let state = Tensor::<3>::random([b, 2, s], Distribution::Uniform(-1.0, 1.0), &device);
        let actions = Tensor::<3>::random([b, 4, a], Distribution::Uniform(-1.0, 1.0), &device);
        let noise = Tensor::<3>::random([b, 4, a], Distribution::Normal(0.0, 1.0), &device);
        drop(guard);
        let steps: Vec<usize> = (0..b).map(|i| (i * 37) % 100).collect();
        // No dropout: both sides must see the same network.
        let loss = |m: &SkilModel, lo: usize, len: usize| {
            m.loss(
                &schedule,
                desc.clone().narrow(0, lo, len),
                state.clone().narrow(0, lo, len),
                None,
                actions.clone().narrow(0, lo, len),
                noise.clone().narrow(0, lo, len),
                &steps[lo..lo + len],
                None,
            )
            .unwrap()
        };
        let full = GradientsParams::from_grads(loss(&model, 0, b).backward(), &model);
        let half = b / 2;
        let mut acc = GradientsAccumulator::<SkilModel>::new();
        for lo in [0, half] {
            let copy = model.clone().fork(&device);
            let g = GradientsParams::from_grads((loss(&copy, lo, half) * 0.5).backward(), &copy);
            acc.accumulate(&model, g);
        }
        let halves = acc.grads();
        assert_eq!(
            halves.len(),
            full.len(),
            "the halves' gradients are of other parameters"
        );
        assert!(!full.is_empty());

        let mut sgd = SgdConfig::new().init();
        let from_full = sgd.step(1.0, model.clone(), full);
        let mut sgd = SgdConfig::new().init();
        let from_halves = sgd.step(1.0, model.clone(), halves);
        let unmoved = loss(&model, 0, b).into_scalar::<f32>();
        let (x, y) = (
            loss(&from_full, 0, b).into_scalar::<f32>(),
            loss(&from_halves, 0, b).into_scalar::<f32>(),
        );
        assert!(
            (x - unmoved).abs() > 1e-4,
            "the step moved nothing: {unmoved} → {x}"
        );
        assert!(
            (x - y).abs() < 1e-4 * x.abs().max(1.0),
            "full {x}, halves {y}"
        );
    }
}
