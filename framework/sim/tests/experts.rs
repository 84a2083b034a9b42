//! The scripted experts of every task succeed on training and test instances.
//!
//! The default run tries a few seeds per task and split; the full measurement (50 seeds per
//! split against a bar of 95 %, about 2 minutes) is
//! `cargo test -p skil-sim --test experts -- --ignored --nocapture`.

mod common;

use common::{registry, task_path};
use skil_core::plugin::{EpisodeSetup, Split};
use skil_core::spec::TaskSpec;
use skil_sim::{SimRun, run_expert_episode};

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
