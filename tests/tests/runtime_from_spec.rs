//! A task spec from `tasks/` builds a runtime whose commands pass through the URDF safety guard.

use std::path::Path;

use skil_core::plugin::{EpisodeSetup, PluginResult, Policy, PolicyInfo, Registry, Split};
use skil_core::spec::TaskSpec;
use skil_core::types::{ActionChunk, ObsWindow};
use skil_runtime::{Runtime, SensedState};

/// Always asks for the same absolute TCP pose `[x y z qx qy qz qw width]`.
struct FixedPose(Vec<f32>);

impl Policy for FixedPose {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: 1,
            action_horizon: 1,
            action_dim: 8,
        }
    }
    fn reset(&mut self) {}
    fn act(&mut self, _: &ObsWindow) -> PluginResult<ActionChunk> {
        Ok(ActionChunk::from_raw(8, self.0.clone())?)
    }
}

fn runtime() -> Runtime {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let registry = Registry::new();
    skil_robot_franka::register(&registry).expect("register franka");
    let mut spec =
        TaskSpec::load(&root.join("tasks/real/pick_mouse.toml")).unwrap_or_else(|e| panic!("{e}"));
    // The task's `skil` policy needs a trained checkpoint; these tests install their own.
    spec.policy = None;
    Runtime::from_spec(&spec, &registry).unwrap_or_else(|e| panic!("{e}"))
}

fn setup() -> EpisodeSetup {
    EpisodeSetup {
        seed: 0,
        split: Split::Train,
        situation: 0,
        instance: None,
    }
}

/// The TCP pose at home as an absolute action with `offset` added to the position.
fn home_action(rt: &mut Runtime, offset: [f64; 3]) -> Vec<f32> {
    rt.reset_episode(setup()).expect("reset");
    let s = &rt
        .world()
        .get::<SensedState>(rt.robot_entity())
        .expect("state")
        .0;
    let t = s.ee_pose.translation.vector;
    let q = s.ee_pose.rotation.coords; // [x, y, z, w]
    let mut a: Vec<f32> = (0..3).map(|i| (t[i] + offset[i]) as f32).collect();
    a.extend(q.iter().map(|&c| c as f32));
    a.push(0.04);
    a
}

fn joints(rt: &Runtime) -> Vec<f64> {
    rt.world()
        .get::<SensedState>(rt.robot_entity())
        .expect("state")
        .0
        .joint_positions
        .clone()
}

#[test]
fn unreachable_targets_are_rejected_and_the_arm_holds() {
    let mut rt = runtime();
    let far = home_action(&mut rt, [1.5, 0.0, 0.0]);
    let start = joints(&rt);
    let mut rt = rt.with_policy(Box::new(FixedPose(far)));
    rt.reset_episode(setup()).expect("reset");
    for _ in 0..5 {
        rt.tick();
    }
    assert_eq!(rt.metrics().counter("guard_reject"), 5);
    let end = joints(&rt);
    for (a, b) in start.iter().zip(&end) {
        assert!((a - b).abs() < 1e-9, "arm moved: {start:?} → {end:?}");
    }
}

#[test]
fn reachable_targets_move_the_arm_within_the_speed_limit() {
    let mut rt = runtime();
    // 10 cm away: more than one tick allows at 0.5 m/s and 10 Hz, so the guard scales it down.
    let near = home_action(&mut rt, [0.10, 0.0, -0.05]);
    let start = joints(&rt);
    let mut rt = rt.with_policy(Box::new(FixedPose(near)));
    rt.reset_episode(setup()).expect("reset");
    // The state is sensed at the start of a tick: the second tick sees the first command's motion.
    rt.tick();
    rt.tick();
    assert_eq!(rt.metrics().counter("guard_reject"), 0);
    assert_eq!(rt.metrics().counter("guard_clamp"), 2);
    let moved: f64 = start
        .iter()
        .zip(joints(&rt))
        .map(|(a, b)| (a - b).abs())
        .sum();
    assert!(moved > 1e-3, "the arm did not move");
}
