//! A third-party robot from a shared library runs a task in the simulator: builds
//! `examples/cdylib-robot` (a cdylib that depends only on skil-abi), loads it by the path that
//! `tests/fixtures/cdylib_robot_task.toml` names, and drives it through the runtime. Its URDF
//! feeds the HAL, the simulated arm and the safety guard, as an in-tree robot's does.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use skil_core::hal::Hal;
use skil_core::plugin::{
    EpisodeSetup, PluginKind, PluginOrigin, PluginResult, Policy, PolicyInfo, Registry, Split, kind,
};
use skil_core::runtime::{EpisodeEnd, Runtime, SensedState};
use skil_core::safety::{CommandGuard, Rejection, SafetyConfig, SafetyGuard, Verdict};
use skil_core::spec::TaskSpec;
use skil_core::types::{ActionChunk, Command as RobotCommand, ObsWindow, TcpTarget};
use skil_example_cdylib_robot::{HOME, tool_position};

const PACKAGE: &str = "skil-example-cdylib-robot";

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the workspace root")
        .to_path_buf()
}

/// Builds the robot library once per test binary into `target/plugin-tests`, where the fixture
/// spec's relative path points.
fn build_library() {
    static BUILT: OnceLock<Result<(), String>> = OnceLock::new();
    let result = BUILT.get_or_init(|| {
        let root = workspace_root();
        let output = Command::new(env!("CARGO"))
            .current_dir(&root)
            .args(["build", "-p", PACKAGE, "--target-dir"])
            .arg(root.join("target").join("plugin-tests"))
            .output()
            .map_err(|e| format!("cannot run cargo: {e}"))?;
        if output.status.success() {
            Ok(())
        } else {
            Err(format!(
                "building {PACKAGE} failed:\n{}",
                String::from_utf8_lossy(&output.stderr)
            ))
        }
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

fn spec() -> TaskSpec {
    build_library();
    let path = workspace_root().join("tests/fixtures/cdylib_robot_task.toml");
    TaskSpec::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn registry() -> Registry {
    let registry = Registry::new();
    skil_sim::register(&registry).expect("register the simulator");
    registry
}

/// Always asks for the same joint targets `[yaw, shoulder, elbow]`.
struct FixedJoints([f32; 3]);

impl Policy for FixedJoints {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: 1,
            action_horizon: 1,
            action_dim: 3,
        }
    }
    fn reset(&mut self) {}
    fn act(&mut self, _: &ObsWindow) -> PluginResult<ActionChunk> {
        Ok(ActionChunk::from_raw(3, self.0.to_vec())?)
    }
}

fn setup() -> EpisodeSetup {
    EpisodeSetup {
        seed: 0,
        split: Split::Train,
        situation: 0,
        instance: None,
    }
}

fn sensed(rt: &Runtime) -> skil_core::types::RobotState {
    rt.world()
        .get::<SensedState>(rt.robot_entity())
        .expect("state")
        .0
        .clone()
}

fn runtime(action: [f32; 3]) -> Runtime {
    let spec = spec();
    Runtime::from_spec(&spec, &registry())
        .unwrap_or_else(|e| panic!("{e}"))
        .with_policy(Box::new(FixedJoints(action)))
}

#[test]
fn the_library_robot_is_a_robot_plugin_named_by_path() {
    let spec = spec();
    let path = spec.plugin_name(&spec.robot.plugin);
    let registry = registry();
    let info = registry
        .resolve(PluginKind::Robot, &path)
        .expect("resolve by path");
    assert_eq!(info.name, "arm3");
    let canonical = std::fs::canonicalize(&path).expect("library exists");
    assert_eq!(info.origin, PluginOrigin::Library(canonical));
    let robot = registry
        .create::<kind::RobotKind>(&path, &spec.robot.params)
        .expect("create");
    let hal = Hal::new(robot).expect("the HAL of its URDF");
    assert_eq!(hal.joint_names(), ["yaw", "shoulder", "elbow"]);
    assert_eq!(hal.model().tcp_link(), "tool");
    assert_eq!((hal.info().state_dim, hal.info().action_dim), (7, 3));
    // Invalid parameters name the full key.
    let bad: toml::Table = "control_period = 0".parse().expect("TOML");
    let err = registry
        .create::<kind::RobotKind>(&path, &bad)
        .err()
        .expect("refused");
    assert!(
        err.to_string().contains("`robot.params.control_period`"),
        "{err}"
    );
}

#[test]
fn the_library_robot_runs_a_task_in_the_simulator() {
    let target = [0.3f32, 0.2, 1.0];
    let mut rt = runtime(target);
    let summary = rt.run_episode(setup()).expect("episode");
    assert_eq!(summary.end, EpisodeEnd::Timeout);
    assert_eq!(summary.steps, 12);
    assert_eq!(rt.metrics().counter("guard_reject"), 0);
    assert_eq!(rt.metrics().stage("render").count, 12);
    // The simulated arm reached the targets, and the TCP pose the HAL reports from the URDF is
    // where the plugin's own closed-form kinematics puts it.
    let s = sensed(&rt);
    let q: Vec<f64> = s.joint_positions.clone();
    for (a, b) in q.iter().zip(target) {
        assert!((a - f64::from(b)).abs() < 1e-3, "{q:?} vs {target:?}");
    }
    let p = tool_position(&[q[0], q[1], q[2]]);
    let tcp = s.ee_pose.translation.vector;
    for i in 0..3 {
        assert!((tcp[i] - p[i]).abs() < 1e-9, "{tcp} vs {p:?}");
    }
}

#[test]
fn its_urdf_feeds_the_guard_limits_and_collisions_are_rejected() {
    // Beyond the elbow's URDF limit (2.5 rad): every command is rejected and the arm holds.
    let mut rt = runtime([0.0, 0.3, 3.0]);
    rt.reset_episode(setup()).expect("reset");
    for _ in 0..4 {
        assert_eq!(rt.tick(), None);
    }
    assert_eq!(rt.metrics().counter("guard_reject"), 4);
    let q = sensed(&rt).joint_positions;
    for (a, b) in q.iter().zip(HOME) {
        assert!((a - b).abs() < 1e-9, "the arm moved: {q:?}");
    }

    // The guard of the spec, built from the library robot's URDF, as the runtime builds it.
    let spec = spec();
    let robot = registry()
        .create::<kind::RobotKind>(&spec.plugin_name(&spec.robot.plugin), &spec.robot.params)
        .expect("create");
    let mut hal = Hal::new(robot).expect("hal");
    hal.configure().expect("configure");
    let state = hal.state().expect("state");
    let mut guard =
        SafetyGuard::new(hal.model().clone(), SafetyConfig::from_spec(&spec)).expect("guard");
    let command = |q: [f64; 3]| RobotCommand {
        joint_targets: q.to_vec(),
        hand_targets: Vec::new(),
        ee_target: None,
        gripper: None,
    };
    let Verdict::Reject { reason } = guard.check(&state, &command([0.0, 0.3, 3.0])) else {
        panic!("a target beyond the limits was accepted")
    };
    assert!(
        matches!(&reason, Rejection::JointLimit { joint, .. } if joint == "elbow"),
        "{reason:?}"
    );
    // Shoulder forward and elbow folded down: the forearm ends below the table top.
    let down = [0.0, 1.4, 1.5];
    assert!(tool_position(&down)[2] < 0.0);
    let Verdict::Reject { reason } = guard.check(&state, &command(down)) else {
        panic!("a target in the table was accepted")
    };
    assert!(matches!(reason, Rejection::Collision { .. }), "{reason:?}");
    // A small move is accepted; the expert's target mapping crosses the ABI too.
    let near = command([0.05, 0.35, 1.15]);
    assert_eq!(guard.check(&state, &near), Verdict::Accept);
    let mut goal = state.ee_pose;
    goal.translation.vector.x += 0.02;
    let action = hal
        .action_towards(
            &state,
            &TcpTarget {
                pose: goal,
                grip: 0.0,
            },
        )
        .expect("towards");
    let q = [
        f64::from(action[0]),
        f64::from(action[1]),
        f64::from(action[2]),
    ];
    let p = tool_position(&q);
    assert!((p[0] - goal.translation.vector.x).abs() < 1e-4, "{p:?}");
}
