//! The first frame of an episode shows that episode's scene, whatever ran before it: a camera
//! frame after a reset is the frame a fresh simulator renders for the same setup.
//!
//! Found by `skil eval`: an episode run after another (seeds 10000, 10001) and the same episode
//! run alone (`--seed 10001`) saw different first frames, because the camera ray-casts colliders
//! that rapier had not yet moved to the reset robot, and the two episodes then diverged.

mod common;

use common::{registry, task_path};
use skil_core::plugin::{EpisodeSetup, Split};
use skil_core::spec::TaskSpec;
use skil_sim::{SimRun, run_expert_episode};

fn setup(seed: u64) -> EpisodeSetup {
    EpisodeSetup {
        seed,
        split: Split::Train,
        situation: 0,
        instance: None,
    }
}

#[test]
fn a_reset_renders_the_new_episode_not_the_last_one() {
    let spec = TaskSpec::load(&task_path("real/pick_mouse.toml")).expect("spec");
    let mut used = SimRun::from_spec(&spec, &registry()).expect("sim");
    // A whole expert episode: the hand ends over the mat, far from home.
    let first = run_expert_episode(&mut used, &setup(0), false).expect("episode");
    assert!(first.success, "the expert succeeds on seed 0");
    used.reset(&setup(1)).expect("reset");
    let after = used.render();

    let mut fresh = SimRun::from_spec(&spec, &registry()).expect("sim");
    fresh.reset(&setup(1)).expect("reset");
    let alone = fresh.render();

    let seg = |f: &skil_core::types::CameraFrame| f.segmentation.clone().expect("segmentation");
    let differing = seg(&after)
        .as_slice()
        .iter()
        .zip(seg(&alone).as_slice())
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(
        differing, 0,
        "{differing} pixels of the segmentation differ"
    );
    assert_eq!(after.depth, alone.depth);
    assert_eq!(after.rgb, alone.rgb);
}
