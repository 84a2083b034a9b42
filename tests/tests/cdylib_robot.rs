//! A third-party robot from a shared library runs a task in the simulator: builds
//! `examples/cdylib-robot` (a cdylib that depends only on skil-abi), loads it by the path that
//! `tests/fixtures/cdylib_robot_task.toml` names, and drives it through the runtime. Its URDF
//! feeds the HAL, the simulated arm and the safety guard, as an in-tree robot's does.
//!
//! The same library also exports an environment (`reach`), loaded by the path that
//! `tests/fixtures/cdylib_env_task.toml` names: its frames come through `render`, its joint
//! backend moves the arm, and its status ends the episode.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use skil_core::plugin::{
    EpisodeSetup, PluginKind, PluginOrigin, PluginResult, Policy, PolicyInfo, Registry, Split, kind,
};
use skil_core::spec::TaskSpec;
use skil_core::types::{ActionChunk, Command as RobotCommand, ObsWindow, TcpTarget};
use skil_example_cdylib_robot::{GOAL, HOME, pixel_under, reach, tool_position};
use skil_hal::Hal;
use skil_runtime::{EpisodeEnd, Runtime, SensedState};
use skil_safety::{CommandGuard, Rejection, SafetyConfig, SafetyGuard, Verdict};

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

fn load_spec(fixture: &str) -> TaskSpec {
    build_library();
    let path = workspace_root().join("tests/fixtures").join(fixture);
    TaskSpec::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn spec() -> TaskSpec {
    load_spec("cdylib_robot_task.toml")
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

fn reach_runtime(action: [f32; 3]) -> Runtime {
    let spec = load_spec("cdylib_env_task.toml");
    Runtime::from_spec(&spec, &registry())
        .unwrap_or_else(|e| panic!("{e}"))
        .with_policy(Box::new(FixedJoints(action)))
}

#[test]
fn the_library_environment_moves_the_arm_and_reports_success() {
    let goal = GOAL.map(|x| x as f32);
    let mut rt = reach_runtime(goal);
    let summary = rt.run_episode(setup()).expect("episode");
    // The largest joint move (yaw, 0.3 rad) takes three ticks at 1 rad/s and 0.1 s a tick;
    // the status after the third tick's move is success.
    assert_eq!(summary.end, EpisodeEnd::Success);
    assert_eq!(summary.steps, 3);
    assert_eq!(rt.metrics().counter("guard_reject"), 0);
    assert_eq!(rt.metrics().stage("render").count as u64, summary.steps);
    // The last tick sensed the arm before its last move: two ticks of motion from home.
    let after_two = [0.2, 0.2, 1.0];
    let q = sensed(&rt).joint_positions;
    for (a, b) in q.iter().zip(after_two) {
        assert!((a - b).abs() < 1e-6, "{q:?} vs {after_two:?}");
    }
    // The last frame came through `render` at that state: the tool's blue disc where the
    // sensed joints put it, the floor at the constant depth plane, and the segmentation.
    let frame = rt.latest_frame().expect("a frame");
    assert_eq!(
        (frame.rgb.width(), frame.rgb.height()),
        (reach::WIDTH, reach::HEIGHT)
    );
    let (u, v) = pixel_under(tool_position(&after_two));
    let at = skil_core::types::Pixel::new(u as u32, v as u32);
    assert_eq!(frame.rgb.rgb(at), reach::TOOL_COLOUR);
    assert_eq!(frame.segmentation.as_ref().map(|s| s.id(at)), Some(2));
    let labels = frame
        .labels
        .as_ref()
        .expect("labels crossed with the frame");
    assert_eq!(labels.ids_of("robot.tool").expect("known"), vec![2]);
    assert_eq!(
        frame.rgb.rgb(skil_core::types::Pixel::new(0, 0)),
        reach::FLOOR
    );
    assert_eq!(frame.depth.depth(at), Some(reach::FLOOR_DEPTH));
    assert!(
        (frame.stamp - 0.1 * (summary.steps - 1) as f64).abs() < 1e-9,
        "{}",
        frame.stamp
    );
}

#[test]
fn a_policy_that_holds_the_arm_times_out_in_the_library_environment() {
    let mut rt = reach_runtime(HOME.map(|x| x as f32));
    let summary = rt.run_episode(setup()).expect("episode");
    assert_eq!(summary.end, EpisodeEnd::Timeout);
    assert_eq!(summary.steps, 20);
    let q = sensed(&rt).joint_positions;
    for (a, b) in q.iter().zip(HOME) {
        // Only the f32 rounding of the held action.
        assert!((a - b).abs() < 1e-6, "the arm moved: {q:?}");
    }
    // The goal's red disc and the tool's blue one are both in the frame, apart.
    let frame = rt.latest_frame().expect("a frame");
    let (gu, gv) = pixel_under(tool_position(&GOAL));
    let (tu, tv) = pixel_under(tool_position(&HOME));
    assert_ne!((gu, gv), (tu, tv));
    let goal_px = skil_core::types::Pixel::new(gu as u32, gv as u32);
    let tool_px = skil_core::types::Pixel::new(tu as u32, tv as u32);
    assert_eq!(frame.rgb.rgb(goal_px), reach::GOAL_COLOUR);
    assert_eq!(frame.rgb.rgb(tool_px), reach::TOOL_COLOUR);
}

#[test]
fn the_library_environment_is_an_environment_plugin_named_by_path() {
    let spec = load_spec("cdylib_env_task.toml");
    let path = spec.plugin_name(spec.task.environment.as_deref().expect("environment"));
    let info = registry()
        .resolve(PluginKind::Environment, &path)
        .expect("resolve by path");
    assert_eq!(info.name, "reach");
    assert_eq!(info.params[0].name, "tolerance");
    let canonical = std::fs::canonicalize(&path).expect("library exists");
    assert_eq!(info.origin, PluginOrigin::Library(canonical));
}

#[test]
fn the_library_environment_refuses_a_robot_it_cannot_move_naming_the_key() {
    // The same world with Franka's seven-joint arm: its `connect_robot` refuses, and the spec
    // error names `task.environment` and the plugin's reason.
    let mut spec = load_spec("cdylib_env_task.toml");
    spec.robot.plugin = "franka".to_string();
    spec.robot.params = toml::Table::new();
    let registry = registry();
    skil_robot_franka::register(&registry).expect("register franka");
    let err = Runtime::from_spec(&spec, &registry)
        .err()
        .expect("the environment refuses the robot");
    let message = err.to_string();
    assert!(message.contains("task.environment"), "{message}");
    assert!(
        message.contains("reach moves a 3-joint arm") && message.contains("7 arm joints"),
        "{message}"
    );
}
