//! The scripted experts of every task succeed on training and test instances.
//!
//! The default run tries a few seeds per task and split; the full measurement (50 seeds per
//! split against a bar of 95 %, about 2 minutes) is
//! `cargo test -p skil-sim --test experts -- --ignored --nocapture`.

mod common;

use common::{registry, task_path};
use skil_core::plugin::{EpisodeSetup, Split};
use skil_core::spec::TaskSpec;
use skil_sim::{SimRun, run_expert_episode, run_expert_episode_with};

const TASKS: [&str; 5] = [
    "real/pick_mouse.toml",
    "real/grasp_cup_handle.toml",
    "real/grasp_cup_wall.toml",
    "metaworld/button_press.toml",
    "dexart/laptop.toml",
];

fn sim_task(rel: &str) -> SimRun {
    let spec = TaskSpec::load(&task_path(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"));
    SimRun::from_spec(&spec, &registry()).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// Success rate of `seeds` episodes, printing each failure.
fn rate(rel: &str, split: Split, seeds: std::ops::Range<u64>) -> (usize, usize) {
    let mut task = sim_task(rel);
    let mut ok = 0;
    let n = seeds.end - seeds.start;
    for seed in seeds {
        let setup = EpisodeSetup {
            seed,
            split,
            situation: 0,
            instance: None,
        };
        let ep = run_expert_episode(&mut task, &setup, false).unwrap();
        if ep.success {
            ok += 1;
        } else {
            eprintln!(
                "{rel} {split:?} seed {seed}: {} (steps {}, guard rejections {}, last: {})",
                ep.failure.unwrap_or_default(),
                ep.steps,
                ep.guard_rejections,
                ep.last_rejection.unwrap_or_default()
            );
        }
    }
    (ok, n as usize)
}

fn check(rel: &str, seeds: u64, min_rate: f64) {
    for split in [Split::Train, Split::Test] {
        let (ok, n) = rate(rel, split, 0..seeds);
        let r = ok as f64 / n as f64;
        println!("{rel} {split:?}: {ok}/{n} = {:.0} %", 100.0 * r);
        assert!(r >= min_rate, "{rel} {split:?}: expert success {ok}/{n}");
    }
}

#[test]
fn pick_mouse_expert_succeeds() {
    check(TASKS[0], 4, 0.75);
}

#[test]
fn grasp_cup_handle_expert_succeeds() {
    check(TASKS[1], 4, 0.75);
}

#[test]
fn grasp_cup_wall_expert_succeeds() {
    check(TASKS[2], 4, 0.75);
}

#[test]
fn button_press_expert_succeeds() {
    check(TASKS[3], 4, 0.75);
}

#[test]
fn laptop_expert_succeeds() {
    check(TASKS[4], 4, 0.75);
}

/// The full measurement: 50 seeds per split, ≥ 95 %.
#[test]
#[ignore = "slow: 500 episodes; run with -- --ignored --nocapture"]
fn every_expert_succeeds_on_50_seeds() {
    for rel in TASKS {
        check(rel, 50, 0.95);
    }
}

/// `[expert] noise`: the executed actions are the expert's moved by the noise, the recorded ones
/// the clean actions it would have executed from the same states, and the expert still brings
/// the mouse to the mat, correcting what the noise did.
#[test]
fn a_noisy_expert_records_its_clean_corrections_and_still_succeeds() {
    // pick_mouse with `[expert] noise = { position = 0.005 }`.
    let spec = TaskSpec::load(&task_path("diagnostics/pick_mouse_dart.toml")).unwrap();
    let std = 0.005;
    let mut task = SimRun::from_spec(&spec, &registry()).unwrap_or_else(|e| panic!("{e}"));
    let setup = EpisodeSetup {
        seed: 1,
        split: Split::Train,
        situation: 0,
        instance: None,
    };
    let mut executed = Vec::new();
    let ep = run_expert_episode_with(&mut task, &setup, true, |rt| {
        executed.extend(rt.last_action().cloned());
    })
    .unwrap();
    assert!(ep.success, "{:?}", ep.failure);
    let data = ep.data.expect("recorded");
    assert_eq!(data.frames(), executed.len());
    let mut offsets = Vec::new();
    for (t, run) in executed.iter().enumerate() {
        let label = data.action_at(t).unwrap();
        // Absolute Franka actions: the position differs by the noise, the rest not at all.
        let d: f32 = (0..3)
            .map(|i| (run[i] - label[i]).powi(2))
            .sum::<f32>()
            .sqrt();
        assert_eq!(&run[3..], &label[3..], "tick {t}");
        offsets.push(f64::from(d));
    }
    let rms = (offsets.iter().map(|d| d * d).sum::<f64>() / offsets.len() as f64).sqrt();
    // Three axes of σ each: the offset's root mean square is √3 σ.
    let expect = 3f64.sqrt() * std;
    assert!(
        (rms - expect).abs() < 0.3 * expect,
        "rms offset {rms} m, expected about {expect} m"
    );
}
